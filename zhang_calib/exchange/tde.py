"""3DEqualizer lens files, laid out as 3DE writes them and as its "Import Lens" script reads them.

The file, line by line:

    zhang_calib 640x480 3de-radial4                 the lens name (ours carries the image size)
    <w_fb> <h_fb> <focal> <film aspect> <lco x> <lco y> <pixel aspect>      centimetres
    DISTORTION_STATIC                               the dynamic distortion mode (old files: 0 or 1)
    3DE4 Radial - Standard, Degree 4                the model's name, as 3DE spells it
    Distortion - Degree 2                           then, for each parameter: its name,
    0.2017...                                       its value,
    0                                               the number of curve keys, then that many keys
    ...                                             ("x y t1x t1y t2x t2y MODE", 3DE's curve keys)
    <end_of_file>

and, after `<end_of_file>`, optionally 3DE's 2-D lookup table of a lens that varies with focal length
*and* focus distance: `<begin_2dlut_samples>`, then per parameter its name, a count and that many
"focal focus value" lines, then `<end_2dlut_samples>`. A fixed lens (all of ours) has 0 keys on every
parameter; a lens that varies with focal length (mode DISTORTION_DYNAMIC_FOCAL_LENGTH) or focus
distance (DISTORTION_DYNAMIC_FOCUS_DISTANCE) has keys whose x is that focal length or distance, in cm.
`lens_file_text` writes any of these from a `TdeLensFile`; `parse_lens_file` reads them, and also the
older layout this program once wrote (names and values only, no key counts, no end mark).

Filmback, focal length and lens centre offset are 3DE's (core/tools/tde.py); the coefficients are
fitted to our lens (exchange/fidelity.py) and act in 3DE's diagonally normalised coordinates, in 3DE's
direction (undistorting). Parameters our lenses do not have (cylindric bending, anamorphic squeeze) are
written with their neutral value (core/tools/tde.py: TDE_MODELS). Our anamorphic lenses go to 3DE's
anamorphic models of the same formula, "3DE4 Anamorphic - Standard, Degree 4" and "- Rescaled, Degree 4"
(TDE_ANAMORPHIC_MODELS), in the same layout, exactly: nothing is fitted.
"""
from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..core.errors import InputError
from ..core.files import read_text, write_text
from ..core.tools.lens_models import lens_model
from ..core.tools.tde import (TDE_ANAMORPHIC_MODELS, TDE_MODELS, TdeCamera, TdeModel, intrinsics_from_tde_camera,
                              tde_camera_from_intrinsics)
from ..core.types import Calibration
from .fidelity import Conversion, convert, lens_from_foreign
from .opencv_files import calibration_from_intrinsics

#: Our format names of 3DE lens files (core/tools/tde.py: TDE_MODELS).
TDE_FORMATS = tuple(TDE_MODELS)
STATIC = "DISTORTION_STATIC"
FOCAL_LENGTH = "DISTORTION_DYNAMIC_FOCAL_LENGTH"
FOCUS_DISTANCE = "DISTORTION_DYNAMIC_FOCUS_DISTANCE"
END = "<end_of_file>"
LUT_BEGIN, LUT_END = "<begin_2dlut_samples>", "<end_2dlut_samples>"
#: 3DE's curve key modes.
KEY_MODES = ("SMOOTH", "LINEAR", "CONSTANT", "USER")
#: Modes a lens file we read may hold: also BROKEN, which public 3DE4 curve-editor scripts set
#: (setCurveKeyMode) on keys whose two tangents differ. We never write it.
READ_KEY_MODES = (*KEY_MODES, "BROKEN")
#: Every model a lens file we read may name: the fitted ones and the anamorphic ones (exact).
_READ_MODELS = (*TDE_MODELS.values(), *TDE_ANAMORPHIC_MODELS.values())


@dataclass(frozen=True)
class CurveKey:
    """One key of a 3DE curve: the parameter's value y at x (focal length or focus distance, cm).

    Attributes:
        x, y: the key's position.
        tangent1, tangent2: its incoming and outgoing tangents, (x, y) vectors from the key (tangent1
            pointing back, negative x; tangent2 forward). See `chord_keys`.
        mode: one of KEY_MODES.
    """

    x: float
    y: float
    tangent1: tuple[float, float] = (0.0, 0.0)
    tangent2: tuple[float, float] = (0.0, 0.0)
    mode: str = "SMOOTH"


