"""Projection of every observed point at once, with the Jacobians the refinement needs.

The parameters are split in two:
- the *global* vector g = (fx, fy, skew, cx, cy, then the coefficients in FULL_ORDER): GLOBAL_NAMES;
- one pose per view, (rvec, tvec): Rodrigues vector and translation of T_cam_board.

Points are stored padded, `per_view` slots for every view, so that per-view sums are batched matrix
products (one BLAS call per view) rather than scatter-adds; a padding slot repeats a real point of its
view and carries weight 0. Every operation is a numpy expression over all slots: linear in the views.

The model (core/lens/distortion.py: MODELS, FAMILIES) says how g's coefficients map a camera-frame point to
the distorted normalised point (x_d, y_d): the polynomial and division models through X/Z, Y/Z, the
fisheye through the ray's angle (so a point at or behind 90 degrees still has an image). `lens` is the
one place that dispatches on it; every function here takes the model's name, default "brown" (the
formula every polynomial model shares).

An anamorphic model's squeeze is the pixel aspect: its fx is fy / squeeze, never a value of its own
(`focal_x`), so g's fx slot is not read for it and the squeeze's derivatives carry fx's part.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import fisheye
from .distortion import (ANAMORPHIC, FISHEYE, FISHEYE_SLOTS, FULL_ORDER, distort_xy, distort_xy_derivatives, family,
                         fisheye_k)
from ..rotation import cross_matrices, rodrigues_batch

GLOBAL_NAMES = ("fx", "fy", "skew", "cx", "cy") + FULL_ORDER
N_GLOBAL = len(GLOBAL_NAMES)


#: g's row of the anamorphic squeeze (core/lens/anamorphic.py), which sets fx = fy / squeeze.
SQUEEZE_ROW = 5 + FULL_ORDER.index("squeeze")


def global_vector(K: np.ndarray, full: np.ndarray) -> np.ndarray:
    """(N_GLOBAL,) g from a (3, 3) K and FULL_ORDER coefficients (a shorter vector is the first slots,
    the rest 0: the polynomial models' six)."""
    full = np.asarray(full, dtype=float)
    padded = np.zeros(len(FULL_ORDER))
    padded[:len(full)] = full
    return np.concatenate([[K[0, 0], K[1, 1], K[0, 1], K[0, 2], K[1, 2]], padded])


def split_global(g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(K, full) from an (N_GLOBAL,) g."""
    K = np.array([[g[0], g[2], g[3]], [0.0, g[1], g[4]], [0.0, 0.0, 1.0]])
    return K, np.array(g[5:], dtype=float)


def focal_x(g: np.ndarray, model: str) -> float:
    """fx as the projection uses it: g's own, or fy / squeeze for an anamorphic model."""
    if family(model) == ANAMORPHIC:
        return g[1] / g[SQUEEZE_ROW]
    return g[0]


def tied(g: np.ndarray, model: str) -> np.ndarray:
    """g with its fx slot set to what the projection uses (`focal_x`): an anamorphic model's fy / squeeze."""
    if family(model) != ANAMORPHIC:
        return g
    g = np.array(g, dtype=float, copy=True)
    g[0] = focal_x(g, model)
    return g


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
        if np.all(counts == m):  # no padding (every view shows as many points): stacked at once
            board = np.array(board_points, dtype=float).reshape(n, m, 2)
            image = np.array(image_points, dtype=float).reshape(n, m, 2)
            valid = np.ones((n, m), dtype=bool)
        else:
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


# [e_x]x, [e_y]x and [e_z]x: [X]x = X [e_x]x + Y [e_y]x (+ Z [e_z]x for a board lifted off Z = 0).
_EX = cross_matrices(np.array([[1.0, 0.0, 0.0]]))[0]
_EY = cross_matrices(np.array([[0.0, 1.0, 0.0]]))[0]
_EZ = cross_matrices(np.array([[0.0, 0.0, 1.0]]))[0]


def _camera_frame(poses: np.ndarray, pts: StackedPoints, lift: np.ndarray | None = None):
    """Board points in each view's camera frame as (n, m) arrays Xc, Yc, Zc, with R and M per view;
    lift: (S,) the points' board Z (a bowed board, core/solve/board_warp.py), None for 0."""
    R, M = rodrigues_batch(poses[:, :3])
    n, m = pts.n_views, pts.per_view
    X = pts.board[:, 0].reshape(n, m)
    Y = pts.board[:, 1].reshape(n, m)
    cam = [R[:, k, 0, None] * X + R[:, k, 1, None] * Y + poses[:, 3 + k, None] for k in range(3)]
    if lift is not None:
        Z = np.asarray(lift, float).reshape(n, m)
        for k in range(3):
            cam[k] += R[:, k, 2, None] * Z
    return cam, X, Y, R, M


def camera_points(poses: np.ndarray, pts: StackedPoints) -> np.ndarray:
    """(S, 3) board points in their view's camera frame, metres."""
    cam, _, _, _, _ = _camera_frame(poses, pts)
    return np.stack([c.reshape(-1) for c in cam], axis=-1)


def lens(model: str, Xc: np.ndarray, Yc: np.ndarray, Zc: np.ndarray, full: np.ndarray):
    """(x_d, y_d): camera-frame points (arrays of any equal shape) to distorted normalised points."""
    if family(model) == FISHEYE:
        return fisheye.distort_rays(Xc, Yc, Zc, fisheye_k(full))
    iz = 1.0 / Zc
    return distort_xy(model, Xc * iz, Yc * iz, full)


def lens_derivatives(model: str, Xc: np.ndarray, Yc: np.ndarray, Zc: np.ndarray, full: np.ndarray,
                     coefficients=range(len(FULL_ORDER))):
    """`lens` with its derivatives.

    Args:
        model: the model name; Xc, Yc, Zc: camera-frame points; full: FULL_ORDER coefficients.
        coefficients: FULL_ORDER indices whose derivatives are wanted.
    Returns:
        (x_d, y_d); d_point ((dxd/dXc, dxd/dYc, dxd/dZc), (dyd/dXc, dyd/dYc, dyd/dZc)); and for each
        FULL_ORDER slot the pair (dxd/dc, dyd/dc), or None where not wanted or not used by the model.
    """
    if family(model) == FISHEYE:
        (xd, yd), d_point, d_k = fisheye.distort_rays_derivatives(Xc, Yc, Zc, fisheye_k(full))
        wanted = set(coefficients)
        d_coef: list = [None] * len(FULL_ORDER)
        for slot, pair in zip(FISHEYE_SLOTS, d_k):
            if slot in wanted:
                d_coef[slot] = pair
        return (xd, yd), d_point, tuple(d_coef)
    iz = 1.0 / Zc
    x, y = Xc * iz, Yc * iz
    (xd, yd), ((d00, d01), (d10, d11)), d_coef = distort_xy_derivatives(model, x, y, full, coefficients)
    # Chain rule through (x, y) = (X/Z, Y/Z): d(x, y)/d(X, Y, Z) = [[1/z, 0, -x/z], [0, 1/z, -y/z]].
    d_point = tuple((a * iz, b * iz, -(a * x + b * y) * iz) for a, b in ((d00, d01), (d10, d11)))
    return (xd, yd), d_point, d_coef


def project_points(g: np.ndarray, poses: np.ndarray, pts: StackedPoints, model: str = "brown",
                   lift: np.ndarray | None = None) -> np.ndarray:
    """(S, 2) projected pixels of every slot, through `model` (module docstring); lift as `jacobian_stack`."""
    (Xc, Yc, Zc), _, _, _, _ = _camera_frame(poses, pts, lift)
    xd, yd = lens(model, Xc, Yc, Zc, g[5:])
    fx, fy, skew, cx, cy = g[:5]
    fx = focal_x(g, model)
    return np.stack([(fx * xd + skew * yd + cx).reshape(-1), (fy * yd + cy).reshape(-1)], axis=-1)


def residuals_and_jacobians(g: np.ndarray, poses: np.ndarray, pts: StackedPoints, rows=None,
                            model: str = "brown"):
    """Projected minus observed, and its derivatives, parameter-major for batched products.

    Args:
        g: (N_GLOBAL,) global parameters (GLOBAL_NAMES).
        poses: (n, 6) rows (rvec, tvec).
        pts: the stacked observations, m = pts.per_view slots a view.
        rows: indices (GLOBAL_NAMES) of the global parameters to differentiate; None for all.
        model: the lens model (module docstring).
    Returns:
        r: (n, 2, m) residuals (u row, then v row), pixels;
        J_global: (n, len(rows), 2, m) d r / d g[rows];
        J_pose: (n, 6, 2, m) d r / d (rvec, tvec) of the view.
        All three are views of one `jacobian_stack`.
    """
    stack = jacobian_stack(g, poses, pts, rows, model)
    p = stack.shape[1] - 7
    return stack[:, -1], stack[:, :p], stack[:, p:p + 6]


def jacobian_stack(g: np.ndarray, poses: np.ndarray, pts: StackedPoints, rows=None, model: str = "brown",
                   lift: np.ndarray | None = None, lift_basis: np.ndarray | None = None):
    """`residuals_and_jacobians` in one (n, len(rows) + w + 7, 2, m) array: the derivatives by g[rows],
    by the w lift parameters, by the view's pose (6), then the residuals, so that the refinement forms
    every block of its normal equations with one batched product (refine.py).

    lift: (S,) each point's board Z (a bowed board, core/solve/board_warp.py), None for a flat board;
    lift_basis: (S, w) d lift / d (its w parameters), None for w = 0.
    """
    (Xc, Yc, Zc), X, Y, R, M = _camera_frame(poses, pts, lift)
    n, m = X.shape
    rows = range(len(g)) if rows is None else rows  # a polynomial model's g may stop at its six slots
    anamorphic = family(model) == ANAMORPHIC
    wanted = [row - 5 for row in rows if row >= 5]
    (xd, yd), d_cam, d_coef = lens_derivatives(model, Xc, Yc, Zc, g[5:], wanted)
    fx, fy, skew, cx, cy = g[:5]
    fx = focal_x(g, model)
    p = len(rows)
    w = 0 if lift_basis is None else lift_basis.shape[1]
    stack = np.empty((n, p + w + 7, 2, m))
    observed = pts.image.reshape(n, m, 2)
    r = stack[:, -1]
    np.subtract(fx * xd + cx, observed[:, :, 0], out=r[:, 0])
    np.subtract(fy * yd + cy, observed[:, :, 1], out=r[:, 1])
    if skew != 0.0:
        r[:, 0] += skew * yd

    J_global = stack[:, :p]
    for out, row in enumerate(rows):
        u, v = J_global[:, out, 0], J_global[:, out, 1]
        if row == 0:  # fx (an anamorphic model's is fy / squeeze: no parameter of its own)
            u[:], v[:] = (0.0 if anamorphic else xd), 0.0
        elif row == 1:  # fy
            u[:], v[:] = (xd / g[SQUEEZE_ROW] if anamorphic else 0.0), yd
        elif row == 2:  # skew
            u[:], v[:] = yd, 0.0
        elif row == 3:  # cx
            u[:], v[:] = 1.0, 0.0
        elif row == 4:  # cy
            u[:], v[:] = 0.0, 1.0
        elif d_coef[row - 5] is not None:
            dxc, dyc = d_coef[row - 5]
            np.multiply(fx, dxc, out=u)
            if skew != 0.0:
                u += skew * dyc
            np.multiply(fy, dyc, out=v)
        else:  # a slot the model does not use has no effect: 0
            u[:], v[:] = 0.0, 0.0
        if anamorphic and row == SQUEEZE_ROW:  # fx = fy / squeeze
            u -= fx / g[SQUEEZE_ROW] * xd

    # Chain rule: r <- A (xd, yd) <- d_cam Xc <- [dXc/drvec | I], A = [[fx, skew], [0, fy]]. The
    # translation's derivatives are the rows of A d_cam themselves: formed in their place in the stack.
    J_pose = stack[:, p + w:p + w + 6]
    for k in range(3):
        np.multiply(fx, d_cam[0][k], out=J_pose[:, 3 + k, 0])
        if skew != 0.0:
            J_pose[:, 3 + k, 0] += skew * d_cam[1][k]
        np.multiply(fy, d_cam[1][k], out=J_pose[:, 3 + k, 1])
    ADP = [[J_pose[:, 3 + k, i] for k in range(3)] for i in range(2)]
    # dXc/drvec = -R [P]x M = -[R P]x (R M), P the board point: so row i of A d_cam times column j of
    # it is N_j . (Q x ADP_i), with Q = R P = Xc - t and N = R M (a lifted board's P has its Z: Q
    # holds it). The cross products are formed per point, then each view's N^T maps them (one
    # batched product) onto the rotation's three derivatives.
    Q = [Xc - poses[:, 3, None], Yc - poses[:, 4, None], Zc - poses[:, 5, None]]
    crossed = np.empty((n, 3, 2, m))
    for i in range(2):
        a = ADP[i]
        for k in range(3):
            k1, k2 = (k + 1) % 3, (k + 2) % 3
            out = crossed[:, k, i]
            np.multiply(Q[k1], a[k2], out=out)
            out -= Q[k2] * a[k1]
    np.matmul(np.transpose(R @ M, (0, 2, 1)), crossed.reshape(n, 3, 2 * m),
              out=stack[:, p + w:p + w + 3].reshape(n, 3, 2 * m))
    if w:
        # d Xc / d lift = R e_z, the board's normal in the camera frame; times d lift / d parameter.
        basis = lift_basis.reshape(n, m, w)
        for i in range(2):
            along = ADP[i][0] * R[:, 0, 2, None] + ADP[i][1] * R[:, 1, 2, None] + ADP[i][2] * R[:, 2, 2, None]
            for j in range(w):
                np.multiply(along, basis[:, :, j], out=stack[:, p + j, i])
    return stack


def project_camera_points(g: np.ndarray, points: np.ndarray, model: str = "brown", by_g: bool = True):
    """Pixels of points in the camera frame, with the derivatives the uncertainty needs.

    Args:
        g: (N_GLOBAL,) global parameters (GLOBAL_NAMES): K and the distortion coefficients.
        points: (N, 3) points (or ray directions) in the camera frame: z > 0 for the polynomial and
            division models; any direction but straight backwards for the fisheye.
        model: the lens model (module docstring).
        by_g: also d uv / d g (False: d_g is None, for a caller that moves the points alone).
    Returns:
        uv: (N, 2) pixels;
        d_g: (N, 2, N_GLOBAL) d uv / d g (zero in the coefficient slots the model does not use);
        d_point: (N, 2, 3) d uv / d point.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    (xd, yd), d_cam, d_coef = lens_derivatives(model, points[:, 0], points[:, 1], points[:, 2], g[5:],
                                               range(len(FULL_ORDER)) if by_g else ())
    fx, fy, skew, cx, cy = g[:5]
    fx = focal_x(g, model)
    anamorphic = family(model) == ANAMORPHIC
    n = len(points)
    uv = np.stack([fx * xd + skew * yd + cx, fy * yd + cy], axis=-1)
    d_g = np.zeros((n, 2, len(g))) if by_g else None
    if by_g:
        if anamorphic:  # fx = fy / squeeze
            d_g[:, 0, 1] = xd / g[SQUEEZE_ROW]
            d_g[:, 0, SQUEEZE_ROW] = -fx / g[SQUEEZE_ROW] * xd
        else:
            d_g[:, 0, 0] = xd
        d_g[:, 1, 1] = yd
        d_g[:, 0, 2] = yd
        d_g[:, 0, 3] = 1.0
        d_g[:, 1, 4] = 1.0
        for k, pair in enumerate(d_coef):
            if pair is not None:
                dxc, dyc = pair
                d_g[:, 0, 5 + k] += fx * dxc + skew * dyc
                d_g[:, 1, 5 + k] = fy * dyc
    # uv <- A (xd, yd) <- d_cam point, A = [[fx, skew], [0, fy]]; filled column by column (no (N, 2, 3)
    # temporaries: the quality maps call this on every pixel of a grid).
    d_point = np.empty((n, 2, 3))
    for k in range(3):
        d_point[:, 0, k] = fx * d_cam[0][k] + skew * d_cam[1][k]
        d_point[:, 1, k] = fy * d_cam[1][k]
    return uv, d_g, d_point
