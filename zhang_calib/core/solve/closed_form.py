"""Step 2 of Zhang's method: intrinsics in closed form from V b = 0, then the extrinsics.

Zhang 2000, section 3.1 and Appendix B. B = K^-T K^-1 is symmetric, b = (B11, B12, B22, B13, B23, B33),
and each homography H = [h1 h2 h3] gives two rows of V: v12^T and (v11 - v22)^T, eq. (8).

The solve runs in pixel coordinates normalised by the image size (centre to 0, scale 1/max(W, H)), so
that the columns of V are of comparable size and the SVD's conditioning means something.
"""
from __future__ import annotations

import numpy as np

from ..errors import PARALLEL_BOARDS, DegenerateGeometryError, NoPinholeCameraError, NotEnoughDataError
from ..rotation import matrices_to_rodrigues

#: Below this ratio of V's second-smallest to largest singular value the views do not fix b.
DEGENERATE_V = 1e-7

_B_NAMES = ("B11", "B12", "B22", "B13", "B23", "B33")


def _v(H: np.ndarray, i: int, j: int) -> np.ndarray:
    """(n, 6) Zhang's v_ij of each of the (n, 3, 3) homographies."""
    hi, hj = H[:, :, i].T, H[:, :, j].T
    return np.stack(
        [
            hi[0] * hj[0],
            hi[0] * hj[1] + hi[1] * hj[0],
            hi[1] * hj[1],
            hi[2] * hj[0] + hi[0] * hj[2],
            hi[2] * hj[1] + hi[1] * hj[2],
            hi[2] * hj[2],
        ],
        axis=1,
    )


def _pixel_normaliser(image_size: tuple[int, int], centre: np.ndarray | None = None) -> np.ndarray:
    W, H = image_size
    c = np.array([(W - 1) / 2.0, (H - 1) / 2.0]) if centre is None else centre
    s = 1.0 / max(W, H)
    return np.array([[s, 0.0, -s * c[0]], [0.0, s, -s * c[1]], [0.0, 0.0, 1.0]])


def intrinsics(
    homographies: list[np.ndarray],
    image_size: tuple[int, int],
    zero_skew: bool = False,
    principal_point: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Solve V b = 0 by SVD of V (not eigenvalues of V^T V, which would square its condition number).

    Args:
        homographies: one (3, 3) board-to-pixel homography per view.
        image_size: (W, H) pixels.
        zero_skew: add Zhang's zero-skew constraint (B12 = 0). Needed with 2 views.
        principal_point: (2,) pixels when known; then B13 = B23 = 0 in the frame centred on it. With
            zero_skew too, one view is enough (the two focal lengths).
    Returns:
        K: (3, 3) camera matrix in pixels;
        singular_values: of V restricted to the unknowns, largest first.
    Raises:
        NotEnoughDataError: fewer views than the unknowns need.
        DegenerateGeometryError: V does not fix b (parallel boards, pure translation), or B is not a
            valid (positive definite) image of the absolute conic.
    """
    free = np.ones(6, dtype=bool)
    if zero_skew:
        free[1] = False
    if principal_point is not None:
        free[3] = free[4] = False
    unknowns = int(free.sum()) - 1  # b is defined up to scale
    n = len(homographies)
    if 2 * n < unknowns:
        needs = (unknowns + 1) // 2
        raise NotEnoughDataError(
            f"{n} view(s) give {2 * n} equations, but the closed form needs {unknowns}: use at least "
            f"{needs} views, or fix the skew and the principal point"
        )
    N = _pixel_normaliser(image_size, principal_point)
    Hn = N @ np.asarray(homographies, dtype=float).reshape(n, 3, 3)
    flat = Hn.reshape(n, 9)
    Hn = Hn / np.sqrt([h @ h for h in flat])[:, None, None]  # each one's Frobenius norm, as np.linalg.norm
    # Two rows a view, v12^T then (v11 - v22)^T.
    V = np.stack([_v(Hn, 0, 1), _v(Hn, 0, 0) - _v(Hn, 1, 1)], axis=1).reshape(2 * n, 6)[:, free]
    # Vt is all we need. A V with fewer rows than columns (2n = unknowns) needs full_matrices to get
    # its null vector as Vt's last row; a tall one must not, or U is 2n x 2n (13 GB for 20,000 views).
    _, s, Vt = np.linalg.svd(V, full_matrices=V.shape[0] < V.shape[1])
    s = np.concatenate([s, np.zeros(V.shape[1] - len(s))])
    if s[-2] < DEGENERATE_V * s[0]:
        raise DegenerateGeometryError(PARALLEL_BOARDS)
    b = np.zeros(6)
    b[free] = Vt[-1]
    K_normalised = _k_from_b(b)
    return np.linalg.solve(N, K_normalised), s


def _k_from_b(b: np.ndarray) -> np.ndarray:
    """Zhang's Appendix B: the intrinsics from b, up to the sign of b."""
    if b[0] < 0:
        b = -b
    B11, B12, B22, B13, B23, B33 = b
    denominator = B11 * B22 - B12 * B12
    if B11 <= 0 or denominator <= 0:
        raise NoPinholeCameraError(
            "the homographies give no valid camera (B is not positive definite); the views are too "
            "similar or too noisy: add photos with the board tilted in different directions"
        )
    v0 = (B12 * B13 - B11 * B23) / denominator
    lam = B33 - (B13 * B13 + v0 * (B12 * B13 - B11 * B23)) / B11
    if lam / B11 <= 0:
        raise NoPinholeCameraError(
            "the homographies give no valid camera (negative focal length squared); the views are too "
            "similar or too noisy: add photos with the board tilted in different directions"
        )
    alpha = np.sqrt(lam / B11)
    beta = np.sqrt(lam * B11 / denominator)
    gamma = -B12 * alpha * alpha * beta / lam
    u0 = gamma * v0 / beta - B13 * alpha * alpha / lam
    return np.array([[alpha, gamma, u0], [0.0, beta, v0], [0.0, 0.0, 1.0]])


def extrinsics(K: np.ndarray, homographies: np.ndarray) -> np.ndarray:
    """T_cam_board of every view from K and its homography (Zhang section 3.1).

    R = [r1 r2 r1 x r2] is made a rotation by SVD (Appendix C); the board is put in front of the camera
    (t_z > 0).
    Args:
        K: (3, 3); homographies: (n, 3, 3).
    Returns:
        (n, 6) rows (rvec, tvec), tvec in the board's unit.
    """
    A = np.linalg.solve(K, homographies)  # (n, 3, 3) = lambda [r1 r2 t]
    scale = 1.0 / np.linalg.norm(A[:, :, 0], axis=1)
    scale = np.where(A[:, 2, 2] * scale < 0, -scale, scale)
    r1 = scale[:, None] * A[:, :, 0]
    r2 = scale[:, None] * A[:, :, 1]
    t = scale[:, None] * A[:, :, 2]
    M = np.stack([r1, r2, np.cross(r1, r2)], axis=2)
    U, _, Vt = np.linalg.svd(M)
    flip = np.linalg.det(U @ Vt) < 0
    U[flip, :, 2] *= -1.0
    R = U @ Vt
    rvecs = matrices_to_rodrigues(R)
    return np.concatenate([rvecs, t], axis=1)
