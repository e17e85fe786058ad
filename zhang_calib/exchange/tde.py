"""3DEqualizer lens files for "3DE4 Radial - Standard, Degree 4" and "3DE Classic LD Model" (fitted), and
"3DE4 Anamorphic - Standard, Degree 4" and "- Rescaled, Degree 4" (our anamorphic models: exact).

The file is 3DE4's plain-text lens export, line by line:

    zhang_calib 640x480 <model>                     the lens name (ours carries the image size)
    <w_fb> <h_fb> <focal> <film aspect> <lco x> <lco y> <pixel aspect>      centimetres
    0                                               dynamic distortion: off
    3DE4 Radial - Standard, Degree 4                the model's name, as 3DE spells it
    Distortion - Degree 2                           then each parameter's name ...
    0.2017...                                       ... and its value on the next line

(the layout a lens-file reader such as the anima pipeline library's TDE4Lens parses). Filmback, focal
length and lens centre offset are 3DE's (core/tools/tde.py); the coefficients are fitted to our lens
(exchange/fidelity.py) and act in 3DE's diagonally normalised coordinates, in 3DE's direction
(undistorting). The cylindric bending of the Radial model is 0 and the Classic model's anamorphic squeeze
is 1: our lenses have neither.
"""
from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from ..core.errors import InputError
from ..core.files import read_text, write_text
from ..core.tools.lens_models import lens_model
from ..core.tools.tde import TdeCamera, intrinsics_from_tde_camera, tde_camera_from_intrinsics
from ..core.types import Calibration
from .fidelity import Conversion, convert, lens_from_foreign
from .opencv_files import calibration_from_intrinsics

#: Our format name -> (fidelity target, lens_models name).
TDE_FORMATS = {"3de-radial4": ("3de-radial4", "tde-radial4"), "3de-classic": ("3de-classic", "tde-classic")}
#: Parameters written with a fixed value, after the fitted ones.
_FIXED = {"tde-radial4": {"Phi - Cylindric Direction": 0.0, "B - Cylindric Bending": 0.0},
          "tde-classic": {"Anamorphic Squeeze": 1.0}}
#: The order 3DE lists each model's parameters in.
_ORDER = {
    "tde-radial4": ("Distortion - Degree 2", "U - Degree 2", "V - Degree 2", "Quartic Distortion - Degree 4",
                    "U - Degree 4", "V - Degree 4", "Phi - Cylindric Direction", "B - Cylindric Bending"),
    "tde-classic": ("Distortion", "Anamorphic Squeeze", "Curvature X", "Curvature Y", "Quartic Distortion"),
}


def _number(x: float) -> str:
    return repr(float(x))


def tde_lens_text(cal: Calibration, fmt: str = "3de-radial4", region=None, sensor_mm: float = 36.0,
                  fit_over: str = "trusted") -> tuple[str, Conversion]:
    """The lens file's text and the conversion it holds.

    Args:
        cal: the calibration (skew 0).
        fmt: "3de-radial4" or "3de-classic".
        region: the trusted (H, W) mask, or None (exchange/fidelity.py).
        sensor_mm: the filmback width, millimetres.
        fit_over: "trusted" or "frame" (exchange/fidelity.convert).
    """
    if fmt not in TDE_FORMATS:
        raise InputError(f"unknown 3DE lens format {fmt!r}; choose one of {', '.join(TDE_FORMATS)}")
    target_name, model_name = TDE_FORMATS[fmt]
    cam = tde_camera_from_intrinsics(cal.K, cal.image_size, sensor_mm)
    conversion = convert(cal, target_name, region, fit_over=fit_over)
    values = dict(conversion.parameters, **_FIXED[model_name])
    w, h = cal.image_size
    (w_fb, h_fb), (lx, ly) = cam.filmback_cm, cam.lens_center_offset_cm
    lines = [
        f"zhang_calib {int(w)}x{int(h)} {fmt}",
        " ".join(_number(x) for x in (w_fb, h_fb, cam.focal_cm, w_fb / h_fb, lx, ly, cam.pixel_aspect)),
        "0",
        lens_model(model_name).label,
    ]
    for name in _ORDER[model_name]:
        lines += [name, _number(values[name])]
    return "\n".join(lines) + "\n", conversion


def write_tde_lens(cal: Calibration, path: str | os.PathLike, fmt: str = "3de-radial4", region=None,
                   sensor_mm: float = 36.0, fit_over: str = "trusted") -> Conversion:
    """Write the lens file (arguments as `tde_lens_text`). Returns the conversion it holds."""
    text, conversion = tde_lens_text(cal, fmt, region, sensor_mm, fit_over)
    write_text(path, text)
    return conversion


