"""The lens at any setting inside the stations' range, as an ordinary Calibration every command takes.

The parameters come from the spline (interpolate.py), their covariance carried through it from the
stations'. The quality maps (core/trust/quality.py) are then those of that covariance, over where the
board was seen at the bracketing station that saw the least, with the interpolation's own error added
in quadrature: between two stations it is at most `bump(t)` times the leave-one-station-out error of
the stations either side (measured at twice the spacing, so it overstates the error rather than
hiding it), zero at a station itself. docs/library.md says what the figure means.
"""
from __future__ import annotations

import math
import numpy as np
from scipy.interpolate import PchipInterpolator

from ..lens.camera_model import split_global, tied
from ..lens.distortion import ANAMORPHIC, FULL_ORDER, MODELS, as_dict, family
from ..options import TRUST_THRESHOLD_PX
from ..trust import quality, trusted_region
from ..types import Calibration
from .interpolate import bracket, check_inside, covariance, dioptres, interpolate, weights
from .profile import Profile, profile_for
from .record import PARAMETERS, LensLibrary, Station
from .settings import LensSettings, describe

AXES = ("zoom", "focus")


def bump(t: float) -> float:
    """How much of the neighbours' leave-one-out error an interpolated setting a fraction t of the way
    between two stations carries: 0 at either station, 1 half-way."""
    return 4.0 * t * (1.0 - t)


def calibration_from_vector(model: str, g: np.ndarray, like: Calibration) -> Calibration:
    """A view-less Calibration of parameters g (PARAMETERS order) with `like`'s image size and board; an
    anamorphic lens's fx is its interpolated fy / squeeze, not the fx slot's own spline."""
    K, full = split_global(tied(np.asarray(g, float), model))
    return Calibration(tuple(like.image_size), model, K, as_dict(model, full), like.board, float("nan"), {}, [],
                       {"K": K.copy(), "distortion": as_dict(model, full)}, options=dict(like.options))


def _bracketing(library: LensLibrary, zoom_mm: float, focus_d: float):
    """The stations at the corners of the grid cell holding the setting, and (axis, t, [station indices at
    the cell's ends along it]) for each axis the setting lies between nodes of."""
    grid = library.grid()
    zi, zj, tz = bracket(grid.zooms, zoom_mm)
    fi, fj, tf = bracket(grid.dioptres, focus_d)
    corners = sorted({int(grid.index[z, f]) for z in (zi, zj) for f in (fi, fj)})
    spans = []
    if zi != zj:
        spans.append(("zoom", tz, corners))
    if fi != fj:
        spans.append(("focus", tf, corners))
    return corners, spans


def _interpolation_error(library: LensLibrary, spans, shape) -> tuple[np.ndarray, list[str]]:
    """(ny, nx) the interpolation's error map on the quality grid, and the axes nothing measures."""
    total = np.zeros(shape)
    unmeasured = []
    for axis, t, corners in spans:
        maps = [_grid_values(library.stations[i].leave_one_out[axis]["map"]) for i in corners
                if axis in library.stations[i].leave_one_out]
        if not maps:
            unmeasured.append(axis)
            continue
        total += (bump(t) * np.nanmax(np.array(maps), axis=0)) ** 2
    return np.sqrt(total), unmeasured


def _grid_values(layout: dict) -> np.ndarray:
    return np.array([[np.nan if v is None else v for v in row] for row in layout["values"]], dtype=float)


def _layout(values: np.ndarray, like: dict) -> dict:
    rounded = np.round(values, 5).astype(object)
    rounded[~np.isfinite(values)] = None
    return {"step_px": like["step_px"], "origin": like["origin"], "values": rounded.tolist()}


def _add_error(q: dict, cal: Calibration, error: np.ndarray, threshold_px: float, data: Calibration) -> dict:
    """The quality object with the interpolation's error map added in quadrature to both projection
    maps and the corners, and the trusted region judged again on the sum (`data`: the station whose
    views vouch for the lens)."""
    for key in ("projection_std_px", "projection_std_aligned_px"):
        q[key] = _layout(np.hypot(_grid_values(q[key]), error), q[key])
    origin, step, xs, ys = quality.grid(cal.image_size)
    corners = quality.frame_corners(cal.image_size)
    cx = np.clip(np.rint((corners[:, 0] - origin[0]) / step).astype(int), 0, len(xs) - 1)
    cy = np.clip(np.rint((corners[:, 1] - origin[1]) / step).astype(int), 0, len(ys) - 1)
    at_corners = error[cy, cx]
    for key in ("corner_std_px", "corner_std_aligned_px"):
        q[key] = [None if v is None else float(math.hypot(v, e)) for v, e in zip(q[key], at_corners)]
    q["trusted"] = trusted_region.region(cal, q, threshold_px, data)
    return q


def model_slots(model: str) -> tuple[int, ...]:
    """The g indices (PARAMETERS) of a model's distortion coefficients."""
    return tuple(5 + FULL_ORDER.index(n) for n in MODELS[model])


def profiled(library: LensLibrary) -> tuple[Profile, np.ndarray, np.ndarray]:
    """(the profile, (n, 11) each station's parameters in profile form, (n, 11, 11) their covariances)."""
    values = library.values()
    profile = profile_for(library.image_size, values, model_slots(library.model))
    Q = np.array([profile.forward(g) for g in values])
    jacobians = [profile.jacobian(g) for g in values]
    C = np.array([J @ c @ J.T for J, c in zip(jacobians, library.covariances())])
    return profile, Q, C


