"""Step 1 of Zhang's method: a homography per view, board plane (X, Y) to pixels (u, v).

Normalised DLT (Hartley 1997), then the maximum-likelihood refinement of Zhang's Appendix A: minimise
sum ||m_i - H(M_i)||^2 over the image points with Levenberg-Marquardt.
"""
from __future__ import annotations

import numpy as np

from .errors import DegenerateGeometryError


def _normalising_transform(points: np.ndarray) -> np.ndarray:
    """The similarity that moves (N, 2) points to zero mean and mean distance sqrt(2) (Hartley)."""
    centre = points.mean(axis=0)
    mean_distance = np.mean(np.linalg.norm(points - centre, axis=1))
    scale = np.sqrt(2.0) / mean_distance
    return np.array([[scale, 0.0, -scale * centre[0]], [0.0, scale, -scale * centre[1]], [0.0, 0.0, 1.0]])


def _apply(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    return points @ T[:2, :2].T + T[:2, 2]


def dlt(board: np.ndarray, image: np.ndarray) -> np.ndarray:
    """Normalised DLT homography.

    Args:
        board: (N, 2) board points (any unit), N >= 4, not collinear.
        image: (N, 2) pixels.
    Returns:
        (3, 3) H with image ~ H [X, Y, 1], scaled so that H[2, 2] = 1 when possible.
    """
    Tb = _normalising_transform(board)
    Ti = _normalising_transform(image)
    b = _apply(Tb, board)
    m = _apply(Ti, image)
    n = len(b)
    A = np.zeros((2 * n, 9))
    A[0::2, 0:2] = b
    A[0::2, 2] = 1.0
    A[0::2, 6:8] = -m[:, :1] * b
    A[0::2, 8] = -m[:, 0]
    A[1::2, 3:5] = b
    A[1::2, 5] = 1.0
    A[1::2, 6:8] = -m[:, 1:2] * b
    A[1::2, 8] = -m[:, 1]
    _, s, Vt = np.linalg.svd(A, full_matrices=False)
    if s[-2] < 1e-9 * s[0]:
        raise DegenerateGeometryError("the points of a view fit more than one homography (are they collinear?)")
    Hn = Vt[-1].reshape(3, 3)
    H = np.linalg.solve(Ti, Hn @ Tb)
    return H / H[2, 2] if abs(H[2, 2]) > 1e-12 * np.abs(H).max() else H / np.linalg.norm(H)


def _project(H: np.ndarray, board: np.ndarray) -> np.ndarray:
    w = board @ H[2, :2] + H[2, 2]
    return np.column_stack([board @ H[0, :2] + H[0, 2], board @ H[1, :2] + H[1, 2]]) / w[:, None]


def refine(H: np.ndarray, board: np.ndarray, image: np.ndarray, iterations: int = 20) -> np.ndarray:
    """Maximum-likelihood homography (Zhang's Appendix A) by Levenberg-Marquardt from `H`.

    Works in Hartley-normalised coordinates with h33 = 1 there, so the 8 free parameters are well scaled.
    Args and returns as for `dlt`.
    """
    Tb = _normalising_transform(board)
    Ti = _normalising_transform(image)
    b = _apply(Tb, board)
    m = _apply(Ti, image)
    Hn = Ti @ H @ np.linalg.inv(Tb)
    if abs(Hn[2, 2]) < 1e-9 * np.abs(Hn).max():
        return H  # h33 ~ 0 in the normalised frame: leave the DLT estimate as it is
    h = (Hn / Hn[2, 2]).reshape(9)[:8]
    ones = np.ones(len(b))
    M = np.column_stack([b, ones])  # (N, 3)

    def residual(h8):
        Hc = np.append(h8, 1.0).reshape(3, 3)
        return (_project(Hc, b) - m).reshape(-1)

    r = residual(h)
    cost = r @ r
    lam = 1e-3
    for _ in range(iterations):
        Hc = np.append(h, 1.0).reshape(3, 3)
        w = M @ Hc[2]
        u = (M @ Hc[0]) / w
        v = (M @ Hc[1]) / w
        J = np.zeros((2 * len(b), 8))
        J[0::2, 0:3] = M / w[:, None]
        J[1::2, 3:6] = M / w[:, None]
        J[0::2, 6:8] = -(u / w)[:, None] * b
        J[1::2, 6:8] = -(v / w)[:, None] * b
        A = J.T @ J
        g = J.T @ r
        improved = False
        for _ in range(10):
            step = np.linalg.solve(A + lam * np.diag(np.diag(A) + 1e-12), -g)
            r_new = residual(h + step)
            cost_new = r_new @ r_new
            if cost_new < cost:
                h, r, lam = h + step, r_new, max(lam / 10, 1e-12)
                improved = cost - cost_new > 1e-14 * cost
                cost = cost_new
                break
            lam *= 10
        if not improved:
            break
    Hn = np.append(h, 1.0).reshape(3, 3)
    H = np.linalg.solve(Ti, Hn @ Tb)
    return H / H[2, 2]


def estimate(board: np.ndarray, image: np.ndarray) -> np.ndarray:
    """DLT followed by the ML refinement: the homography Zhang's step 1 asks for."""
    return refine(dlt(board, image), board, image)
