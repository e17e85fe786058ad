"""The lens library: its stations and what was measured about them, and its versioned JSON.

The file (`zhang_calib.lens_library/1`, docs/formats.md) holds every station's full calibration (so
any station can be taken out exactly), the settings it was shot at and where each came from (given,
or the photos' EXIF), its held-out error and its leave-one-station-out error. The spline is not
stored: it is the stations' (interpolate.py), rebuilt the same way on every read.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import InputError
from ..files import read_json, write_json
from ..io import calibration_from_json, calibration_to_json
from ..lens.camera_model import GLOBAL_NAMES, global_vector
from ..lens.distortion import full_vector
from ..types import Calibration
from .interpolate import StationGrid, station_grid
from .settings import LensSettings, describe

LIBRARY_FORMAT = "zhang_calib.lens_library/1"
#: The parameters the spline runs through, in this order (core/lens/camera_model.GLOBAL_NAMES).
PARAMETERS = GLOBAL_NAMES


def station_name(settings: LensSettings) -> str:
    """'35mm', or '35mm@2m' where a focus is known: a station's name in tables and files."""
    name = f"{settings.focal_mm:g}mm" if settings.focal_mm is not None else "station"
    if settings.focus_m is not None:
        name += "@inf" if math.isinf(settings.focus_m) else f"@{settings.focus_m:g}m"
    return name


@dataclass
class Station:
    """One calibration of the lens at known settings.

    Attributes:
        name: station_name(settings).
        settings: where the rings were.
        settings_from: {"focal" | "focus" | "iris": "given" or "EXIF"} for each setting known.
        source: the photos, video, observations or calibration file it came from.
        calibration: the station's calibration, in the library's model.
        held_out_rms_px: the cross-validated error of its own views (model choice's table), or None.
        leave_one_out: {"zoom" | "focus": {"rms_px", "max_px", "neighbours", "map"}}: the station
            predicted from the others along that axis, against its own calibration (build.py); absent
            for a station at an end of the range along an axis.
    """

    name: str
    settings: LensSettings
    settings_from: dict[str, str]
    source: str
    calibration: Calibration
    held_out_rms_px: float | None = None
    leave_one_out: dict[str, Any] = field(default_factory=dict)

    def describe(self) -> str:
        return describe(self.settings)


@dataclass
class LensLibrary:
    """Stations of one lens, one model, one image size.

    Attributes:
        name: the library's name (its file's stem, unless given).
        model: the distortion model every station was calibrated with.
        stations: sorted by focal length, then focus distance (near last).
        camera: the camera body the photos' EXIF names, when it does.
        warnings: sentences for the user, kept with the file.
    """

    name: str
    model: str
    stations: list[Station]
    camera: str | None = None
    warnings: list[str] = field(default_factory=list)

    @property
    def image_size(self) -> tuple[int, int]:
        return tuple(int(v) for v in self.stations[0].calibration.image_size)

    def grid(self) -> StationGrid:
        return station_grid([s.settings for s in self.stations], [s.name for s in self.stations])

    def values(self) -> np.ndarray:
        """(n, 11) each station's parameters (PARAMETERS order)."""
        return np.array([global_vector(np.asarray(s.calibration.K, float),
                                       full_vector(self.model, s.calibration.distortion)) for s in self.stations])

    def covariances(self) -> np.ndarray:
        """(n, 11, 11) each station's covariance (PARAMETERS order; zero for fixed parameters)."""
        return np.array([station_covariance(s.calibration) for s in self.stations])


def station_covariance(cal: Calibration) -> np.ndarray:
    """(11, 11) a calibration's covariance of its free parameters, from its quality object (zero where
    fixed); zero throughout when the file holds none (an imported calibration)."""
    out = np.zeros((len(PARAMETERS), len(PARAMETERS)))
    quality = cal.quality or {}
    cov = quality.get("covariance")
    if cov:
        index = [PARAMETERS.index(n) for n in cov["names"]]
        out[np.ix_(index, index)] = np.asarray(cov["matrix"], float)
    return out


def _focus_to_json(focus_m: float | None):
    return None if focus_m is None else ("inf" if math.isinf(focus_m) else float(focus_m))


def _focus_from_json(value, where: str) -> float | None:
    if value is None:
        return None
    if value == "inf":
        return math.inf
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
        raise InputError(f"{where}: focus_m must be a positive number of metres, \"inf\" or null, not {value!r}")
    return float(value)


def _positive_or_none(value, where: str, what: str) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
        raise InputError(f"{where}: {what} must be a positive number or null, not {value!r}")
    return float(value)


def library_to_json(library: LensLibrary) -> dict[str, Any]:
    return {
        "format": LIBRARY_FORMAT,
        "name": library.name,
        "model": library.model,
        "image_size": list(library.image_size),
        "camera": library.camera,
        "interpolation": {"method": "pchip", "zoom": "focal length, mm", "focus": "1 / focus distance, 1/m",
                          "parameters": list(PARAMETERS)},
        "warnings": list(library.warnings),
        "stations": [{
            "name": s.name,
            "focal_mm": s.settings.focal_mm,
            "focus_m": _focus_to_json(s.settings.focus_m),
            "iris": s.settings.iris,
            "settings_from": dict(s.settings_from),
            "source": s.source,
            "held_out_rms_px": s.held_out_rms_px,
            "leave_one_out": s.leave_one_out,
            "calibration": calibration_to_json(s.calibration),
        } for s in library.stations],
    }


def library_from_json(data: Any, where: str = "lens library") -> LensLibrary:
    """A library from its JSON, every field checked (InputError naming it)."""
    if not isinstance(data, dict) or data.get("format") != LIBRARY_FORMAT:
        found = data.get("format") if isinstance(data, dict) else type(data).__name__
        raise InputError(f"{where} is not a {LIBRARY_FORMAT} file (its format is {found!r}); build one with "
                         "`library build`")
    raw_stations = data.get("stations")
    if not isinstance(raw_stations, list) or not raw_stations or not all(isinstance(s, dict) for s in raw_stations):
        raise InputError(f"{where}: stations must be a list of station objects, at least one")
    model = data.get("model")
    stations = []
    for i, raw in enumerate(raw_stations):
        at = f"{where}: station {i + 1}"
        settings = LensSettings(_positive_or_none(raw.get("focal_mm"), at, "focal_mm"),
                                _focus_from_json(raw.get("focus_m"), at),
                                _positive_or_none(raw.get("iris"), at, "iris"))
        cal = calibration_from_json(raw.get("calibration") or {}, f"{at} calibration")
        if cal.model != model:
            raise InputError(f"{at}: its calibration's model is {cal.model!r}, the library's {model!r}")
        stations.append(Station(station_name(settings), settings, dict(raw.get("settings_from") or {}),
                                str(raw.get("source", "")), cal, raw.get("held_out_rms_px"),
                                dict(raw.get("leave_one_out") or {})))
    sizes = {tuple(s.calibration.image_size) for s in stations}
    if len(sizes) > 1:
        raise InputError(f"{where}: its stations have different image sizes ({', '.join(f'{w}x{h}' for w, h in sizes)})")
    library = LensLibrary(str(data.get("name") or "lens"), model, stations, data.get("camera"),
                          list(data.get("warnings") or []))
    library.grid()  # the stations' settings form a grid, or an InputError says what is wrong
    return library


def save_library(library: LensLibrary, path: str | os.PathLike) -> None:
    write_json(path, library_to_json(library))


def load_library(path: str | os.PathLike) -> LensLibrary:
    return library_from_json(read_json(path), str(path))
