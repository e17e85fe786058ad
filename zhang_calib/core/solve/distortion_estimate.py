"""Step 3 of Zhang's method: distortion in closed form, given the intrinsics and the poses.

Zhang's technical report (MSR-TR-98-71, section 3.3) writes, for each point, the observed pixel minus
the ideal (undistorted) projection as linear in k1, k2. The same holds for every coefficient of our
polynomial model (distortion.py): x_d - x is linear in (k1, k2, p1, p2, k3, k4), so one linear
least-squares problem in pixels estimates any subset of them. The fisheye is linear in its k1..k4 too
(x_d = theta_d (X, Y) / rho, theta_d = theta + k1 theta^3 + ...). The division model is not
(x_d = x / (1 + k1 r^2 + k2 r^4)), nor is an anamorphic lens (it undistorts, core/lens/anamorphic.py):
they take a few Gauss-Newton steps of the same linear problem.
"""
from __future__ import annotations

import numpy as np

from ..lens.camera_model import StackedPoints, camera_points, lens_derivatives
from ..lens.distortion import ANAMORPHIC, DIVISION, FULL_ORDER, family

#: Gauss-Newton steps for a model that is not linear in its coefficients (the division models).
NONLINEAR_STEPS = 8


def estimate_linear(
    K: np.ndarray,
    poses: np.ndarray,
    pts: StackedPoints,
    free: list[str],
    full_fixed: np.ndarray,
    model: str = "brown",
) -> np.ndarray:
    """Least-squares distortion coefficients with the intrinsics and poses held.

    Args:
        K: (3, 3) camera matrix.
        poses: (n, 6) rows (rvec, tvec), T_cam_board.
        pts: the stacked observations.
        free: names (FULL_ORDER) to estimate.
        full_fixed: the values of the others (FULL_ORDER).
        model: the lens model the coefficients belong to (core/lens/distortion.py).
    Returns:
        FULL_ORDER coefficients: `full_fixed` with the free entries estimated.
    """
    full = full_fixed.copy()
    if not free:
        return full
    Xc = camera_points(poses, pts)[pts.valid]
    idx = [FULL_ORDER.index(n) for n in free]
    fx, skew, cx, fy, cy = K[0, 0], K[0, 1], K[0, 2], K[1, 1], K[1, 2]
    observed = pts.image[pts.valid]
    # Linear models: one step from the free coefficients at 0 (the rest of the distortion stays in the
    # prediction) is the exact least-squares answer.
    full[idx] = 0.0
    for _ in range(NONLINEAR_STEPS if family(model) in (DIVISION, ANAMORPHIC) else 1):
        (xd, yd), _, d_coef = lens_derivatives(model, Xc[:, 0], Xc[:, 1], Xc[:, 2], full, idx)
        design = np.empty((2, len(xd), len(idx)))
        for column, i in enumerate(idx):
            dx, dy = d_coef[i]
            design[0, :, column] = fx * dx + skew * dy
            design[1, :, column] = fy * dy
        rhs = np.concatenate([observed[:, 0] - (fx * xd + skew * yd + cx), observed[:, 1] - (fy * yd + cy)])
        step = np.linalg.lstsq(design.reshape(-1, len(idx)), rhs, rcond=None)[0]
        full[idx] += step
        if np.all(np.abs(step) <= 1e-12 * np.maximum(1.0, np.abs(full[idx]))):
            break
    return full
