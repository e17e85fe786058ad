"""Projection of every observed point at once, with the Jacobians the refinement needs.

The parameters are split in two:
- the *global* vector g = (fx, fy, skew, cx, cy, k1, k2, p1, p2, k3, k4): GLOBAL_NAMES;
- one pose per view, (rvec, tvec): Rodrigues vector and translation of T_cam_board.

Points of all views are stacked in one array, grouped by view, so that every operation is a numpy
expression over all points: the cost is linear in the number of points and views.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .distortion import FULL_ORDER, distort_jacobians

GLOBAL_NAMES = ("fx", "fy", "skew", "cx", "cy") + FULL_ORDER
N_GLOBAL = len(GLOBAL_NAMES)


def global_vector(K: np.ndarray, full: np.ndarray) -> np.ndarray:
    """(11,) g from a (3, 3) K and (6,) FULL_ORDER coefficients."""
    return np.concatenate([[K[0, 0], K[1, 1], K[0, 1], K[0, 2], K[1, 2]], full])


def split_global(g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(K, full) from an (11,) g."""
    K = np.array([[g[0], g[2], g[3]], [0.0, g[1], g[4]], [0.0, 0.0, 1.0]])
    return K, np.array(g[5:], dtype=float)


@dataclass
class StackedPoints:
    """All observed points of all views, grouped by view.

    Attributes:
        board: (N, 3) board points, metres, Z = 0.
        image: (N, 2) observed pixels.
        view: (N,) index of each point's view, non-decreasing.
        starts: (n_views,) index of each view's first point.
    """

    board: np.ndarray
    image: np.ndarray
    view: np.ndarray
    starts: np.ndarray

    @property
    def n_views(self) -> int:
        return len(self.starts)


def rodrigues_batch(rvecs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation matrices and the Gallego-Yezzi factor M for (n, 3) Rodrigues vectors.

    d(R X)/d(rvec) = -R [X]x M, with M = (v v^T + (R^T - I)[v]x) / |v|^2 (M = I at v = 0).
    Returns R: (n, 3, 3), M: (n, 3, 3).
    """
    theta2 = np.einsum("ni,ni->n", rvecs, rvecs)
    theta = np.sqrt(theta2)
    small = theta < 1e-8
    safe = np.where(small, 1.0, theta)
    k = rvecs / safe[:, None]
    Kx = _cross_matrices(k)
    Vx = _cross_matrices(rvecs)
    s = np.sin(theta)[:, None, None]
    c = (1.0 - np.cos(theta))[:, None, None]
    R = np.eye(3) + s * Kx + c * (Kx @ Kx)
    R[small] = np.eye(3) + Vx[small]
    M = (np.einsum("ni,nj->nij", rvecs, rvecs) + (np.transpose(R, (0, 2, 1)) - np.eye(3)) @ Vx)
    M = M / np.where(small, 1.0, theta2)[:, None, None]
    M[small] = np.eye(3)
    return R, M


def _cross_matrices(v: np.ndarray) -> np.ndarray:
    out = np.zeros((len(v), 3, 3))
    out[:, 0, 1] = -v[:, 2]
    out[:, 0, 2] = v[:, 1]
    out[:, 1, 0] = v[:, 2]
    out[:, 1, 2] = -v[:, 0]
    out[:, 2, 0] = -v[:, 1]
    out[:, 2, 1] = v[:, 0]
    return out


def project_all(g: np.ndarray, poses: np.ndarray, pts: StackedPoints, jacobians: bool = True):
    """Project every point; optionally differentiate.

    Args:
        g: (11,) global parameters (GLOBAL_NAMES).
        poses: (n_views, 6) rows (rvec, tvec).
        pts: the stacked observations.
    Returns:
        uv: (N, 2) projected pixels;
        J_global: (N, 2, 11) d uv / d g (None when jacobians is False);
        J_pose: (N, 2, 6) d uv / d (rvec, tvec) of the point's own view (None when jacobians is False).
    """
    R, M = rodrigues_batch(poses[:, :3])
    Rp = R[pts.view]  # (N, 3, 3)
    Xc = np.einsum("nij,nj->ni", Rp, pts.board) + poses[pts.view, 3:]
    z = Xc[:, 2]
    xy = Xc[:, :2] / z[:, None]
    xd, d_xy, d_coef = distort_jacobians(xy, g[5:])
    fx, fy, skew, cx, cy = g[:5]
    uv = np.column_stack([fx * xd[:, 0] + skew * xd[:, 1] + cx, fy * xd[:, 1] + cy])
    if not jacobians:
        return uv, None, None

    n = len(z)
    J_global = np.zeros((n, 2, N_GLOBAL))
    J_global[:, 0, 0] = xd[:, 0]
    J_global[:, 1, 1] = xd[:, 1]
    J_global[:, 0, 2] = xd[:, 1]
    J_global[:, 0, 3] = 1.0
    J_global[:, 1, 4] = 1.0
    J_global[:, 0, 5:] = fx * d_coef[:, 0] + skew * d_coef[:, 1]
    J_global[:, 1, 5:] = fy * d_coef[:, 1]

    # Chain: uv <- A xd <- D xy <- P Xc <- [dR | I] pose
    A = np.array([[fx, skew], [0.0, fy]])
    AD = np.einsum("ij,njk->nik", A, d_xy)  # (N, 2, 2)
    inv_z = 1.0 / z
    P = np.zeros((n, 2, 3))
    P[:, 0, 0] = inv_z
    P[:, 1, 1] = inv_z
    P[:, :, 2] = -xy * inv_z[:, None]
    ADP = np.einsum("nij,njk->nik", AD, P)  # (N, 2, 3) d uv / d Xc
    # d Xc / d rvec = -R [X]x M; [X]x M column j is X x M[:, j]
    Mp = M[pts.view]
    X_cross_M = np.cross(pts.board[:, None, :], np.transpose(Mp, (0, 2, 1)))  # (N, 3 cols, 3)
    dXc_drvec = -np.einsum("nab,njb->naj", Rp, X_cross_M)
    J_pose = np.empty((n, 2, 6))
    J_pose[:, :, :3] = np.einsum("nij,njk->nik", ADP, dXc_drvec)
    J_pose[:, :, 3:] = ADP
    return uv, J_global, J_pose
