"""Where the board was seen: the observed corners of a calibration and their convex hull in the frame.

A calibration file keeps, per view, the pose and the residuals (observed minus projected), not the
detected points themselves; the observed corners are the projections plus the residuals. Their convex
hull over all views is the default region over which a lens conversion is judged (exchange/fidelity.py):
inside it the calibration was measured, outside it only extrapolated.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from .distortion import full_vector
from .projection import project
from .types import Calibration


def observed_pixels(cal: Calibration, inliers_only: bool = True) -> np.ndarray:
    """(N, 2) pixels of every corner the calibration's views observed, all views together.

    Args:
        cal: a calibration with views (an imported one has none, giving (0, 2)).
        inliers_only: leave out points rejected as outliers.
    """
    full = full_vector(cal.model, cal.distortion)
    K = np.asarray(cal.K, dtype=float)
    points = []
    for view in cal.views:
        ids = np.asarray(view.point_ids, dtype=int)
        if len(ids) == 0:
            continue
        projected = project(K, full, np.asarray(view.rvec, float), np.asarray(view.tvec, float),
                            cal.board.object_points[ids], model=cal.model)
        observed = projected + np.asarray(view.residuals, dtype=float).reshape(-1, 2)
        if inliers_only:
            observed = observed[np.asarray(view.inlier, dtype=bool)]
        points.append(observed)
    return np.concatenate(points) if points else np.zeros((0, 2))


def inside_hull(hull_points: np.ndarray, query: np.ndarray) -> np.ndarray:
    """(...) bool: whether each of the (..., 2) query points lies in the convex hull of (N, 2) points.

    Fewer than three points, or points on one line, have no area: nothing is inside.
    """
    query = np.asarray(query, dtype=float)
    hull_points = np.asarray(hull_points, dtype=float).reshape(-1, 2)
    if len(hull_points) < 3:
        return np.zeros(query.shape[:-1], bool)
    try:
        hull = ConvexHull(hull_points)
    except QhullError:
        return np.zeros(query.shape[:-1], bool)
    # Each facet is a line n . p + c = 0 with its normal n pointing out: inside means every n . p + c <= 0.
    flat = query.reshape(-1, 2)
    inside = np.ones(len(flat), bool)
    for nx, ny, c in hull.equations:
        inside &= nx * flat[:, 0] + ny * flat[:, 1] + c <= 1e-9
    return inside.reshape(query.shape[:-1])


def observed_hull_mask(cal: Calibration) -> np.ndarray:
    """(H, W) bool: the pixels (centres) inside the convex hull of all observed corners."""
    w, h = (int(s) for s in cal.image_size)
    u, v = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
    return inside_hull(observed_pixels(cal), np.stack([u, v], axis=-1))
