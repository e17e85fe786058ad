"""Projection of every observed point at once, with the Jacobians the refinement needs.

The parameters are split in two:
- the *global* vector g = (fx, fy, skew, cx, cy, k1, k2, p1, p2, k3, k4): GLOBAL_NAMES;
- one pose per view, (rvec, tvec): Rodrigues vector and translation of T_cam_board.

Points are stored padded, `per_view` slots for every view, so that per-view sums are batched matrix
products (one BLAS call per view) rather than scatter-adds; a padding slot repeats a real point of its
view and carries weight 0. Every operation is a numpy expression over all slots: linear in the views.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .distortion import FULL_ORDER, distort_parts, distort_parts_derivatives
from .rotation import cross_matrices, rodrigues_batch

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
    """All observed points of all views, padded to `per_view` slots a view.

    Attributes:
        board: (S, 2) board points, metres, on Z = 0; S = n_views * per_view slots.
        image: (S, 2) observed pixels.
        view: (S,) index of each slot's view.
        valid: (S,) False for padding slots.
        counts: (n_views,) real points per view; view i owns slots i*per_view .. i*per_view + counts[i].
        per_view: slots per view.
    """

    board: np.ndarray
    image: np.ndarray
    view: np.ndarray
    valid: np.ndarray
    counts: np.ndarray
    per_view: int

    @classmethod
    def from_views(cls, board_points: list[np.ndarray], image_points: list[np.ndarray]) -> "StackedPoints":
        """Pad per-view (m_i, 2) board and image arrays into one StackedPoints."""
        counts = np.array([len(b) for b in board_points])
        m = int(counts.max())
        n = len(counts)
        board = np.empty((n, m, 2))
        image = np.empty((n, m, 2))
        valid = np.zeros((n, m), dtype=bool)
        for i, (b, u) in enumerate(zip(board_points, image_points)):
            k = len(b)
            board[i, :k], image[i, :k], valid[i, :k] = b, u, True
            board[i, k:], image[i, k:] = b[0], u[0]
        return cls(
            board=board.reshape(-1, 2),
            image=image.reshape(-1, 2),
            view=np.repeat(np.arange(n), m),
            valid=valid.reshape(-1),
            counts=counts,
            per_view=m,
        )

    @property
    def n_views(self) -> int:
        return len(self.counts)

    def view_slice(self, i: int) -> slice:
        """The slots of view i's real points."""
        start = i * self.per_view
        return slice(start, start + int(self.counts[i]))


# [e_x]x and [e_y]x: the board points have Z = 0, so [X]x = X [e_x]x + Y [e_y]x.
_EX = cross_matrices(np.array([[1.0, 0.0, 0.0]]))[0]
_EY = cross_matrices(np.array([[0.0, 1.0, 0.0]]))[0]


def _camera_frame(poses: np.ndarray, pts: StackedPoints):
    """Board points in each view's camera frame as (n, m) arrays Xc, Yc, Zc, with R and M per view."""
    R, M = rodrigues_batch(poses[:, :3])
    n, m = pts.n_views, pts.per_view
    X = pts.board[:, 0].reshape(n, m)
    Y = pts.board[:, 1].reshape(n, m)
    cam = [R[:, k, 0, None] * X + R[:, k, 1, None] * Y + poses[:, 3 + k, None] for k in range(3)]
    return cam, X, Y, R, M


def camera_points(poses: np.ndarray, pts: StackedPoints) -> np.ndarray:
    """(S, 3) board points in their view's camera frame, metres."""
    cam, _, _, _, _ = _camera_frame(poses, pts)
    return np.stack([c.reshape(-1) for c in cam], axis=-1)


def project_points(g: np.ndarray, poses: np.ndarray, pts: StackedPoints) -> np.ndarray:
    """(S, 2) projected pixels of every slot."""
    (Xc, Yc, Zc), _, _, _, _ = _camera_frame(poses, pts)
    iz = 1.0 / Zc
    xd, yd = distort_parts(Xc * iz, Yc * iz, g[5:])
    fx, fy, skew, cx, cy = g[:5]
    return np.stack([(fx * xd + skew * yd + cx).reshape(-1), (fy * yd + cy).reshape(-1)], axis=-1)


