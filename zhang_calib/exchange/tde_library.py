"""A lens library as one 3DEqualizer lens file whose distortion varies with focal length or focus.

3DE's dynamic distortion mode DISTORTION_DYNAMIC_FOCAL_LENGTH keys every distortion parameter on a curve
over the camera's focal length, in centimetres (exchange/tde.py lays the file out);
DISTORTION_DYNAMIC_FOCUS_DISTANCE over the focus distance, in centimetres (a library that varies focus at
one focal length; infinity is INFINITY_CM, as in the .ulens). The keys are the settings
core/library/keys.py picks (the stations and enough settings between them that a straight line between
neighbouring keys stays within KEY_TOLERANCE_PX of our spline, judged along focus in centimetres). At
each key the library's lens is taken as `library at` gives it (core/library/evaluate.calibration_at,
with its trusted region) and converted to the 3DE model by the conversion the single-lens 3DE export
uses (exchange/fidelity.convert, on KEY_SAMPLES samples of the plate); a key's x is that lens's 3DE
focal length (fx times the filmback width over the image width) or its focus distance, its y the
converted parameter. Every key is LINEAR, a straight line between it and the next, and its tangents run
along the chords to its neighbours, so that a Bezier or Hermite reading of the curve is the same
straight line (exchange/tde.py: chord_keys).

What the file cannot hold: 3DE's lens has one filmback, one lens centre offset and one pixel aspect for
the whole range. The file writes the mean of the keys' principal points and pixel aspects, and
`centre_miss_px` says how far (pixels, at the frame's corners) the pinhole 3DE builds at a key is from
the key's own: a zoom whose principal point drifts is that far off in 3DE, whatever the distortion.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from ..core.errors import InputError
from ..core.files import write_text
from ..core.library.evaluate import calibration_at
from ..core.library.keys import KEY_TOLERANCE_PX, key_settings
from ..core.library.record import LensLibrary
from ..core.tools.tde import TDE_MODELS, TdeCamera, intrinsics_from_tde_camera, tde_camera_from_intrinsics
from .fidelity import Conversion, convert, plate_samples
from .ulens import _focus_cm_of
from .tde import FOCAL_LENGTH, FOCUS_DISTANCE, TDE_FORMATS, TdeLensFile, chord_keys, lens_file_text

#: Plate samples each key's conversion is fitted and judged on (the single-lens export's 40,000 would
#: make a library of a few hundred keys take minutes).
KEY_SAMPLES = 6_000


@dataclass(frozen=True)
class LibraryKey:
    """One key of the file: the setting, 3DE's focal length there, the key's x, the conversion it holds.

    Attributes:
        focus_m: the focus distance (math.inf: infinity), or None for a library that does not vary focus.
        x: the curve's x: focal_cm, or the focus distance in cm.
    """

    focal_mm: float
    focal_cm: float
    conversion: Conversion
    focus_m: float | None = None
    x: float = 0.0


@dataclass(frozen=True)
class TdeLibraryLens:
    """What `library_lens_file` built.

    Attributes:
        lens: the file's content.
        keys: every key, in the order of x.
        centre_miss_px: the largest distance, over the keys and the frame's corners, between where a ray
            lands through 3DE's pinhole (the file's one lens centre and pixel aspect) and through the key's
            own K.
    """

    lens: TdeLensFile
    keys: tuple[LibraryKey, ...]
    centre_miss_px: float

    @property
    def worst_px(self) -> float:
        """The largest error of any key's conversion where it is judged (the fidelity table's figure)."""
        return max(k.conversion.judged.worst for k in self.keys)


def _check(library: LensLibrary, fmt: str):
    model = TDE_MODELS.get(fmt)
    if model is None:
        raise InputError(f"unknown 3DE lens format {fmt!r}; choose one of {', '.join(TDE_FORMATS)}")
    grid = library.grid()
    if grid.varies_focus and grid.varies_zoom:
        raise InputError("the library varies both focal length and focus; its 3DE lens file varies with one of them: "
                         "export --format ulens for the whole grid")
    if not grid.varies_zoom and not grid.varies_focus:
        raise InputError("the library has one setting: export its station with `library at` and `export` for a "
                         "fixed 3DE lens")
    if any(abs(s.calibration.skew) > 0 for s in library.stations):
        raise InputError("3DEqualizer's camera has no skew; build the library without --free-skew")
    return model


def _centre_miss(K: np.ndarray, K_tde: np.ndarray, image_size) -> float:
    """Pixels between the two pinholes' images of the rays through the frame's corners (by K)."""
    w, h = image_size
    corners = np.array([[-0.5, -0.5], [w - 0.5, -0.5], [-0.5, h - 0.5], [w - 0.5, h - 0.5]])
    x = (corners - K[[0, 1], [2, 2]]) / K[[0, 1], [0, 1]]
    there = x * K_tde[[0, 1], [0, 1]] + K_tde[[0, 1], [2, 2]]
    return float(np.hypot(*(there - corners).T).max())


def library_lens_file(library: LensLibrary, fmt: str = "3de-radial4", sensor_mm: float = 36.0,
                      fit_over: str = "trusted", tolerance_px: float = KEY_TOLERANCE_PX) -> TdeLibraryLens:
    """The library as one 3DE lens file keyed on focal length (module docstring).

    Args:
        fmt: a TDE_FORMATS name.
        sensor_mm: the filmback width, millimetres.
        fit_over: "trusted" or "frame" (exchange/fidelity.convert).
    Raises:
        InputError: an unknown format; a library that varies both focal length and focus, has one setting or
            has skew; a
            lens the model cannot hold over its trusted region (a fisheye past 75 degrees in a pinhole
            model); a focal length that does not grow with the zoom.
    """
    model = _check(library, fmt)
    along_focus = library.grid().varies_focus
    zooms, focus_d = key_settings(library, tolerance_px, _focus_cm_of if along_focus else None)
    if along_focus:
        settings = sorted(((zooms[0], math.inf if d == 0 else 1.0 / d) for d in focus_d), key=lambda s: s[1])
    else:
        settings = [(z, None) for z in zooms]
    cals = [calibration_at(library, z, f) for z, f in settings]
    size = library.image_size
    w_fb = sensor_mm / 10.0
    focal_cm = [float(cal.fx * w_fb / size[0]) for cal in cals]
    xs = [_focus_cm_of(1.0 / f if math.isfinite(f) else 0.0) for _, f in settings] if along_focus else focal_cm
    if not along_focus and any(b <= a for a, b in zip(xs, xs[1:])):
        raise InputError("the library's focal length (fx) does not grow with the zoom setting everywhere; 3DE keys "
                         "its distortion on focal length, so this lens cannot be written as one 3DE file")
    keys = []
    for (z, f), f_cm, x, cal in zip(settings, focal_cm, xs, cals):
        conversion = convert(cal, model.format, samples=plate_samples(cal, None, KEY_SAMPLES), fit_over=fit_over)
        if conversion.judged_reach < 0.999:
            raise InputError(f"the library's {library.model} lens at {z:g} mm sees more than 75 degrees from the axis "
                             f"where it is trusted, which {model.label!r} does not hold; use --format 3de-fisheye8")
        keys.append(LibraryKey(float(z), f_cm, conversion, f, float(x)))
    # 3DE's one camera: the filmback, the mean lens centre and pixel aspect; the focal length of the widest key.
    centre = np.mean([[cal.cx, cal.cy] for cal in cals], axis=0)
    aspect = float(np.mean([cal.fy / cal.fx for cal in cals]))
    fx0 = cals[0].fx
    K_ref = np.array([[fx0, 0.0, centre[0]], [0.0, fx0 * aspect, centre[1]], [0.0, 0.0, 1.0]])
    camera = tde_camera_from_intrinsics(K_ref, size, sensor_mm)
    miss = 0.0
    for f_cm, cal in zip(focal_cm, cals):
        at_key = TdeCamera(f_cm, camera.filmback_cm, camera.lens_center_offset_cm, camera.pixel_aspect, tuple(size))
        miss = max(miss, _centre_miss(np.asarray(cal.K, float), intrinsics_from_tde_camera(at_key), size))
    curves = {name: chord_keys([k.x for k in keys], [k.conversion.parameters[name] for k in keys])
              for name in model.fitted}
    values = dict(keys[0].conversion.parameters, **model.fixed)
    name = f"zhang_calib {int(size[0])}x{int(size[1])} {fmt} {library.name}".strip()
    if "\n" in name:
        name = name.replace("\n", " ")
    lens = TdeLensFile(" ".join(name.split()), camera, model, values, FOCUS_DISTANCE if along_focus else FOCAL_LENGTH,
                       curves)
    return TdeLibraryLens(lens, tuple(keys), miss if math.isfinite(miss) else math.inf)


def write_library_lens(library: LensLibrary, path: str | os.PathLike, fmt: str = "3de-radial4",
                       sensor_mm: float = 36.0, fit_over: str = "trusted") -> TdeLibraryLens:
    """Write the file (arguments as `library_lens_file`); returns what it holds."""
    built = library_lens_file(library, fmt, sensor_mm, fit_over)
    write_text(path, lens_file_text(built.lens))
    return built