def chord_keys(xs, ys, mode: str = "LINEAR") -> tuple[CurveKey, ...]:
    """Keys at (xs, ys) (xs increasing) whose curve between neighbours is the straight line (the chord)
    under every reading a curve editor gives a key's mode and tangents.

    3DE's evaluation between keys is inside its binary. What public 3DE4 scripts show: "Extract Focal
    Length from OpenEXR Metadata" (v1.3) keys the camera's zoom curve with
    createCurveKey + setCurveKeyMode(..., "LINEAR") and no tangents, "a key for a piecewise linear
    curve"; the "Import Lens" scripts read the file's t1 and t2 into setCurveKeyTangent1 and
    setCurveKeyTangent2 as they stand; the "Camera/Object offset Curve Editor" (v1.2) gives a SMOOTH or
    BROKEN key tangent1 = (previous key - next key) / 50 and tangent2 = -tangent1 (and leaves a LINEAR
    key's alone): tangents are (x, y) vectors from the key, tangent1 pointing back (negative x),
    tangent2 forward, their slope the curve's there. So each key here has tangent1 one third of the
    way back along the chord to the previous key and tangent2 one third of the way along the chord to
    the next (the first key's tangent1 and the last's tangent2 continue their one chord):
    - LINEAR read as straight lines: the chords;
    - a cubic Bezier segment with handles key + tangent2 and next key + tangent1: handles one third
      along the chord make x(t) linear and the segment the chord itself;
    - a Hermite segment with each tangent's slope t_y / t_x as the curve's slope: both ends' slopes
      are the chord's, so the cubic is the chord;
    - any reading that puts the handles along the tangents (of whatever length) stays on the chord.
    One key alone gets tangents (0, 0).
    """
    xs, ys = [float(x) for x in xs], [float(y) for y in ys]
    chords = [((x1 - x0) / 3.0, (y1 - y0) / 3.0) for x0, x1, y0, y1 in zip(xs, xs[1:], ys, ys[1:])]
    if not chords:
        return tuple(CurveKey(x, y, mode=mode) for x, y in zip(xs, ys))
    incoming = [chords[0], *chords]   # the chord each key's tangent1 runs back along
    outgoing = [*chords, chords[-1]]  # and its tangent2 forward along
    return tuple(CurveKey(x, y, (-a[0], -a[1]), b, mode) for x, y, a, b in zip(xs, ys, incoming, outgoing))


@dataclass(frozen=True)
class TdeLensFile:
    """Everything a 3DE lens file holds.

    Attributes:
        name: the lens name (line 1).
        camera: filmback, focal length, lens centre offset and pixel aspect (the image size is not in
            the file; ours names it in `name`).
        model: the model's row (core/tools/tde.py).
        values: {parameter: value}, every parameter of the model: the value at the file's focal length
            (and focus distance 100 cm), which is what a fixed lens is.
        dynamic: STATIC, FOCAL_LENGTH or FOCUS_DISTANCE (3DE's dynamic distortion mode).
        keys: {parameter: its curve keys}; a parameter without an entry has 0 keys.
        lut: {parameter: ((focal cm, focus cm, value), ...)}, 3DE's 2-D lookup table samples.
    """

    name: str
    camera: TdeCamera
    model: TdeModel
    values: dict
    dynamic: str = STATIC
    keys: dict = field(default_factory=dict)
    lut: dict = field(default_factory=dict)


def _number(x: float) -> str:
    return repr(float(x))


def _check_name(text: str, what: str) -> str:
    if not text.strip() or "\n" in text or text.strip() != text:
        raise InputError(f"a 3DE lens file's {what} must be one line without surrounding spaces, not {text!r}")
    return text


