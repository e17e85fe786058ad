"""Step 3 of Zhang's method: distortion in closed form, given the intrinsics and the poses.

Zhang's technical report (MSR-TR-98-71, section 3.3) writes, for each point, the observed pixel minus
the ideal (undistorted) projection as linear in k1, k2. The same holds for every coefficient of our
model (distortion.py): x_d - x is linear in (k1, k2, p1, p2, k3, k4), so one linear least-squares
problem in pixels estimates any subset of them.
"""
from __future__ import annotations

import numpy as np

from .camera_model import StackedPoints, camera_points
from .distortion import FULL_ORDER, distort_parts_derivatives


def estimate_linear(
    K: np.ndarray,
    poses: np.ndarray,
    pts: StackedPoints,
    free: list[str],
    full_fixed: np.ndarray,
) -> np.ndarray:
    """Least-squares distortion coefficients with the intrinsics and poses held.

    Args:
        K: (3, 3) camera matrix.
        poses: (n, 6) rows (rvec, tvec), T_cam_board.
        pts: the stacked observations.
        free: names (FULL_ORDER) to estimate.
        full_fixed: (6,) values of the others (FULL_ORDER).
    Returns:
        (6,) FULL_ORDER coefficients: `full_fixed` with the free entries estimated.
    """
    full = full_fixed.copy()
    if not free:
        return full
    Xc = camera_points(poses, pts)[pts.valid]
    x = Xc[:, 0] / Xc[:, 2]
    y = Xc[:, 1] / Xc[:, 2]
    idx = [FULL_ORDER.index(n) for n in free]
    held = full_fixed.copy()
    held[idx] = 0.0  # the part of the distortion that is not being estimated stays in the prediction
    (xd, yd), _, d_coef = distort_parts_derivatives(x, y, held, idx)
    fx, skew, cx, fy, cy = K[0, 0], K[0, 1], K[0, 2], K[1, 1], K[1, 2]
    design = np.empty((2, len(x), len(idx)))
    for column, i in enumerate(idx):
        dx, dy = d_coef[i]
        design[0, :, column] = fx * dx + skew * dy
        design[1, :, column] = fy * dy
    observed = pts.image[pts.valid]
    rhs = np.concatenate([observed[:, 0] - (fx * xd + skew * yd + cx), observed[:, 1] - (fy * yd + cy)])
    full[idx] = np.linalg.lstsq(design.reshape(-1, len(idx)), rhs, rcond=None)[0]
    return full
