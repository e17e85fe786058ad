"""Step 3 of Zhang's method: distortion in closed form, given the intrinsics and the poses.

Zhang's technical report (MSR-TR-98-71, section 3.3) writes, for each point, the observed pixel minus
the ideal (undistorted) projection as linear in k1, k2. The same holds for every coefficient of our
model (distortion.py): x_d - x is linear in (k1, k2, p1, p2, k3, k4), so one linear least-squares
problem in pixels estimates any subset of them.
"""
from __future__ import annotations

import numpy as np

from .camera_model import StackedPoints, camera_points
from .distortion import FULL_ORDER, distort, distort_jacobians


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
    Xc = camera_points(poses, pts)
    xy = (Xc[:, :2] / Xc[:, 2:3])[pts.valid]
    idx = [FULL_ORDER.index(n) for n in free]
    held = full_fixed.copy()
    held[idx] = 0.0
    predicted = distort(xy, held)  # the part of the distortion that is not being estimated
    _, _, d_coef = distort_jacobians(xy, np.zeros(6))  # linear in the coefficients: no dependence on them
    A2 = np.array([[K[0, 0], K[0, 1]], [0.0, K[1, 1]]])
    design = np.einsum("ij,njk->nik", A2, d_coef[:, :, idx]).reshape(-1, len(idx))
    ideal_px = predicted @ A2.T + K[:2, 2]
    rhs = (pts.image[pts.valid] - ideal_px).reshape(-1)
    full[idx] = np.linalg.lstsq(design, rhs, rcond=None)[0]
    return full