def lens_file_text(lens: TdeLensFile) -> str:
    """The file's text (module docstring). Every parameter of the model is written, in 3DE's order,
    each with its key count (0 for a parameter without keys) and keys.

    Raises:
        InputError: a parameter missing or unknown to the model, a non-finite number, an unknown key mode.
    """
    model = lens.model
    unknown = [n for n in {**lens.values, **lens.keys, **lens.lut} if n not in model.parameters]
    if unknown:
        raise InputError(f"{model.label!r} has no parameter {', '.join(map(repr, unknown))}; it has "
                         f"{', '.join(model.parameters)}")
    missing = [n for n in model.parameters if n not in lens.values]
    if missing:
        raise InputError(f"a {model.label!r} lens file needs a value for {', '.join(missing)}")
    cam = lens.camera
    (w_fb, h_fb), (lx, ly) = cam.filmback_cm, cam.lens_center_offset_cm
    numbers = (w_fb, h_fb, cam.focal_cm, w_fb / h_fb, lx, ly, cam.pixel_aspect)
    keyed = [k for key_list in lens.keys.values() for key in key_list for k in (key.x, key.y, *key.tangent1, *key.tangent2)]
    sampled = [v for samples in lens.lut.values() for sample in samples for v in sample]
    if not all(math.isfinite(float(x)) for x in (*numbers, *lens.values.values(), *keyed, *sampled)):
        raise InputError("a 3DE lens file holds finite numbers only")
    lines = [_check_name(lens.name, "name"), " ".join(_number(x) for x in numbers),
             _check_name(lens.dynamic, "dynamic distortion mode"), model.label]
    for name in model.parameters:
        keys = tuple(lens.keys.get(name, ()))
        lines += [name, _number(lens.values[name]), str(len(keys))]
        for key in keys:
            if key.mode not in KEY_MODES:
                raise InputError(f"a 3DE curve key's mode is one of {', '.join(KEY_MODES)}, not {key.mode!r}")
            lines.append(" ".join(_number(v) for v in (key.x, key.y, *key.tangent1, *key.tangent2)) + f" {key.mode}")
    lines.append(END)
    if lens.lut:
        lines.append(LUT_BEGIN)
        for name in model.parameters:
            if name in lens.lut:
                samples = tuple(lens.lut[name])
                lines += [name, str(len(samples))] + [" ".join(_number(v) for v in s) for s in samples]
        lines.append(LUT_END)
    return "\n".join(lines) + "\n"


def lens_for_calibration(cal: Calibration, fmt: str = "3de-radial4", region=None, sensor_mm: float = 36.0,
                         fit_over: str = "trusted") -> tuple[TdeLensFile, Conversion]:
    """Our lens as a fixed 3DE lens (0 keys), and the conversion it holds (arguments as `tde_lens_text`)."""
    model = TDE_MODELS.get(fmt)
    if model is None:
        raise InputError(f"unknown 3DE lens format {fmt!r}; choose one of {', '.join(TDE_FORMATS)}")
    cam = tde_camera_from_intrinsics(cal.K, cal.image_size, sensor_mm)
    conversion = convert(cal, model.format, region, fit_over=fit_over)
    values = dict(conversion.parameters, **model.fixed)
    w, h = cal.image_size
    return TdeLensFile(f"zhang_calib {int(w)}x{int(h)} {fmt}", cam, model, values), conversion


def tde_lens_text(cal: Calibration, fmt: str = "3de-radial4", region=None, sensor_mm: float = 36.0,
                  fit_over: str = "trusted") -> tuple[str, Conversion]:
    """The lens file's text and the conversion it holds.

    Args:
        cal: the calibration (skew 0).
        fmt: a TDE_FORMATS name ("3de-radial4", "3de-classic", "3de-fisheye8").
        region: the trusted (H, W) mask, or None (exchange/fidelity.py).
        sensor_mm: the filmback width, millimetres.
        fit_over: "trusted" or "frame" (exchange/fidelity.convert).
    """
    lens, conversion = lens_for_calibration(cal, fmt, region, sensor_mm, fit_over)
    return lens_file_text(lens), conversion


def write_tde_lens(cal: Calibration, path: str | os.PathLike, fmt: str = "3de-radial4", region=None,
                   sensor_mm: float = 36.0, fit_over: str = "trusted") -> Conversion:
    """Write the lens file (arguments as `tde_lens_text`). Returns the conversion it holds."""
    text, conversion = tde_lens_text(cal, fmt, region, sensor_mm, fit_over)
    write_text(path, text)
    return conversion


# ---- reading ---------------------------------------------------------------------------------------

class _Lines:
    """The file's lines, read one at a time as 3DE's import script reads them."""

    def __init__(self, lines: list[str], where: str):
        self.lines, self.at, self.where = lines, 0, where

    def next(self, what: str) -> str:
        if self.at >= len(self.lines):
            raise InputError(f"{self.where} ends where 3DE's import expects {what} (line {self.at + 1}); "
                             f"a lens file ends with {END}")
        self.at += 1
        return self.lines[self.at - 1]

    def number(self, what: str, kind=float):
        line = self.next(what)
        try:
            return kind(line)
        except ValueError:
            raise InputError(f"{self.where} line {self.at}: {what} must be a number, not {line!r}") from None

    def numbers(self, what: str, count: int) -> list[float]:
        fields = self.next(what).split()
        try:
            values = [float(x) for x in fields[:count]]
        except ValueError:
            values = []
        if len(values) != count or not all(math.isfinite(v) for v in values):
            raise InputError(f"{self.where} line {self.at}: {what} must be {count} numbers")
        return values


