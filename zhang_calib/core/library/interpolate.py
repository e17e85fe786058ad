"""The lens between stations: a monotone spline per parameter over zoom, and over focus where the
stations vary it, with the weights that carry each station's uncertainty through.

**The spline.** Each parameter (fx, fy, cx, cy, the distortion coefficients) is interpolated on its own
by a piecewise cubic Hermite spline whose slopes keep the data's shape (Fritsch and Carlson's PCHIP,
scipy's PchipInterpolator): between two stations it stays between their values, it never overshoots
where the data turns, and through two stations it is the straight line. Zoom is the marked focal length
in millimetres; focus is in dioptres (1 / metres, infinity at 0), in which a lens's focus breathing is
close to linear. Stations that vary both must form a grid, every focal length at every focus distance;
the spline runs along zoom at each focus, then along focus.

**The uncertainty.** The stations are independent calibrations, so the interpolated parameters'
covariance is the sum of each station's covariance carried through the spline's linearisation:
Sigma(s) = sum_i D_i(s) Sigma_i D_i(s), with D_i(s) the diagonal of d p(s) / d p_i (one spline per
parameter). PCHIP's slopes depend on the data, so D_i is taken by central differences.

What the spline cannot know, how the lens behaves between stations, is measured separately by leaving
each station out (build.py) and added to the projection uncertainty (evaluate.py).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import PchipInterpolator

from ..errors import InputError
from .settings import LensSettings

#: A setting this close to the range's end (relative) counts as inside it, so a station is reachable.
RANGE_TOLERANCE = 1e-9


def dioptres(focus_m: float | None) -> float:
    """1 / focus distance, in 1/m (0 for infinity or an unknown focus)."""
    return 0.0 if focus_m is None or math.isinf(focus_m) else 1.0 / focus_m


def focus_text(value_dioptres: float) -> str:
    return "inf" if value_dioptres == 0 else f"{1.0 / value_dioptres:.4g} m"


@dataclass(frozen=True)
class StationGrid:
    """The stations' settings as a grid.

    Attributes:
        zooms: (nz,) ascending focal lengths, mm.
        dioptres: (nf,) ascending focus settings, 1/m; one value when focus does not vary (or is unknown).
        index: (nz, nf) the station at each node.
        has_focus: whether the stations give a focus distance.
    """

    zooms: np.ndarray
    dioptres: np.ndarray
    index: np.ndarray
    has_focus: bool

    @property
    def varies_zoom(self) -> bool:
        return len(self.zooms) > 1

    @property
    def varies_focus(self) -> bool:
        return len(self.dioptres) > 1


def station_grid(settings: list[LensSettings], names: list[str]) -> StationGrid:
    """The grid the stations form, or an InputError naming what is missing or doubled.

    Raises:
        InputError: a station without a focal length; focus given for some stations but not others;
            two stations at one setting; zoom and focus both varying without every combination.
    """
    for s, name in zip(settings, names):
        if s.focal_mm is None:
            raise InputError(f"station {name}: no focal length (give @focal=35mm, or photos whose EXIF records it)")
    with_focus = [s.focus_m is not None for s in settings]
    if any(with_focus) and not all(with_focus):
        missing = [n for n, f in zip(names, with_focus) if not f]
        raise InputError(f"station {missing[0]} has no focus distance while others do; give focus=... for every "
                         "station or for none")
    zooms = np.array(sorted({s.focal_mm for s in settings}))
    focus = np.array(sorted({dioptres(s.focus_m) for s in settings}))
    index = np.full((len(zooms), len(focus)), -1)
    for i, (s, name) in enumerate(zip(settings, names)):
        node = (int(np.searchsorted(zooms, s.focal_mm)), int(np.searchsorted(focus, dioptres(s.focus_m))))
        if index[node] >= 0:
            raise InputError(f"stations {names[index[node]]} and {name} are at the same setting; give one station "
                             "per focal length and focus distance")
        index[node] = i
    if (index < 0).any():
        z, f = np.argwhere(index < 0)[0]
        raise InputError(f"stations that vary both zoom and focus must form a grid (every focal length at every "
                         f"focus distance): there is no station at {zooms[z]:g} mm, focus {focus_text(focus[f])}")
    return StationGrid(zooms, focus, index, all(with_focus))


def _along(xs: np.ndarray, values: np.ndarray, x: float) -> np.ndarray:
    """The PCHIP of (n, P) values at x (the value itself for one node, the line for two)."""
    if len(xs) == 1:
        return values[0]
    return PchipInterpolator(xs, values, axis=0, extrapolate=False)(x)


def interpolate(grid: StationGrid, values: np.ndarray, zoom_mm: float, focus_dioptres: float) -> np.ndarray:
    """(P,) the interpolated parameters at a setting inside the grid, from (n_stations, P) station values."""
    values = np.asarray(values, float)
    rows = np.array([_along(grid.zooms, values[grid.index[:, f]], zoom_mm) for f in range(len(grid.dioptres))])
    return np.asarray(_along(grid.dioptres, rows, focus_dioptres), float)


def weights(grid: StationGrid, values: np.ndarray, zoom_mm: float, focus_dioptres: float) -> np.ndarray:
    """(n_stations, P): d p(s) / d p_i for each station i and parameter, by central differences."""
    values = np.asarray(values, float)
    step = 1e-6 * np.maximum(np.abs(values).max(axis=0), 1e-9)
    out = np.zeros(values.shape)
    for i in range(len(values)):
        up, down = values.copy(), values.copy()
        up[i] += step
        down[i] -= step
        out[i] = (interpolate(grid, up, zoom_mm, focus_dioptres) - interpolate(grid, down, zoom_mm, focus_dioptres)) / (2 * step)
    return out


def covariance(weight: np.ndarray, covariances: np.ndarray) -> np.ndarray:
    """(P, P) sum_i D_i Sigma_i D_i for (n, P) weights and (n, P, P) station covariances."""
    return np.einsum("ik,ikl,il->kl", weight, covariances, weight)


def check_inside(grid: StationGrid, zoom_mm: float, focus_dioptres: float, focus_given: bool) -> None:
    """Refuse, by name, a setting outside the stations' range (the spline would extrapolate).

    Raises:
        InputError: a focal length or focus distance beyond the stations', or a focus asked of a library
            whose stations do not vary it.
    """
    low, high = grid.zooms[0], grid.zooms[-1]
    tol = RANGE_TOLERANCE * high
    if not (low - tol <= zoom_mm <= high + tol):
        span = f"{low:g}-{high:g} mm" if grid.varies_zoom else f"{low:g} mm only"
        raise InputError(f"focal length {zoom_mm:g} mm is outside the library's range ({span}); calibrate a "
                         "station there, the interpolation does not extrapolate")
    if focus_given and not grid.varies_focus:
        where = f"at focus {focus_text(grid.dioptres[0])}" if grid.has_focus else "without a focus distance"
        raise InputError(f"the library's stations were all shot {where}: it does not vary focus; leave out --focus")
    near, far = grid.dioptres[-1], grid.dioptres[0]
    if grid.varies_focus and not (far - RANGE_TOLERANCE <= focus_dioptres <= near + RANGE_TOLERANCE):
        raise InputError(f"focus {focus_text(focus_dioptres)} is outside the library's focus range "
                         f"({focus_text(near)} to {focus_text(far)}); calibrate a station there")


def bracket(nodes: np.ndarray, x: float) -> tuple[int, int, float]:
    """(i, j, t): the nodes either side of x and how far along from i to j it lies (0..1); i == j on a node
    or for a single node."""
    if len(nodes) == 1:
        return 0, 0, 0.0
    j = int(np.clip(np.searchsorted(nodes, x, side="right"), 1, len(nodes) - 1))
    i = j - 1
    t = float(np.clip((x - nodes[i]) / (nodes[j] - nodes[i]), 0.0, 1.0))
    if t <= 1e-12:
        return i, i, 0.0
    if t >= 1 - 1e-12:
        return j, j, 0.0
    return i, j, t
