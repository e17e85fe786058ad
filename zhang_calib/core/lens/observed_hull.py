"""Where the board was seen: the observed corners of a calibration and their convex hull in the frame.

A calibration file keeps, per view, the pose and the residuals (observed minus projected), not the
detected points themselves; the observed corners are the projections plus the residuals. Their convex
hull over all views is the default region over which a lens conversion is judged (exchange/fidelity.py):
inside it the calibration was measured, outside it only extrapolated.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from .camera_model import lens
from .distortion import full_vector
from .projection import board_to_3d, pixels_from_normalised
from ..rotation import rodrigues_batch
from ..types import Calibration


def observed_pixels(cal: Calibration, inliers_only: bool = True) -> np.ndarray:
    """(N, 2) pixels of every corner the calibration's views observed, all views together.

    Args:
        cal: a calibration with views (an imported one has none, giving (0, 2)).
        inliers_only: leave out points rejected as outliers.
    """
    views = [v for v in cal.views if len(v.point_ids)]
    if not views:
        return np.zeros((0, 2))
    # Every view's corners into its camera frame, then through the lens at once.
    rotations, _ = rodrigues_batch(np.array([np.asarray(v.rvec, float).reshape(3) for v in views]))
    board = board_to_3d(cal.board.object_points)
    camera = np.concatenate([board[np.asarray(v.point_ids, int)] @ R.T + np.asarray(v.tvec, float).reshape(3)
                             for v, R in zip(views, rotations)])
    xd, yd = lens(cal.model, camera[:, 0], camera[:, 1], camera[:, 2], full_vector(cal.model, cal.distortion))
    observed = pixels_from_normalised(np.asarray(cal.K, float), np.stack([xd, yd], axis=-1))
    observed += np.concatenate([np.asarray(v.residuals, float).reshape(-1, 2) for v in views])
    if inliers_only:
        observed = observed[np.concatenate([np.asarray(v.inlier, bool) for v in views])]
    return observed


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