def _known_model(label: str, where: str) -> TdeModel:
    for model in _READ_MODELS:
        if label == model.label:
            return model
    raise InputError(f"{where} uses 3DE's {label!r} model; we read "
                     f"{', '.join(repr(m.label) for m in _READ_MODELS)}")


def parse_lens_file(text: str, where: str = "the 3DE lens file") -> tuple[TdeLensFile, list[str]]:
    """A lens file's text as a TdeLensFile (without the image size, which 3DE keeps elsewhere), and
    the names its first line holds. Reads 3DE's layout (module docstring) and our older one.

    Raises:
        InputError: a malformed file, an unknown model, a parameter missing or unknown to the model.
    """
    lines = _Lines([line.strip() for line in text.splitlines()], where)
    name = lines.next("the lens name")
    try:
        w_fb, h_fb, focal, _aspect, lx, ly, pa = lines.numbers("the camera line", 7)
    except InputError:
        raise InputError(f"{where}: the second line must hold filmback width and height, focal length, film "
                         "aspect, lens centre offset x and y (cm) and pixel aspect") from None
    mode = lines.next("the dynamic distortion mode")
    dynamic = {"0": STATIC, "1": FOCAL_LENGTH}.get(mode, mode)
    model = _known_model(lines.next("the model's name"), where)
    camera = TdeCamera(focal, (w_fb, h_fb), (lx, ly), pa, (0, 0))
    values, keys, lut = {}, {}, {}
    body = lines.lines[lines.at:]
    if END not in body:  # the older layout: name and value lines only
        for i in range(0, len(body) - 1, 2):
            try:
                values[body[i]] = float(body[i + 1])
            except ValueError:
                raise InputError(f"{where}: the value of {body[i]!r} is not a number: {body[i + 1]!r}") from None
    else:
        while (parameter := lines.next("a parameter's name or " + END)) != END:
            values[parameter] = lines.number(f"the value of {parameter!r}")
            count = lines.number(f"the number of curve keys of {parameter!r}", int)
            if count < 0:
                raise InputError(f"{where} line {lines.at}: a key count is 0 or more, not {count}")
            parameter_keys = []
            for _ in range(count):
                fields = lines.next(f"a curve key of {parameter!r}").split()
                try:
                    x, y, t1x, t1y, t2x, t2y = (float(v) for v in fields[:6])
                except ValueError:
                    fields = []
                if len(fields) != 7 or fields[6] not in READ_KEY_MODES:
                    raise InputError(f"{where} line {lines.at}: a curve key is 'x y t1x t1y t2x t2y MODE'")
                parameter_keys.append(CurveKey(x, y, (t1x, t1y), (t2x, t2y), fields[6]))
            if parameter_keys:
                keys[parameter] = tuple(parameter_keys)
        rest = [line for line in lines.lines[lines.at:] if line]
        if rest and rest[0] == LUT_BEGIN:
            lines.at = lines.lines.index(LUT_BEGIN, lines.at) + 1
            while (parameter := lines.next("a parameter's name or " + LUT_END)) != LUT_END:
                count = lines.number(f"the number of samples of {parameter!r}", int)
                lut[parameter] = tuple(tuple(lines.numbers("a 2-D lookup table sample (focal focus value)", 3))
                                       for _ in range(max(0, count)))
    unknown = [n for n in {**values, **lut} if n not in model.parameters]
    if unknown:
        raise InputError(f"{where}: {model.label!r} has no parameter {', '.join(map(repr, unknown))}")
    missing = [n for n in model.parameters if n not in values]
    if missing:
        raise InputError(f"{where} lacks the parameter(s) {', '.join(missing)}")
    return TdeLensFile(name, camera, model, values, dynamic, keys, lut), name.split()


