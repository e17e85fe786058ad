"""3DEqualizer lens files for "3DE4 Radial - Standard, Degree 4" and "3DE Classic LD Model".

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
    if image_size is None:
        match = re.search(r"(\d+)x(\d+)", lines[0])
        if not match:
            raise InputError(f"{where} does not say the image size (3DE keeps it with the camera, not the lens); "
                             "give it")
        image_size = (int(match.group(1)), int(match.group(2)))
    cam = TdeCamera(focal, (w_fb, h_fb), (lx, ly), pa, (int(image_size[0]), int(image_size[1])))
    return cam, model_name, params


def looks_like_tde_lens(path: str | os.PathLike) -> bool:
    """True when the file's fourth line names one of the 3DE models we read."""
    try:
        lines = Path(path).read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError):
        return False
    return len(lines) >= 4 and lines[3].strip() in (lens_model("tde-radial4").label, lens_model("tde-classic").label)


def read_tde_lens(path: str | os.PathLike, image_size=None) -> Calibration:
    """Read a 3DE lens file into a calibration: K exactly, the distortion as our brown model fitted to
    the 3DE lens over the whole frame (exact for a lens without distortion).

    Raises:
        InputError: unreadable or malformed, an unknown model.
    """
    path = Path(path)
    text = read_text(path)
    cam, model_name, params = parse_tde_lens(text, str(path), image_size)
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
