"""Stations to a lens library: one model for every station, the checks that they are one lens, and the
leave-one-station-out error.

**One model.** Every station is calibrated with the same model, so that each coefficient means the
same at every station and can be interpolated. With `auto`, each station's own choice is made
(core/trust/model_choice.py) and the library takes the richest of them: the simplest model adequate
at every station (a station that chose a simpler one is within noise with the richer one too). A
calibration file given as a station fixes the model, since its views cannot be fitted again.

**One lens.** The stations must share an image size and a camera body (where the EXIF names it);
their focal lengths in pixels must grow with the marked focal length, and the sensor width each
implies (marked focal length x image width / fx) must agree within SENSOR_TOLERANCE: a station
shot on another body, in another crop mode, or with its focal length mislabelled is refused by name.

**Leave one station out.** Each station with stations on both sides along an axis is predicted from
the others along that axis (the same spline, without it) and compared with its own calibration after
the best re-aligning rotation (compare.py), over the quality grid: the map, its RMS and maximum over
where the station's lens is trusted. It says how well the spline follows the lens between stations
twice as far apart as the library's, and evaluate.py carries it into every interpolated lens.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import CalibrationError, InputError, NotEnoughDataError
from ..lens.distortion import FAMILIES
from ..lens.observed_hull import inside_hull, observed_pixels
from ..options import AUTO, AUTO_CANDIDATES, CalibrationOptions
from ..solve.calibrate import calibrate
from ..trust import quality, trusted_region
from ..trust.model_choice import WIDE_CANDIDATES, candidate_options
from ..types import Calibration, Observations
from .compare import aligned_difference
from .evaluate import calibration_from_vector, profiled
from .interpolate import _along, dioptres, station_grid
from .record import LensLibrary, Station, station_name
from .settings import LensSettings

#: A station needs at least this many views: fewer cannot pin a lens down (nor hold any out).
MIN_STATION_VIEWS = 3
#: The sensor widths the stations imply may differ by this fraction (marked focal lengths are nominal,
#: and a lens breathes), no more.
SENSOR_TOLERANCE = 0.25
#: Models from simplest to richest, the order `auto`'s per-station choices are compared in.
COMPLEXITY = AUTO_CANDIDATES + WIDE_CANDIDATES


@dataclass
class StationInput:
    """A station before calibration.

    Attributes:
        source: the path it was read from, for messages and the library's record.
        settings: the lens settings (given, or read from EXIF).
        settings_from: {"focal" | "focus" | "iris": "given" or "EXIF"}.
        observations: its detections, or None for a calibration file.
        calibration: a calibration file's result, used as it is (its model then fixes the library's).
        camera: the camera body the EXIF names, or None.
    """

    source: str
    settings: LensSettings
    settings_from: dict[str, str] = field(default_factory=dict)
    observations: Observations | None = None
    calibration: Calibration | None = None
    camera: str | None = None

    @property
    def name(self) -> str:
        return station_name(self.settings)

    @property
    def image_size(self) -> tuple[int, int]:
        found = self.observations if self.observations is not None else self.calibration
        return tuple(int(v) for v in found.image_size)

    @property
    def n_views(self) -> int:
        found = self.observations if self.observations is not None else self.calibration
        return len(found.views)


def _refuse(station: StationInput, error: CalibrationError) -> CalibrationError:
    return type(error)(f"station {station.name} ({station.source}): {error}")


def check_stations(inputs: list[StationInput]) -> None:
    """Refuse stations that cannot make one library, before any is calibrated.

    Raises:
        InputError: fewer than two stations; settings that do not form a grid (interpolate.station_grid);
            another image size or camera body than the first station's.
        NotEnoughDataError: a station with fewer than MIN_STATION_VIEWS views.
    """
    if len(inputs) < 2:
        raise InputError(f"a lens library needs at least two stations (settings of the lens); got {len(inputs)}")
    station_grid([s.settings for s in inputs], [s.name for s in inputs])
    first = inputs[0]
    for station in inputs[1:]:
        if station.image_size != first.image_size:
            raise InputError(f"station {station.name} ({station.source}) is {station.image_size[0]} x "
                             f"{station.image_size[1]} px, but station {first.name} is {first.image_size[0]} x "
                             f"{first.image_size[1]} px: one lens library is one image size (one camera mode)")
    bodies = {s.camera for s in inputs if s.camera}
    if len(bodies) > 1:
        named = ", ".join(f"{s.name}: {s.camera}" for s in inputs if s.camera)
        raise InputError(f"the stations were shot on different cameras ({named}); one library is one lens on one body")
    for station in inputs:
        if station.n_views < MIN_STATION_VIEWS:
            raise NotEnoughDataError(f"station {station.name} ({station.source}) has {station.n_views} view(s); a "
                                     f"station needs at least {MIN_STATION_VIEWS}, the board tilted differently in each")


def _station_options(options: CalibrationOptions, model: str) -> CalibrationOptions:
    return candidate_options(options, model)


def choose_model(inputs: list[StationInput], options: CalibrationOptions, progress=None
                 ) -> tuple[str, dict[int, Calibration]]:
    """(the library's model, {station index: its auto calibration}) (module docstring).

    Raises:
        InputError: calibration files of different models, a named model other than theirs, or auto
            choosing models of different families at different stations.
    """
    fixed = {i: s.calibration.model for i, s in enumerate(inputs) if s.calibration is not None}
    if len(set(fixed.values())) > 1:
        named = ", ".join(f"{inputs[i].name}: {m}" for i, m in fixed.items())
        raise InputError(f"the calibration files given as stations use different models ({named}); calibrate them "
                         "with one --model, or give their photos or observations")
    if options.model != AUTO:
        for i, model in fixed.items():
            if model != options.model:
                raise InputError(f"station {inputs[i].name} ({inputs[i].source}) is a {model} calibration, but the "
                                 f"library's model is {options.model}; give its photos or observations, or --model {model}")
        return options.model, {}
    if fixed:
        return next(iter(fixed.values())), {}
    fits: dict[int, Calibration] = {}
    for i, station in enumerate(inputs):
        if progress is not None:
            progress(f"station {station.name}: choosing its model", i / len(inputs))
        try:
            fits[i] = calibrate(station.observations, options)
        except CalibrationError as error:
            raise _refuse(station, error) from None
    chosen = {i: cal.options["chosen_model"] for i, cal in fits.items()}
    families = {FAMILIES[m] for m in chosen.values()}
    if len(families) > 1:
        named = ", ".join(f"{inputs[i].name}: {m}" for i, m in chosen.items())
        raise InputError(f"auto chose models of different families at different stations ({named}); give --model")
    return max(chosen.values(), key=COMPLEXITY.index), fits


def _calibrate_station(station: StationInput, model: str, options: CalibrationOptions,
                       auto_fit: Calibration | None) -> tuple[Calibration, float | None]:
    """The station's calibration in `model`, and its held-out (cross-validated) RMS where known."""
    if station.calibration is not None:
        cal = station.calibration
    elif auto_fit is not None and auto_fit.model == model:
        cal = auto_fit
    else:
        try:
            cal = calibrate(station.observations, _station_options(options, model))
        except CalibrationError as error:
            raise _refuse(station, error) from None
    table = (auto_fit.quality or {}).get("model_selection") if auto_fit is not None else \
        (cal.quality or {}).get("model_selection")
    held_out = next((row["cv_rms_px"] for row in table or [] if row["model"] == model), None)
    return cal, held_out


def check_one_lens(stations: list[Station]) -> None:
    """Refuse stations whose focal lengths in pixels do not follow the marked ones (module docstring).

    Raises:
        InputError: naming the two stations that disagree.
    """
    width = stations[0].calibration.image_size[0]
    implied = [(s, s.settings.focal_mm * width / s.calibration.fx) for s in stations]
    low = min(implied, key=lambda p: p[1])
    high = max(implied, key=lambda p: p[1])
    if high[1] > (1 + SENSOR_TOLERANCE) * low[1]:
        raise InputError(f"stations {low[0].name} and {high[0].name} do not look like one lens on one body: their "
                         f"focal lengths ({low[0].calibration.fx:.0f} and {high[0].calibration.fx:.0f} px at the marked "
                         f"{low[0].settings.focal_mm:g} and {high[0].settings.focal_mm:g} mm) imply sensors "
                         f"{low[1]:.1f} and {high[1]:.1f} mm wide; check each station's focal length and camera mode")
    grid = station_grid([s.settings for s in stations], [s.name for s in stations])
    for f in range(len(grid.dioptres)):
        row = [stations[i] for i in grid.index[:, f]]
        for a, b in zip(row, row[1:]):
            if not b.calibration.fx > a.calibration.fx:
                raise InputError(f"station {b.name} has a shorter focal length ({b.calibration.fx:.1f} px) than "
                                 f"station {a.name} ({a.calibration.fx:.1f} px): the focal lengths are not monotonic "
                                 "in the marked ones; check the stations' settings")


def _trusted_points(cal: Calibration) -> np.ndarray:
    """(ny, nx) bool: the quality grid's points where a station's own lens is trusted."""
    mask = trusted_region.grid_mask(cal)
    if mask is None:
        _, _, xs, ys = quality.grid(cal.image_size)
        return np.ones((len(ys), len(xs)), bool)
    return mask


def leave_one_out(library: LensLibrary) -> None:
    """Fill each station's `leave_one_out` along every axis it has neighbours on both sides of."""
    grid = library.grid()
    profile, values, _ = profiled(library)
    lines = {"zoom": (grid.zooms, [grid.index[:, f] for f in range(len(grid.dioptres))]),
             "focus": (grid.dioptres, [grid.index[z, :] for z in range(len(grid.zooms))])}
    for axis, (nodes, rows) in lines.items():
        for row in rows:
            for k in range(1, len(row) - 1):
                station = library.stations[row[k]]
                others = np.delete(np.arange(len(row)), k)
                g = profile.backward(_along(nodes[others], values[row[others]], nodes[k]))
                predicted = calibration_from_vector(library.model, g, station.calibration)
                origin, step, xs, ys = quality.grid(station.calibration.image_size)
                X, Y = np.meshgrid(xs, ys)
                pixels = np.column_stack([X.ravel(), Y.ravel()])
                region = inside_hull(observed_pixels(station.calibration), pixels)
                error = aligned_difference(station.calibration, predicted, pixels, region).reshape(X.shape)
                trusted = _trusted_points(station.calibration) & np.isfinite(error)
                judged = error[trusted] if trusted.any() else error[np.isfinite(error)]
                rounded = np.round(error, 5).astype(object)
                rounded[~np.isfinite(error)] = None
                station.leave_one_out[axis] = {
                    "rms_px": float(np.sqrt(np.mean(judged ** 2))),
                    "max_px": float(judged.max()),
                    "neighbours": [library.stations[row[i]].name for i in (k - 1, k + 1)],
                    "map": {"step_px": int(step), "origin": [float(origin[0]), float(origin[1])],
                            "values": rounded.tolist()},
                }


def build_library(inputs: list[StationInput], options: CalibrationOptions, name: str = "lens",
                  progress=None) -> LensLibrary:
    """Calibrate every station with one model, check they are one lens, measure the interpolation.

    Args:
        inputs: the stations, in any order (the library sorts them by focal length, then focus).
        options: the calibration options; `model` may be auto (module docstring).
        name: the library's name.
        progress: progress(stage, fraction) between stations.
    Raises:
        CalibrationError: check_stations' and check_one_lens' refusals, choose_model's, or a station
            that does not calibrate (its message names the station).
    """
    options.check()
    check_stations(inputs)
    model, fits = choose_model(inputs, options, progress)
    stations = []
    for i, station in enumerate(inputs):
        if progress is not None:
            progress(f"station {station.name}: calibrating ({model})", 0.5 + 0.5 * i / len(inputs))
        cal, held_out = _calibrate_station(station, model, options, fits.get(i))
        stations.append(Station(station.name, station.settings, dict(station.settings_from), station.source, cal,
                                held_out))
    stations.sort(key=lambda s: (s.settings.focal_mm, dioptres(s.settings.focus_m)))
    check_one_lens(stations)
    camera = next((s.camera for s in inputs if s.camera), None)
    library = LensLibrary(name, model, stations, camera)
    if options.model == AUTO and fits:
        chosen = {s.name: fits[i].options["chosen_model"] for i, s in enumerate(inputs)}
        simpler = [n for n, m in chosen.items() if m != model]
        if simpler:
            library.warnings.append(f"every station uses {model}, the richest model auto chose at any station; "
                                    f"{', '.join(simpler)} alone would have taken a simpler one")
    leave_one_out(library)
    if not any(s.leave_one_out for s in stations):
        library.warnings.append("no station has neighbours on both sides, so nothing measures the interpolation's "
                                "error between stations: shoot a station between them")
    return library
