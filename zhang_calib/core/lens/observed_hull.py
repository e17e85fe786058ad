"""Where the board was seen: the observed corners of a calibration and their convex hull in the frame.

A calibration file keeps, per view, the pose and the residuals (observed minus projected), not the
detected points themselves; the observed corners are the projections plus the residuals. Their convex
hull over all views is the default region over which a lens conversion is judged (exchange/fidelity.py):
inside it the calibration was measured, outside it only extrapolated.
"""
from __future__ import annotations

import numpy as np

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
    ids = [np.asarray(v.point_ids, int) for v in views]
    translations = np.array([np.asarray(v.tvec, float).reshape(3) for v in views])
    if len({len(i) for i in ids}) == 1:  # views of as many points each: every view's product at once
        camera = (board[np.stack(ids)] @ np.transpose(rotations, (0, 2, 1)) + translations[:, None, :]).reshape(-1, 3)
    else:
        camera = np.concatenate([board[i] @ R.T + t for i, R, t in zip(ids, rotations, translations)])
    xd, yd = lens(cal.model, camera[:, 0], camera[:, 1], camera[:, 2], full_vector(cal.model, cal.distortion))
    observed = pixels_from_normalised(np.asarray(cal.K, float), np.stack([xd, yd], axis=-1))
    observed += np.concatenate([np.asarray(v.residuals, float).reshape(-1, 2) for v in views])
    if inliers_only:
        observed = observed[np.concatenate([np.asarray(v.inlier, bool) for v in views])]
    return observed


def convex_hull(points: np.ndarray) -> np.ndarray:
    """(h, 2) the corners of the convex hull of (N, 2) points, counter-clockwise; fewer than 3 rows when
    the points have no area (fewer than three, or all on one line).

    Andrew's monotone chain, on the points outside the octagon of the extreme points only: inside it
    none can be a corner, and a calibration's corners are tens of thousands. (scipy's Qhull would do,
    but importing scipy.spatial would cost every calibration a tenth of a second.)
    """
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(points) < 3:
        return points
    # The points extreme along x, y and the diagonals, counter-clockwise (x right, y up): left, lower
    # left, bottom, lower right, right, upper right, top, upper left.
    x, y = points[:, 0], points[:, 1]
    extremes = points[[np.argmin(x), np.argmin(x + y), np.argmin(y), np.argmax(x - y),
                       np.argmax(x), np.argmax(x + y), np.argmax(y), np.argmin(x - y)]]
    keep = np.zeros(len(points), bool)
    for a, b in zip(extremes, np.roll(extremes, -1, axis=0)):
        if np.array_equal(a, b):
            continue
        # On or right of the edge a -> b: outside the octagon's interior, so possibly a corner.
        keep |= (b[0] - a[0]) * (y - a[1]) - (b[1] - a[1]) * (x - a[0]) <= 0.0
    candidates = points[keep]
    candidates = candidates[np.lexsort((candidates[:, 1], candidates[:, 0]))]  # by x, then y

    def half(ordered) -> list:
        chain: list = []
        for p in ordered:
            while len(chain) >= 2 and ((chain[-1][0] - chain[-2][0]) * (p[1] - chain[-2][1])
                                       - (chain[-1][1] - chain[-2][1]) * (p[0] - chain[-2][0])) <= 0.0:
                chain.pop()
            chain.append(p)
        return chain

    ordered = candidates.tolist()
    lower, upper = half(ordered), half(ordered[::-1])
    return np.array(lower[:-1] + upper[:-1], dtype=float).reshape(-1, 2)


def inside_hull(hull_points: np.ndarray, query: np.ndarray) -> np.ndarray:
    """(...) bool: whether each of the (..., 2) query points lies in the convex hull of (N, 2) points.

    Fewer than three points, or points on one line, have no area: nothing is inside.
    """
    query = np.asarray(query, dtype=float)
    corners = convex_hull(hull_points)
    if len(corners) < 3:
        return np.zeros(query.shape[:-1], bool)
    # Each edge a -> b, counter-clockwise, is a line n . p + c = 0 with its unit normal n pointing
    # out: inside means every n . p + c <= 0 (1e-9 px: a query on an edge is inside).
    flat = query.reshape(-1, 2)
    inside = np.ones(len(flat), bool)
    for a, b in zip(corners, np.roll(corners, -1, axis=0)):
        nx, ny = (b[1] - a[1], a[0] - b[0]) / np.hypot(b[0] - a[0], b[1] - a[1])
        inside &= nx * (flat[:, 0] - a[0]) + ny * (flat[:, 1] - a[1]) <= 1e-9
    return inside.reshape(query.shape[:-1])


def observed_hull_mask(cal: Calibration) -> np.ndarray:
    """(H, W) bool: the pixels (centres) inside the convex hull of all observed corners."""
    w, h = (int(s) for s in cal.image_size)
    u, v = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
    return inside_hull(observed_pixels(cal), np.stack([u, v], axis=-1))
