"""Unreal Engine's lens file exchange format (.ulens): a lens library as focal-length, image-centre and
distortion tables over focus and zoom, for the Camera Calibration plugin's Lens File asset.

The layout is Epic's FLensFileExchange (CameraCalibrationEditor, LensFileExchangeFormat.h/.cpp): a
JSON object with `metadata` (type "LensFile", version "0.0.0", lensInfo with the distortion model
"Spherical", Fx/Fy and Cx/Cy in "Normalized" units, nodal offsets in "OpenCV" axes),
`sensorDimensions` (millimetres), `imageDimensions` (pixels), and `cameraParameterTables` and
`encoderTables`, each table a `parameterName`, a `header` of comma-separated column names and its
`data` as one string, rows separated by ";" and values by ",". Unreal's importer reads the
FocalLengthTable (FocusEncoder, ZoomEncoder, Fx, Fy), ImageCenterTable (..., Cx, Cy), DistortionTable
(..., K1, K2, K3, P1, P2: FSphericalDistortionParameters' order, OpenCV's coefficients) and
NodalOffsetTable (..., Qx, Qy, Qz, Qw, Tx, Ty, Tz: identity, since a board calibration does not measure
where the entrance pupil sits).

**Units.** Unreal's spherical model (SphericalLensDistortionModelHandler.cpp) works in UV, 0..1 across
the frame with v down: the distorted UV is (x_d, y_d) * (Fx, Fy) + (Cx, Cy). A pixel centre i is at
UV (i + 0.5) / W, so with OpenCV's integer pixel centres Fx = fx / W, Fy = fy / H, Cx = (cx + 0.5) / W,
Cy = (cy + 0.5) / H. The zoom column is the focal length in millimetres and the focus column the focus
distance in centimetres: what the Lens Component feeds in when it evaluates the file from the
CineCamera's own settings (EFIZEvaluationMode::UseCameraSettings: CurrentFocalLength,
CurrentFocusDistance). Infinity is written as INFINITY_CM; a library shot at one unknown focus has one
focus column of 0, which Unreal uses at every focus.

**Density.** Unreal interpolates between table rows its own way, so the tables are sampled densely
enough that the straight line between neighbouring rows stays within TABLE_TOLERANCE_PX of our spline
over the frame: between rows, any smooth interpolation of them matches ours.
"""
from __future__ import annotations

import os

import numpy as np

from ..core.errors import InputError
from ..core.files import write_json
from ..core.library.evaluate import LibrarySpline
from ..core.library.keys import key_settings
from ..core.library.record import LensLibrary

FORMAT_TYPE = "LensFile"
FORMAT_VERSION = "0.0.0"
#: A focus at infinity, in the focus column (10 km).
INFINITY_CM = 1.0e6
#: How far the straight line between two table rows may stray from our spline, pixels.
TABLE_TOLERANCE_PX = 0.002
#: The models Unreal's spherical model holds exactly (k1, k2, k3, p1, p2).
SPHERICAL_MODELS = ("none", "radial2", "radial3", "brown")


def _check(library: LensLibrary) -> None:
    if library.model not in SPHERICAL_MODELS:
        raise InputError(f"Unreal's spherical lens model holds k1, k2, k3, p1 and p2; the library's {library.model} "
                         f"lens cannot be written to a .ulens; build the library with --model brown")
    if any(abs(s.calibration.skew) > 0 for s in library.stations):
        raise InputError("Unreal's lens model has no skew; build the library without --free-skew")


def _focus_cm(focus_d: float, has_focus: bool) -> float:
    if not has_focus:
        return 0.0
    return INFINITY_CM if focus_d == 0 else 100.0 / focus_d


def _focus_cm_of(focus_d: float) -> float:
    """The focus column's unit, centimetres, in which Unreal blends between focus rows."""
    return _focus_cm(focus_d, True)


def _row(values) -> str:
    return ", ".join(repr(float(v)) for v in values)


def ulens_json(library: LensLibrary, sensor_mm: float) -> dict:
    """The exchange JSON of a library (module docstring).

    Raises:
        InputError: a model Unreal's spherical model cannot hold, or skew.
    """
    _check(library)
    w, h = library.image_size
    grid = library.grid()
    zooms, focus = key_settings(library, TABLE_TOLERANCE_PX, _focus_cm_of)
    spline = LibrarySpline(library)
    focal_rows, centre_rows, distortion_rows, nodal_rows = [], [], [], []
    for d in focus:
        for z in zooms:
            g = spline.parameters(z, d)
            k1, k2, p1, p2, k3 = g[5:10]
            key = (_focus_cm(d, grid.has_focus), z)
            focal_rows.append(_row([*key, g[0] / w, g[1] / h]))
            centre_rows.append(_row([*key, (g[3] + 0.5) / w, (g[4] + 0.5) / h]))
            distortion_rows.append(_row([*key, k1, k2, k3, p1, p2]))
            nodal_rows.append(_row([*key, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]))
    return {
        "metadata": {
            "type": FORMAT_TYPE,
            "version": FORMAT_VERSION,
            "lensInfo": {"serialNumber": "", "modelName": library.name, "distortionModel": "Spherical"},
            "name": library.name,
            "nodalOffsetCoordinateSystem": "OpenCV",
            "fxFyUnits": "Normalized",
            "cxCyUnits": "Normalized",
            "userMetadata": [{"name": "writer", "value": "zhang_calib lens library"},
                             {"name": "stations", "value": ", ".join(s.name for s in library.stations)}],
        },
        "sensorDimensions": {"width": float(sensor_mm), "height": float(sensor_mm) * h / w, "units": "Millimeters"},
        "imageDimensions": {"width": int(w), "height": int(h)},
        "cameraParameterTables": [
            {"parameterName": "FocalLengthTable", "header": "FocusEncoder, ZoomEncoder, Fx, Fy",
             "data": "; ".join(focal_rows)},
            {"parameterName": "ImageCenterTable", "header": "FocusEncoder, ZoomEncoder, Cx, Cy",
             "data": "; ".join(centre_rows)},
            {"parameterName": "NodalOffsetTable", "header": "FocusEncoder, ZoomEncoder, Qx, Qy, Qz, Qw, Tx, Ty, Tz",
             "data": "; ".join(nodal_rows)},
            {"parameterName": "DistortionTable", "header": "FocusEncoder, ZoomEncoder, K1, K2, K3, P1, P2",
             "data": "; ".join(distortion_rows)},
        ],
        "encoderTables": [
            {"parameterName": "Focus", "header": "FocusEncoder, FocusCM", "data": ""},
            {"parameterName": "Iris", "header": "IrisEncoder, IrisFstop", "data": ""},
        ],
    }


def write_ulens(library: LensLibrary, path: str | os.PathLike, sensor_mm: float) -> int:
    """Write the .ulens; returns its number of table rows."""
    data = ulens_json(library, sensor_mm)
    write_json(path, data)
    return len(data["cameraParameterTables"][0]["data"].split(";"))


def implied_sensor_mm(library: LensLibrary) -> float:
    """The sensor width the stations' marked focal lengths imply (marked mm x W / fx), their median."""
    w = library.image_size[0]
    return float(np.median([s.settings.focal_mm * w / s.calibration.fx for s in library.stations]))

