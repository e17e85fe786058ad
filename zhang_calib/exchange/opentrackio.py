"""OpenTrackIO lens descriptions (SMPTE RIS-OSVP, the camdkit reference library): one sample per
station of a lens library, or per frame of a shot, each a JSON object valid against OpenTrackIO's
schema (tests/data/opentrackio/schema.json, the classic schema its regression tests check).

The lens is OpenLensIO's (OpenLensIO v1.0, "projection matrix characterisation"): screen coordinates
in millimetres from the frame's centre, x right, y down; eps_d = D(F (x, y)) + Delta_P, D the
Brown-Conrady distortion in those millimetres. Our lens maps the ray (x, y) to pixels
u = fx x_d + cx, v = fy y_d + cy; with a sensor w mm wide over W pixels (and h = w (H/W)(fx/fy) over H,
so that F is one focal length in both directions):

- pinholeFocalLength F = fx w / W, millimetres;
- projectionOffset Delta_P = ((cx - (W - 1)/2) w / W, (cy - (H - 1)/2) h / H), millimetres from the
  centre (pixel centres at integers: the frame's centre is at (W - 1)/2);
- distortion model "Brown-Conrady U-D" (undistorted to distorted, our direction), radial
  [k1 / F^2, 0, k2 / F^4, 0, k3 / F^6, 0] (OpenLensIO alternates numerator and denominator terms),
  tangential [p1 / F, p2 / F]: OpenCV's coefficients in millimetre units. The radial terms scale a
  coordinate (k r^2 = l (F r)^2); the tangential terms are displacements, which in millimetres are F
  times ours (q (F x)(F y) = F p x y), so q = p / F as OpenLensIO's equation (16) has them. camdkit's
  "OpenCV to OpenTrackIO" note divides them by F^2, which that equation contradicts (0.4 px at the frame
  corners of the test lens); the test applies equation (16) itself;
- distortionOffset (0, 0): our distortion is centred on the principal point;
- focusDistance in metres, and the zoom encoder as where the focal length lies in the library's range
  (0 wide, 1 long; a focus encoder likewise, 0 the farthest station, 1 the nearest, in dioptres). The
  encoders are the lens's end stops only when the stations span them.
"""
from __future__ import annotations

import math
import os
import uuid
from pathlib import Path

from ..core.errors import InputError
from ..core.files import check_output_folder, write_json
from ..core.library.interpolate import dioptres
from ..core.library.record import LensLibrary
from ..core.lens.distortion import POLYNOMIAL, family
from ..core.types import Calibration

PROTOCOL = {"name": "OpenTrackIO", "version": [0, 9, 3]}
DISTORTION_MODEL = "Brown-Conrady U-D"
#: Names the deterministic sample ids are made in (uuid5), so a file written twice is the same file.
_NAMESPACE = uuid.UUID("6f1c2a8e-3b51-4c8e-9a57-0c3c8f1e2d41")


def _check(cal: Calibration) -> None:
    if family(cal.model) != POLYNOMIAL or "k4" in cal.distortion:
        raise InputError(f"OpenTrackIO's lens is Brown-Conrady (k1-k3, p1, p2); a {cal.model} lens cannot be "
                         "written; build the library with --model brown")


def lens_sample(cal: Calibration, sensor_mm: float, *, name: str, focus_m: float | None = None,
                encoders: dict | None = None, lens_name: str | None = None, frame: int | None = None) -> dict:
    """One OpenTrackIO sample describing `cal`'s lens (module docstring).

    Args:
        sensor_mm: the sensor's width, millimetres.
        name: what the sample describes (a station's name, a frame), for its id.
        focus_m: the focus distance, metres (None: unknown; infinity is left out, the schema wants a number).
        encoders: {"zoom": 0..1, "focus": 0..1} where known.
        frame: the frame number, kept in the tracker's notes.
    """
    _check(cal)
    W, H = cal.image_size
    fx, fy = cal.fx, cal.fy
    F = fx * sensor_mm / W
    height_mm = sensor_mm * (H / W) * (fx / fy)
    d = cal.distortion
    k1, k2, k3 = d.get("k1", 0.0), d.get("k2", 0.0), d.get("k3", 0.0)
    p1, p2 = d.get("p1", 0.0), d.get("p2", 0.0)
    lens = {
        "pinholeFocalLength": F,
        "projectionOffset": {"x": (cal.cx - (W - 1) / 2) * sensor_mm / W, "y": (cal.cy - (H - 1) / 2) * height_mm / H},
        "distortionOffset": {"x": 0.0, "y": 0.0},
        "distortion": [{"model": DISTORTION_MODEL,
                        "radial": [k1 / F ** 2, 0.0, k2 / F ** 4, 0.0, k3 / F ** 6, 0.0],
                        "tangential": [p1 / F, p2 / F]}],
    }
    if focus_m is not None and math.isfinite(focus_m):
        lens["focusDistance"] = float(focus_m)
    if encoders:
        lens["encoders"] = {k: float(min(1.0, max(0.0, v))) for k, v in encoders.items()}
    static_lens = {"model": lens_name} if lens_name else {}
    sample = {
        "static": {"camera": {"activeSensorPhysicalDimensions": {"width": float(sensor_mm), "height": height_mm},
                              "activeSensorResolution": {"width": int(W), "height": int(H)}},
                   **({"lens": static_lens} if static_lens else {})},
        "lens": lens,
        "protocol": PROTOCOL,
        "sampleId": f"urn:uuid:{uuid.uuid5(_NAMESPACE, f'{lens_name}/{name}/{F!r}')}",
        "sourceId": f"urn:uuid:{uuid.uuid5(_NAMESPACE, str(lens_name))}",
        "sourceNumber": 0,
    }
    if frame is not None:
        sample["tracker"] = {"notes": f"frame {frame}"}
    return sample


def encoders(library: LensLibrary, focal_mm: float, focus_m: float | None) -> dict:
    """{"zoom", "focus"}: where a setting lies in the library's range (module docstring)."""
    grid = library.grid()
    out = {}
    if grid.varies_zoom:
        out["zoom"] = (focal_mm - grid.zooms[0]) / (grid.zooms[-1] - grid.zooms[0])
    if grid.varies_focus and focus_m is not None:
        out["focus"] = (dioptres(focus_m) - grid.dioptres[0]) / (grid.dioptres[-1] - grid.dioptres[0])
    return out


def write_samples(samples: list[tuple[str, dict]], folder: str | os.PathLike, inputs=(), force: bool = False) -> list[Path]:
    """Write each (file stem, sample) as `<stem>.json` in `folder` (made if missing). Every name is
    checked before the first is written (core/files.py: check_output_folder): an existing file is
    replaced only with `force`, since a sample carries no mark of who wrote it; an input never."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise InputError(f"{folder} is a file; OpenTrackIO samples are written into a folder, one file each")
    paths = [folder / f"{stem}.json" for stem, _ in samples]
    check_output_folder(folder, [(path, "an OpenTrackIO sample", "an OpenTrackIO sample") for path in paths], inputs,
                        "the OpenTrackIO folder", force)
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for path, (_, sample) in zip(paths, samples):
        write_json(path, sample)
        written.append(path)
    return written