def parse_tde_lens(text: str, where: str = "the 3DE lens file", image_size=None):
    """(TdeCamera, lens_models name, {parameter: value}) of a fixed lens's file.

    Args:
        image_size: (W, H) pixels; None takes it from a name like ours ("... 640x480 ...").
    Raises:
        InputError: as `parse_lens_file`; a lens our model cannot be (cylindric bending, a squeeze); a
            missing image size.
    """
    lens, _ = parse_lens_file(text, where)
    if lens.model in TDE_ANAMORPHIC_MODELS.values():
        raise InputError(f"{where} holds 3DE's {lens.model.label!r} model: read it with read_tde_lens")
    for name, fixed in lens.model.fixed.items():
        if lens.values[name] != fixed or name in lens.keys or name in lens.lut:
            raise InputError(f"{where}: {name} = {lens.values[name]:g}; our lens has no "
                             f"{name.split(' - ')[0].lower()} (it must be {fixed:g})")
    c = lens.camera
    cam = TdeCamera(c.focal_cm, c.filmback_cm, c.lens_center_offset_cm, c.pixel_aspect, _image_size(lens, where, image_size))
    return cam, lens.model.lens_model, {n: lens.values[n] for n in lens.model.fitted}


def _image_size(lens: TdeLensFile, where: str, image_size=None) -> tuple[int, int]:
    """(W, H): `image_size` if given, else the one a name like ours carries ("... 640x480 ...")."""
    if image_size is None:
        match = re.search(r"(\d+)x(\d+)", lens.name)
        if not match:
            raise InputError(f"{where} does not say the image size (3DE keeps it with the camera, not the lens); "
                             "give it")
        image_size = (match.group(1), match.group(2))
    return int(image_size[0]), int(image_size[1])

#: Our anamorphic models -> 3DE's model of the same formula (core/lens/anamorphic.py), written exactly.
TDE_ANAMORPHIC = {ours: row.label for ours, row in TDE_ANAMORPHIC_MODELS.items()}
#: 3DE's coefficients of those models and ours of the same meaning (TdeModel.parameters gives the file's order).
_ANAMORPHIC_ORDER = (("Cx02 - Degree 2", "cx02"), ("Cy02 - Degree 2", "cy02"), ("Cx22 - Degree 2", "cx22"),
                     ("Cy22 - Degree 2", "cy22"), ("Cx04 - Degree 4", "cx04"), ("Cy04 - Degree 4", "cy04"),
                     ("Cx24 - Degree 4", "cx24"), ("Cy24 - Degree 4", "cy24"), ("Cx44 - Degree 4", "cx44"),
                     ("Cy44 - Degree 4", "cy44"), ("Lens Rotation", "rotation_deg"))
_SQUEEZES = ("Squeeze-X", "Squeeze-Y")
_RESCALE = "Rescale"


def check_tde_anamorphic(cal: Calibration) -> None:
    """An InputError unless `cal`'s lens is one of our anamorphic models, which 3DE's anamorphic file holds."""
    from ..core.lens.distortion import FAMILIES

    if cal.model not in TDE_ANAMORPHIC:
        kind = FAMILIES.get(cal.model, "unknown")
        raise InputError(f"3DE's anamorphic lens file holds our anamorphic models (anamorphic4, anamorphic4-rescaled), "
                         f"not this {kind} {cal.model!r} lens; export 3de-radial4 or 3de-classic for it")


def tde_anamorphic_parameters(cal: Calibration, sensor_mm: float = 36.0) -> tuple[TdeCamera, dict[str, float]]:
    """3DE's camera and its anamorphic model's parameters for an anamorphic calibration: the same formula,
    so nothing is fitted. The polynomial's coefficients go to 3DE's diagonally normalised coordinates
    (ours / scale^degree, scale = focal / r_fb); the lens rotation is 3DE's angle as it is; the squeeze is
    3DE's pixel aspect fy / fx, and Squeeze-X and Squeeze-Y are 1 (core/lens/anamorphic.py)."""
    from ..core.lens import anamorphic
    from ..core.lens.distortion import anamorphic_values, full_vector

    check_tde_anamorphic(cal)
    cam = tde_camera_from_intrinsics(cal.K, cal.image_size, sensor_mm)
    p, rescaled = anamorphic_values(cal.model, full_vector(cal.model, cal.distortion))
    dn = anamorphic.to_dn(p, cam.scale)
    values = {theirs: float(dn[anamorphic.COEFFICIENTS.index(ours)]) for theirs, ours in _ANAMORPHIC_ORDER}
    values.update({name: 1.0 for name in _SQUEEZES})
    if rescaled:
        values[_RESCALE] = float(p[anamorphic.RESCALE])
    return cam, values