def residuals_and_jacobians(g: np.ndarray, poses: np.ndarray, pts: StackedPoints, rows=None):
    """Projected minus observed, and its derivatives, parameter-major for batched products.

    Args:
        g: (11,) global parameters (GLOBAL_NAMES).
        poses: (n, 6) rows (rvec, tvec).
        pts: the stacked observations, m = pts.per_view slots a view.
        rows: indices (GLOBAL_NAMES) of the global parameters to differentiate; None for all.
    Returns:
        r: (n, 2, m) residuals (u row, then v row), pixels;
        J_global: (n, len(rows), 2, m) d r / d g[rows];
        J_pose: (n, 6, 2, m) d r / d (rvec, tvec) of the view.
    """
    (Xc, Yc, Zc), X, Y, R, M = _camera_frame(poses, pts)
    n, m = X.shape
    iz = 1.0 / Zc
    x = Xc * iz
    y = Yc * iz
    rows = range(N_GLOBAL) if rows is None else rows
    (xd, yd), ((d00, d01), (d10, d11)), d_coef = distort_parts_derivatives(
        x, y, g[5:], [row - 5 for row in rows if row >= 5]
    )
    fx, fy, skew, cx, cy = g[:5]
    observed = pts.image.reshape(n, m, 2)
    r = np.empty((n, 2, m))
    r[:, 0] = fx * xd + skew * yd + cx - observed[:, :, 0]
    r[:, 1] = fy * yd + cy - observed[:, :, 1]

    J_global = np.zeros((n, len(rows), 2, m))
    for out, row in enumerate(rows):
        if row == 0:  # fx
            J_global[:, out, 0] = xd
        elif row == 1:  # fy
            J_global[:, out, 1] = yd
        elif row == 2:  # skew
            J_global[:, out, 0] = yd
        elif row == 3:  # cx
            J_global[:, out, 0] = 1.0
        elif row == 4:  # cy
            J_global[:, out, 1] = 1.0
        else:
            dxc, dyc = d_coef[row - 5]
            J_global[:, out, 0] = fx * dxc + skew * dyc
            J_global[:, out, 1] = fy * dyc

    # Chain rule: r <- A (xd, yd) <- D (x, y) <- P Xc <- [dXc/drvec | I], A = [[fx, skew], [0, fy]],
    # P = [[1/z, 0, -x/z], [0, 1/z, -y/z]].
    AD = ((fx * d00 + skew * d10, fx * d01 + skew * d11), (fy * d10, fy * d11))
    ADP = [(a0 * iz, a1 * iz, -(a0 * x + a1 * y) * iz) for a0, a1 in AD]
    # dXc/drvec = -R [X]x M = X (-R [e_x]x M) + Y (-R [e_y]x M)
    Ax = -(R @ _EX @ M)
    Ay = -(R @ _EY @ M)
    J_pose = np.empty((n, 6, 2, m))
    for k in range(3):
        for i in range(2):
            J_pose[:, 3 + k, i] = ADP[i][k]
    for j in range(3):
        dX = [Ax[:, k, j, None] * X + Ay[:, k, j, None] * Y for k in range(3)]
        for i in range(2):
            J_pose[:, j, i] = ADP[i][0] * dX[0] + ADP[i][1] * dX[1] + ADP[i][2] * dX[2]
    return r, J_global, J_pose


def project_camera_points(g: np.ndarray, points: np.ndarray):
    """Pixels of points in the camera frame, with the derivatives the uncertainty needs.

    Args:
        g: (11,) global parameters (GLOBAL_NAMES): K and the distortion coefficients.
        points: (N, 3) points (or ray directions) in the camera frame, z > 0.
    Returns:
        uv: (N, 2) pixels;
        d_g: (N, 2, 11) d uv / d g;
        d_point: (N, 2, 3) d uv / d point.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    iz = 1.0 / points[:, 2]
    x, y = points[:, 0] * iz, points[:, 1] * iz
    (xd, yd), ((d00, d01), (d10, d11)), d_coef = distort_parts_derivatives(x, y, g[5:])
    fx, fy, skew, cx, cy = g[:5]
    n = len(points)
    uv = np.stack([fx * xd + skew * yd + cx, fy * yd + cy], axis=-1)
    d_g = np.zeros((n, 2, N_GLOBAL))
    d_g[:, 0, 0] = xd
    d_g[:, 1, 1] = yd
    d_g[:, 0, 2] = yd
    d_g[:, 0, 3] = 1.0
    d_g[:, 1, 4] = 1.0
    for k, (dxc, dyc) in enumerate(d_coef):
        d_g[:, 0, 5 + k] = fx * dxc + skew * dyc
        d_g[:, 1, 5 + k] = fy * dyc
    # uv <- A (xd, yd) <- D (x, y) <- P point, with P = [[1/z, 0, -x/z], [0, 1/z, -y/z]].
    AD = ((fx * d00 + skew * d10, fx * d01 + skew * d11), (fy * d10, fy * d11))
    d_point = np.empty((n, 2, 3))
    for i, (a0, a1) in enumerate(AD):
        d_point[:, i, 0] = a0 * iz
        d_point[:, i, 1] = a1 * iz
        d_point[:, i, 2] = -(a0 * x + a1 * y) * iz
    return uv, d_g, d_point