class LibrarySpline:
    """The spline through a library's stations, built once: parameters (and their covariance) at any
    setting inside the grid."""

    def __init__(self, library: LensLibrary):
        self.grid = library.grid()
        self.profile, self.Q, self.C = profiled(library)
        # Each focus row's spline over zoom, built once (interpolate() builds them per call).
        self._rows = [PchipInterpolator(self.grid.zooms, self.Q[self.grid.index[:, f]], axis=0, extrapolate=False)
                      if self.grid.varies_zoom else None for f in range(len(self.grid.dioptres))]

    def parameters(self, zoom_mm: float, focus_d: float) -> np.ndarray:
        """(11,) g at a setting: the spline through the stations' profiles (profile.py), mapped back;
        the same values as interpolate(), faster for many settings."""
        rows = np.array([row(zoom_mm) if row is not None else self.Q[self.grid.index[0, f]]
                         for f, row in enumerate(self._rows)])
        q = rows[0] if len(rows) == 1 else PchipInterpolator(self.grid.dioptres, rows, axis=0,
                                                             extrapolate=False)(focus_d)
        return self.profile.backward(np.asarray(q, float))

    def covariance(self, zoom_mm: float, focus_d: float) -> np.ndarray:
        """(11, 11) the covariance of `parameters` at a setting, carried through from the stations'."""
        q = interpolate(self.grid, self.Q, zoom_mm, focus_d)
        cov_q = covariance(weights(self.grid, self.Q, zoom_mm, focus_d), self.C)
        J = self.profile.jacobian(q, backward=True)
        return J @ cov_q @ J.T


def lens_at(library: LensLibrary, zoom_mm: float, focus_d: float) -> tuple[np.ndarray, np.ndarray]:
    """(g (11,), covariance (11, 11)) the interpolated parameters and their covariance at a setting."""
    spline = LibrarySpline(library)
    return spline.parameters(zoom_mm, focus_d), spline.covariance(zoom_mm, focus_d)


def calibration_at(library: LensLibrary, focal_mm: float, focus_m: float | None = None,
                   threshold_px: float | None = None, source: str = "") -> Calibration:
    """The lens at (focal_mm, focus_m), with its uncertainty and quality maps.

    Args:
        focus_m: None for a library that does not vary focus (its stations' focus is used).
        threshold_px: the trust threshold; None takes the stations' own.
        source: the library's file, for the calibration's notes.
    Raises:
        InputError: a setting outside the stations' range, or a focus asked of a library that does not
            vary it (interpolate.check_inside).
    """
    grid = library.grid()
    focus_d = dioptres(focus_m) if focus_m is not None else float(grid.dioptres[0])
    check_inside(grid, focal_mm, focus_d, focus_m is not None)
    g, cov = lens_at(library, focal_mm, focus_d)
    corners, spans = _bracketing(library, focal_mm, focus_d)
    near = [library.stations[i] for i in corners]
    reference = min(near, key=_coverage_radius)
    cal = calibration_from_vector(library.model, g, reference.calibration)
    free = [i for i in range(len(PARAMETERS)) if cov[i, i] > 0]
    cal.std = {PARAMETERS[i]: float(np.sqrt(cov[i, i])) for i in free}
    if family(library.model) == ANAMORPHIC and "fy" in cal.std:  # fx = fy / squeeze: its std through both
        rows = [PARAMETERS.index("fy"), PARAMETERS.index("squeeze")]
        d = np.array([1.0 / g[rows[1]], -g[rows[0]] / g[rows[1]] ** 2])
        cal.std["fx"] = float(np.sqrt(max(float(d @ cov[np.ix_(rows, rows)] @ d), 0.0)))
    settings = LensSettings(focal_mm, focus_m if focus_m is not None else near[0].settings.focus_m)
    on_station = not spans
    cal.options = dict(reference.calibration.options)
    cal.options["library"] = {"file": source, "settings": describe(settings),
                              "stations": [s.name for s in near], "on_station": on_station}
    threshold = threshold_px if threshold_px is not None else reference.calibration.options.get(
        "trust_px", TRUST_THRESHOLD_PX)
    q = quality.assess(cal, cov, threshold, data=reference.calibration)
    origin, step, xs, ys = quality.grid(cal.image_size)
    error, unmeasured = _interpolation_error(library, spans, (len(ys), len(xs)))
    cal.quality = _add_error(q, cal, error, threshold, reference.calibration)
    cal.quality["interpolation"] = {
        "stations": [s.name for s in near],
        "error_px": _layout(error, q["projection_std_px"]),
        "max_error_px": float(np.nanmax(error)) if error.size else 0.0,
        "unmeasured_axes": unmeasured,
    }
    where = f"{describe(settings)}, interpolated between stations {' and '.join(s.name for s in near)}" \
        if not on_station else f"{describe(settings)}, station {near[0].name}"
    cal.warnings = [f"from the lens library{f' {source}' if source else ''}: {where}"]
    if spans:
        cal.warnings.append(f"the interpolation's own error here is up to {cal.quality['interpolation']['max_error_px']:.2g} "
                            "px (leave-one-station-out), included in the projection uncertainty")
    for axis in unmeasured:
        cal.warnings.append(f"nothing measures the interpolation's error along {axis} here (no station either side "
                            f"has neighbours on both sides): shoot a station between {near[0].name} and {near[-1].name}")
    return cal


def _coverage_radius(station: Station) -> float:
    cover = (station.calibration.quality or {}).get("trusted") or {}
    return float(cover.get("radius_px", 0.0))