def parse_tde_lens(text: str, where: str = "the 3DE lens file", image_size=None):
    """(TdeCamera, lens_models name, {parameter: value}) of a lens file's text.

    Args:
        image_size: (W, H) pixels; None takes it from a name like ours ("... 640x480 ...").
    Raises:
        InputError: a malformed file, an unknown model, a missing image size.
    """
    lines = [line.strip() for line in text.splitlines()]
    if len(lines) < 4:
        raise InputError(f"{where} is not a 3DE lens file: it needs a name, a camera line, a mode and a model")
    try:
        w_fb, h_fb, focal, _aspect, lx, ly, pa = (float(x) for x in lines[1].split()[:7])
    except ValueError:
        raise InputError(f"{where}: the second line must hold filmback width and height, focal length, film "
                         "aspect, lens centre offset x and y (cm) and pixel aspect") from None
    by_label = {m.label: m.name for m in (lens_model("tde-radial4"), lens_model("tde-classic"))}
    if lines[3] in TDE_ANAMORPHIC.values():
        return _camera(lines, (w_fb, h_fb, focal, lx, ly, pa), where, image_size), lines[3], {}
    if lines[3] not in by_label:
        raise InputError(f"{where} uses 3DE's {lines[3]!r} model; we read {' and '.join(repr(k) for k in by_label)}")
    model_name = by_label[lines[3]]
    params = {}
    for name, value in zip(lines[4::2], lines[5::2]):
        try:
            params[name] = float(value)
        except ValueError:
            raise InputError(f"{where}: the value of {name!r} is not a number: {value!r}") from None
    missing = [n for n in _ORDER[model_name] if n not in params]
    if missing:
        raise InputError(f"{where} lacks the parameter(s) {', '.join(missing)}")
    for name, fixed in _FIXED[model_name].items():
        if params[name] != fixed:
            raise InputError(f"{where}: {name} = {params[name]:g}; our lens has no {name.split(' - ')[0].lower()} "
                             f"(it must be {fixed:g})")
    return _camera(lines, (w_fb, h_fb, focal, lx, ly, pa), where, image_size), model_name, params


def _camera(lines: list[str], numbers, where: str, image_size) -> TdeCamera:
    """The file's camera, its image size from the name line (ours carries it) when not given."""
    w_fb, h_fb, focal, lx, ly, pa = numbers
    if image_size is None:
        match = re.search(r"(\d+)x(\d+)", lines[0])
        if not match:
            raise InputError(f"{where} does not say the image size (3DE keeps it with the camera, not the lens); "
                             "give it")
        image_size = (int(match.group(1)), int(match.group(2)))
    return TdeCamera(focal, (w_fb, h_fb), (lx, ly), pa, (int(image_size[0]), int(image_size[1])))


#: Our anamorphic models -> 3DE's model of the same formula (core/lens/anamorphic.py), written exactly.
TDE_ANAMORPHIC = {"anamorphic4": "3DE4 Anamorphic - Standard, Degree 4",
                  "anamorphic4-rescaled": "3DE4 Anamorphic - Rescaled, Degree 4"}
#: 3DE's parameters of those models, in its order, and ours of the same meaning.
_ANAMORPHIC_ORDER = (("Cx02 - Degree 2", "cx02"), ("Cy02 - Degree 2", "cy02"), ("Cx22 - Degree 2", "cx22"),
                     ("Cy22 - Degree 2", "cy22"), ("Cx04 - Degree 4", "cx04"), ("Cy04 - Degree 4", "cy04"),
                     ("Cx24 - Degree 4", "cx24"), ("Cy24 - Degree 4", "cy24"), ("Cx44 - Degree 4", "cx44"),
                     ("Cy44 - Degree 4", "cy44"), ("Lens Rotation", "rotation_deg"))
_SQUEEZES = ("Squeeze-X", "Squeeze-Y")
_RESCALE = "Rescale"