def tde_anamorphic_text(cal: Calibration, sensor_mm: float = 36.0) -> str:
    """The lens file of an anamorphic calibration, in 3DE's layout (module docstring), every key count 0."""
    cam, values = tde_anamorphic_parameters(cal, sensor_mm)
    w, h = cal.image_size
    row = TDE_ANAMORPHIC_MODELS[cal.model]
    return lens_file_text(TdeLensFile(f"zhang_calib {int(w)}x{int(h)} {row.format}", cam, row, values))


def write_tde_anamorphic(cal: Calibration, path: str | os.PathLike, sensor_mm: float = 36.0) -> None:
    """Write `tde_anamorphic_text(cal)` to `path` atomically."""
    write_text(path, tde_anamorphic_text(cal, sensor_mm))


def _read_anamorphic(lens: TdeLensFile, image_size, where: str) -> Calibration:
    """Our anamorphic calibration of a 3DE anamorphic lens file: the same model, exact."""
    from ..core.lens import anamorphic

    model = next(ours for ours, row in TDE_ANAMORPHIC_MODELS.items() if row.label == lens.model.label)
    params = lens.values
    for name in _SQUEEZES:
        if params[name] != 1.0:
            raise InputError(f"{where}: {name} = {params[name]:g}; our anamorphic lens holds the squeeze as the pixel "
                             "aspect, with Squeeze-X and Squeeze-Y 1 (reset them in 3DE and solve the pixel aspect)")
    c = lens.camera
    cam = TdeCamera(c.focal_cm, c.filmback_cm, c.lens_center_offset_cm, c.pixel_aspect, image_size)
    K = intrinsics_from_tde_camera(cam)
    dn = np.zeros(len(anamorphic.COEFFICIENTS))
    for theirs, ours in _ANAMORPHIC_ORDER:
        dn[anamorphic.COEFFICIENTS.index(ours)] = params[theirs]
    p = anamorphic.from_dn(dn, cam.scale)
    distortion = {ours: float(p[anamorphic.COEFFICIENTS.index(ours)]) for _, ours in _ANAMORPHIC_ORDER}
    distortion["squeeze"] = float(K[1, 1] / K[0, 0])
    if model.endswith("rescaled"):
        distortion["rescale"] = params[_RESCALE]
    return calibration_from_intrinsics(K, cam.image_size, model, distortion)


def looks_like_tde_lens(path: str | os.PathLike) -> bool:
    """True when the file's fourth line names one of the 3DE models we read."""
    try:
        lines = Path(path).read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError):
        return False
    return len(lines) >= 4 and lines[3].strip() in {m.label for m in _READ_MODELS}


def read_tde_lens(path: str | os.PathLike, image_size=None) -> Calibration:
    """Read a 3DE lens file into a calibration: K exactly, the distortion as our brown model fitted to
    the 3DE lens over the whole frame (exact for a radial or classic lens without distortion). A lens
    whose parameters vary (curve keys, a 2-D table) is read at the value its file gives for its own
    focal length, and says so.

    Raises:
        InputError: unreadable or malformed, an unknown model.
    """
    path = Path(path)
    text = read_text(path)
    lens, _ = parse_lens_file(text, str(path))
    if lens.model in TDE_ANAMORPHIC_MODELS.values():
        return _read_anamorphic(lens, _image_size(lens, str(path), image_size), str(path))
    cam, model_name, params = parse_tde_lens(text, str(path), image_size)
    K = intrinsics_from_tde_camera(cam)
    model = lens_model(model_name)
    values = [params[n] for n in model.parameters]
    pinhole = not np.any(values) and model_name != "tde-fisheye8"
    distortion, worst = ({}, 0.0) if pinhole else lens_from_foreign(model, values, cam.scale, K, cam.image_size)
    cal = calibration_from_intrinsics(K, cam.image_size, "none" if pinhole else "brown", distortion)
    if not pinhole:
        cal.warnings.append(f"the 3DE {model.label} lens was fitted with our brown model: up to {worst:.4f} px "
                            "apart over the frame")
    if lens.keys or lens.lut:
        cal.warnings.append(f"the 3DE lens varies ({lens.dynamic}); only its values at focal length "
                            f"{cam.focal_cm:g} cm were read")
    return cal
