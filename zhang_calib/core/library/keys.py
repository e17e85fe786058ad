"""A library's parameters as keys over (focal length, focus): what a lens file with curves holds.

Other tools interpolate between their keys their own way (Unreal's tables, 3DE's curves). So the keys
are the stations plus enough settings between them that the straight line between neighbouring keys
projects within a tolerance of our spline everywhere on the frame (bisection, judged at the midpoint
over a 9 x 7 grid of the frame): any smooth interpolation of the keys then matches ours.

`parameter_keys` is the one place a writer takes them from: {parameter: [(focal mm, focus m, value)]}.
"""
from __future__ import annotations

import math

import numpy as np

from ..lens.camera_model import project_camera_points
from ..lens.distortion import MODELS
from .evaluate import LibrarySpline
from .record import PARAMETERS, LensLibrary

#: How far the straight line between two keys may stray from the spline, pixels.
KEY_TOLERANCE_PX = 0.002
#: Bisections of an interval between stations, at most (2**8 keys between two stations).
MAX_DEPTH = 8


def _probe_pixels(image_size) -> np.ndarray:
    """(63, 2) a 9 x 7 grid over the frame, corners included: where the keys' density is judged."""
    w, h = image_size
    u, v = np.meshgrid(np.linspace(0, w - 1, 9), np.linspace(0, h - 1, 7))
    return np.column_stack([u.ravel(), v.ravel()])


def _samples(evaluate, low: float, high: float, model: str, probes: np.ndarray, tolerance_px: float) -> list[float]:
    """Points from low to high so that the straight line between neighbours' parameters projects within
    tolerance_px of `evaluate` at every midpoint."""
    def fine(a, b, depth):
        mid = 0.5 * (a + b)
        g_mid = evaluate(mid)
        line = 0.5 * (evaluate(a) + evaluate(b))
        # The rays the lens half-way sends near the probe pixels (its pinhole's: close enough to judge by).
        rays = np.column_stack([(probes[:, 0] - g_mid[3]) / g_mid[0], (probes[:, 1] - g_mid[4]) / g_mid[1],
                                np.ones(len(probes))])
        err = np.abs(project_camera_points(line, rays, model=model)[0]
                     - project_camera_points(g_mid, rays, model=model)[0]).max()
        if err <= tolerance_px or depth >= MAX_DEPTH:
            return [a]
        return fine(a, mid, depth + 1) + fine(mid, b, depth + 1)
    return fine(low, high, 0) + [high]


def key_settings(library: LensLibrary, tolerance_px: float = KEY_TOLERANCE_PX, focus_unit=None
                 ) -> tuple[list[float], list[float]]:
    """(focal lengths in mm, focus settings in dioptres): every pair is a key.

    Args:
        focus_unit: dioptres -> the unit the other tool blends focus keys in (Unreal: centimetres),
            where the density along focus is judged; None: dioptres.
    """
    grid = library.grid()
    spline = LibrarySpline(library)
    probes = _probe_pixels(library.image_size)
    zooms: set[float] = set(grid.zooms.tolist())
    for f in grid.dioptres:
        for a, b in zip(grid.zooms, grid.zooms[1:]):
            zooms.update(_samples(lambda z: spline.parameters(z, f), a, b, library.model, probes, tolerance_px))
    focus: set[float] = set(grid.dioptres.tolist())
    if grid.varies_focus:
        to_unit = focus_unit or (lambda d: d)
        # Invert the unit by bisection-friendly sampling: judge in the unit, key in dioptres.
        for z in grid.zooms:
            for a, b in zip(grid.dioptres, grid.dioptres[1:]):
                ua, ub = to_unit(a), to_unit(b)
                back = _inverse(to_unit, a, b)
                picked = _samples(lambda u: spline.parameters(z, back(u)), min(ua, ub), max(ua, ub),
                                  library.model, probes, tolerance_px)
                focus.update(back(u) for u in picked)
    return sorted(zooms), sorted(focus)


def _inverse(to_unit, a: float, b: float):
    """unit -> dioptres between a and b, by bisection (to_unit is monotonic there)."""
    def back(u):
        lo, hi = a, b
        if to_unit(lo) > to_unit(hi):
            lo, hi = hi, lo
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            if to_unit(mid) < u:
                lo = mid
            else:
                hi = mid
        return 0.5 * (lo + hi)
    return back


def parameter_keys(library: LensLibrary, tolerance_px: float = KEY_TOLERANCE_PX
                   ) -> dict[str, list[tuple[float, float | None, float]]]:
    """{parameter: [(focal mm, focus m (math.inf: infinity; None: unknown), value)]} over the key settings,
    for fx, fy, cx, cy and the model's coefficients (pixels; coefficients as the model defines them)."""
    grid = library.grid()
    spline = LibrarySpline(library)
    zooms, focus = key_settings(library, tolerance_px)
    names = ["fx", "fy", "cx", "cy", *MODELS[library.model]]
    out: dict[str, list] = {n: [] for n in names}
    for d in focus:
        focus_m = None if not grid.has_focus else (math.inf if d == 0 else 1.0 / d)
        for z in zooms:
            g = spline.parameters(z, d)
            for n in names:
                out[n].append((float(z), focus_m, float(g[PARAMETERS.index(n)])))
    return out