def tde_anamorphic_parameters(cal: Calibration, sensor_mm: float = 36.0) -> tuple[TdeCamera, dict[str, float]]:
    """3DE's camera and its anamorphic model's parameters for an anamorphic calibration: the same formula,
    so nothing is fitted. The polynomial's coefficients go to 3DE's diagonally normalised coordinates
    (ours / scale^degree, scale = focal / r_fb); the lens rotation is 3DE's angle as it is; the squeeze is
    3DE's pixel aspect fy / fx, and Squeeze-X and Squeeze-Y are 1 (core/lens/anamorphic.py)."""
    from ..core.lens import anamorphic
    from ..core.lens.distortion import FAMILIES, anamorphic_values, full_vector

    if cal.model not in TDE_ANAMORPHIC:
        kind = FAMILIES.get(cal.model, "unknown")
        raise InputError(f"3DE's anamorphic lens file holds our anamorphic models (anamorphic4, anamorphic4-rescaled), "
                         f"not this {kind} {cal.model!r} lens; export 3de-radial4 or 3de-classic for it")
    cam = tde_camera_from_intrinsics(cal.K, cal.image_size, sensor_mm)
    p, rescaled = anamorphic_values(cal.model, full_vector(cal.model, cal.distortion))
    dn = anamorphic.to_dn(p, cam.scale)
    values = {theirs: float(dn[anamorphic.COEFFICIENTS.index(ours)]) for theirs, ours in _ANAMORPHIC_ORDER}
    values.update({name: 1.0 for name in _SQUEEZES})
    if rescaled:
        values[_RESCALE] = float(p[anamorphic.RESCALE])
    return cam, values


def tde_anamorphic_text(cal: Calibration, sensor_mm: float = 36.0) -> str:
    """The lens file of an anamorphic calibration, in the layout of `tde_lens_text` (module docstring)."""
    cam, values = tde_anamorphic_parameters(cal, sensor_mm)
    w, h = cal.image_size
    (w_fb, h_fb), (lx, ly) = cam.filmback_cm, cam.lens_center_offset_cm
    lines = [
        f"zhang_calib {int(w)}x{int(h)} 3de-anamorphic4",
        " ".join(_number(x) for x in (w_fb, h_fb, cam.focal_cm, w_fb / h_fb, lx, ly, cam.pixel_aspect)),
        "0",
        TDE_ANAMORPHIC[cal.model],
    ]
    for name, value in values.items():
        lines += [name, _number(value)]
    return "\n".join(lines) + "\n"


def write_tde_anamorphic(cal: Calibration, path: str | os.PathLike, sensor_mm: float = 36.0) -> None:
    """Write `tde_anamorphic_text(cal)` to `path` atomically."""
    write_text(path, tde_anamorphic_text(cal, sensor_mm))


def _read_anamorphic(lines: list[str], cam: TdeCamera, where: str) -> Calibration:
    """Our anamorphic calibration of a 3DE anamorphic lens file: the same model, exact."""
    from ..core.lens import anamorphic

    model = next(ours for ours, theirs in TDE_ANAMORPHIC.items() if theirs == lines[3])
    params = {}
    for name, value in zip(lines[4::2], lines[5::2]):
        try:
            params[name] = float(value)
        except ValueError:
            raise InputError(f"{where}: the value of {name!r} is not a number: {value!r}") from None
    wanted = [theirs for theirs, _ in _ANAMORPHIC_ORDER] + list(_SQUEEZES) + ([_RESCALE] if model.endswith("rescaled") else [])
    missing = [n for n in wanted if n not in params]
    if missing:
        raise InputError(f"{where} lacks the parameter(s) {', '.join(missing)}")
    for name in _SQUEEZES:
        if params[name] != 1.0:
            raise InputError(f"{where}: {name} = {params[name]:g}; our anamorphic lens holds the squeeze as the pixel "
                             "aspect, with Squeeze-X and Squeeze-Y 1 (reset them in 3DE and solve the pixel aspect)")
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
    return len(lines) >= 4 and lines[3].strip() in (lens_model("tde-radial4").label, lens_model("tde-classic").label,
                                                    *TDE_ANAMORPHIC.values())


def read_tde_lens(path: str | os.PathLike, image_size=None) -> Calibration:
    """Read a 3DE lens file into a calibration: K exactly, the distortion as our brown model fitted to
    the 3DE lens over the whole frame (exact for a lens without distortion).

    Raises:
        InputError: unreadable or malformed, an unknown model.
    """
    path = Path(path)
    text = read_text(path)
    cam, model_name, params = parse_tde_lens(text, str(path), image_size)
    if model_name in TDE_ANAMORPHIC.values():
        return _read_anamorphic([line.strip() for line in text.splitlines()], cam, str(path))
    K = intrinsics_from_tde_camera(cam)
    model = lens_model(model_name)
    values = [params[n] for n in model.parameters]
    distortion, worst = lens_from_foreign(model, values, cam.scale, K, cam.image_size)
    cal = calibration_from_intrinsics(K, cam.image_size, "brown" if np.any(values) else "none",
                                      distortion if np.any(values) else {})
    if np.any(values):
        cal.warnings.append(f"the 3DE {model.label} lens was fitted with our brown model: up to {worst:.4f} px "
                            "apart over the frame")
    return cal
