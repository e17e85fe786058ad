"""Step 1 of Zhang's method: a homography per view, board plane (X, Y) to pixels (u, v).

Normalised DLT (Hartley 1997), then the maximum-likelihood refinement of Zhang's Appendix A: minimise
sum ||m_i - H(M_i)||^2 over the image points with Levenberg-Marquardt. All views are solved at once,
batched over a padded (n_views, m, 2) layout, because a video of a chart can give hundreds of views.
"""
from __future__ import annotations

import numpy as np

from ..errors import DegenerateGeometryError


def _normalisers(points: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """(n, 3, 3) similarities that move each view's points to zero mean and mean distance sqrt(2)."""
    w = valid[..., None].astype(float)
    count = w.sum(axis=1)  # (n, 1)
    centre = (points * w).sum(axis=1) / count  # (n, 2)
    d = points - centre[:, None, :]
    distance = np.sqrt(d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1])  # np.linalg.norm's sum, in its order
    mean_distance = (distance * valid).sum(axis=1) / count[:, 0]
    scale = np.sqrt(2.0) / mean_distance
    T = np.zeros((len(points), 3, 3))
    T[:, 0, 0] = T[:, 1, 1] = scale
    T[:, :2, 2] = -scale[:, None] * centre
    T[:, 2, 2] = 1.0
    return T


def _apply(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply (n, 3, 3) similarity T of `_normalisers` (T[0, 0] = T[1, 1], no rotation) to (n, m, 2)
    points: a scale and a shift, the same numbers as the 2 x 2 product (its off-diagonal terms are 0)."""
    return points * T[:, None, 0, 0, None] + T[:, None, :2, 2]


def _project(H: np.ndarray, board: np.ndarray):
    """(n, m) u, v and w of (n, m, 2) board points through (n, 3, 3) H."""
    X = board[..., 0]
    Y = board[..., 1]
    w = H[:, 2, 0, None] * X + H[:, 2, 1, None] * Y + H[:, 2, 2, None]
    u = (H[:, 0, 0, None] * X + H[:, 0, 1, None] * Y + H[:, 0, 2, None]) / w
    v = (H[:, 1, 0, None] * X + H[:, 1, 1, None] * Y + H[:, 1, 2, None]) / w
    return u, v, w


def estimate_batch(
    board: np.ndarray, image: np.ndarray, valid: np.ndarray, names: list[str], iterations: int = 5
) -> np.ndarray:
    """Normalised DLT, then the ML refinement, for every view at once.

    Args:
        board: (n, m, 2) board points (padding slots anywhere, marked by `valid`).
        image: (n, m, 2) pixels.
        valid: (n, m) bool, at least 4 non-collinear points a view.
        names: the views' names, for messages.
    Returns:
        (n, 3, 3) homographies, image ~ H [X, Y, 1], H[2, 2] = 1.
    Raises:
        DegenerateGeometryError: a view's points fit more than one homography.
    """
    if valid.all() and (board == board[:1]).all():
        # Every view shows the same board points (whole boards): one view's normaliser and normalised
        # points are every view's, to the bit (each view's sums are its own).
        Tb = np.repeat(_normalisers(board[:1], valid[:1]), len(board), axis=0)
        b = np.repeat(_apply(Tb[:1], board[:1]), len(board), axis=0)
    else:
        Tb = _normalisers(board, valid)
        b = _apply(Tb, board)
    Ti = _normalisers(image, valid)
    m = _apply(Ti, image)
    Hn = _null_vectors(b, m, valid, names).reshape(-1, 3, 3)
    Hn = Hn / Hn[:, 2:3, 2:3]  # h33 ~ centroid to centroid: far from 0 in the normalised frames
    Hn = _refine(Hn, b, m, valid, iterations)
    H = np.linalg.solve(Ti, Hn @ Tb)
    return H / H[:, 2:3, 2:3]


#: A view whose DLT normal matrix A^T A has its second-smallest eigenvalue below this fraction of its
#: largest (singular values 1e-6 apart) is solved again from A itself: below that, A^T A's rounding
#: (1e-16 of its largest eigenvalue) no longer tells a homography from a line of them.
NORMAL_EQUATIONS_BELOW = 1e-12


def _null_vectors(b: np.ndarray, m: np.ndarray, valid: np.ndarray, names: list[str]) -> np.ndarray:
    """(n, 9) unit null vectors of each view's DLT matrix A (rows [X, Y, 1, 0, 0, 0, -uX, -uY, -u] and
    [0, 0, 0, X, Y, 1, -vX, -vY, -v] of its normalised points), from A^T A's smallest eigenvector.

    A^T A comes from one (9, 9) product of [P, uP, vP], P = [X, Y, 1] a point (`_dlt_normal_matrix`). On normalised
    points (Hartley) A's singular values are a few apart, so the eigenvector is as good as A's singular
    vector (within 1e-15 on 150 views of 140 points), and it only seeds the ML refinement, which moves
    it by far more. A view with a near-zero second eigenvalue falls back on A's SVD, which also decides
    whether its points are degenerate, as before."""
    n, slots = valid.shape
    w = valid.astype(float)
    P = np.empty((n, slots, 9))
    P[..., 0:2] = b * w[..., None]
    P[..., 2] = w
    for j in range(3):  # column by column into place: a broadcast product into strided columns is slower
        np.multiply(P[..., j], m[..., 0], out=P[..., 3 + j])
        np.multiply(P[..., j], m[..., 1], out=P[..., 6 + j])
    N = _dlt_normal_matrix(np.transpose(P, (0, 2, 1)) @ P)
    values, vectors = np.linalg.eigh(N)  # ascending
    h = vectors[:, :, 0]
    doubtful = np.flatnonzero(values[:, 1] < NORMAL_EQUATIONS_BELOW * values[:, 8])
    if len(doubtful):
        h[doubtful] = _svd_null_vectors(b[doubtful], m[doubtful], valid[doubtful], [names[i] for i in doubtful])
    return h


def _dlt_normal_matrix(G: np.ndarray) -> np.ndarray:
    """(n, 9, 9) A^T A of DLT-shaped rows [P, 0, -uP] and [0, P, -vP] (P = [X, Y, 1] a point, or its
    derivative-weighted form) from G = L^T L, L = [P, uP, vP] stacked over the points: A^T A's blocks are
    P^T P, -P^T (uP), -P^T (vP) and (uP)^T (uP) + (vP)^T (vP), with no zero half of A formed."""
    N = np.zeros((len(G), 9, 9))
    N[:, 0:3, 0:3] = N[:, 3:6, 3:6] = G[:, 0:3, 0:3]
    N[:, 0:3, 6:9] = -G[:, 0:3, 3:6]
    N[:, 3:6, 6:9] = -G[:, 0:3, 6:9]
    N[:, 6:9, 0:3] = -G[:, 3:6, 0:3]
    N[:, 6:9, 3:6] = -G[:, 6:9, 0:3]
    N[:, 6:9, 6:9] = G[:, 3:6, 3:6] + G[:, 6:9, 6:9]
    return N


def _svd_null_vectors(b: np.ndarray, m: np.ndarray, valid: np.ndarray, names: list[str]) -> np.ndarray:
    """(n, 9) null vectors of the views' DLT matrices from their SVD.

    Raises:
        DegenerateGeometryError: a view's points fit more than one homography."""
    n, slots = valid.shape
    mask = valid[..., None].astype(float)
    A = np.zeros((n, slots, 2, 9))
    A[:, :, 0, 0:2] = b
    A[:, :, 0, 2] = 1.0
    A[:, :, 0, 6:8] = -m[..., :1] * b
    A[:, :, 0, 8] = -m[..., 0]
    A[:, :, 1, 3:5] = b
    A[:, :, 1, 5] = 1.0
    A[:, :, 1, 6:8] = -m[..., 1:2] * b
    A[:, :, 1, 8] = -m[..., 1]
    A = (A * mask[..., None]).reshape(n, 2 * slots, 9)
    # A = QR, and R (at most 9 x 9) has A's singular values and right singular vectors: its SVD costs a
    # fraction of A's. All nine right vectors, and the values padded with zeros to nine, so that a view
    # of four points (8 rows) still has its null vector last.
    R = np.linalg.qr(A, mode="r")
    _, s, Vt = np.linalg.svd(R, full_matrices=True)
    s = np.pad(s, ((0, 0), (0, 9 - s.shape[1])))
    degenerate = s[:, -2] < 1e-9 * s[:, 0]
    if degenerate.any():
        name = names[int(np.flatnonzero(degenerate)[0])]
        raise DegenerateGeometryError(
            f"view {name!r}: its points fit more than one homography (are they collinear?)"
        )
    return Vt[:, -1]


def _refine(Hn: np.ndarray, b: np.ndarray, m: np.ndarray, valid: np.ndarray, iterations: int) -> np.ndarray:
    """Levenberg-Marquardt on the 8 parameters of each normalised homography (h33 = 1), per view λ.

    Each iteration works on the views still improving only (after two iterations, a tenth of them);
    every view's arithmetic is its own, so that changes no view's answer."""
    n = len(Hn)
    Hn = np.array(Hn, dtype=float)
    mask = valid.astype(float)

    def residuals(H, b, m, mask):
        """(the (n, 2, m) residuals, the projection (u, v, w) they come from)."""
        u, v, w = _project(H, b)
        return np.stack([(u - m[..., 0]) * mask, (v - m[..., 1]) * mask], axis=1), (u, v, w)

    def cost(r):
        return np.einsum("nij,nij->n", r, r)

    r, uvw = residuals(Hn, b, m, mask)  # uvw: each view's projection (u, v, w) at its current H, as r
    c = cost(r)
    lam = np.full(n, 1e-3)
    active = np.ones(n, dtype=bool)
    for _ in range(iterations):
        idx = np.flatnonzero(active)
        H, bi, mi, maski, ri, ci, lami = Hn[idx], b[idx], m[idx], mask[idx], r[idx], c[idx], lam[idx]
        k = len(idx)
        X = bi[..., 0]
        Y = bi[..., 1]
        u, v, w = (a[idx] for a in uvw)
        iw = maski / w
        # The Jacobian's u rows are [Q, 0, -uQ'] and its v rows [0, Q, -vQ'], Q = [X, Y, 1] / w a point
        # and Q' its first two entries: J^T J and J^T r come from one (9, 9) and one (9, 2) product of
        # L = [Q, uQ, vQ], with no zero half of J formed (column by column into place: a broadcast
        # product into strided columns is slower).
        L = np.empty((k, b.shape[1], 9))
        np.multiply(X, iw, out=L[..., 0])
        np.multiply(Y, iw, out=L[..., 1])
        L[..., 2] = iw
        for j in range(3):
            np.multiply(L[..., j], u, out=L[..., 3 + j])
            np.multiply(L[..., j], v, out=L[..., 6 + j])
        Lt = np.transpose(L, (0, 2, 1))
        G = Lt @ L
        Gr = Lt @ np.transpose(ri, (0, 2, 1))  # (k, 9, 2): columns L^T r_u, L^T r_v
        JtJ = _dlt_normal_matrix(G)[:, :8, :8]  # h33 held at 1: its row and column left out
        g = np.empty((k, 8))
        g[:, 0:3] = Gr[:, 0:3, 0]
        g[:, 3:6] = Gr[:, 0:3, 1]
        g[:, 6:8] = -(Gr[:, 3:5, 0] + Gr[:, 6:8, 1])
        diag = np.diagonal(JtJ, axis1=1, axis2=2)
        step = -np.linalg.solve(JtJ + (lami[:, None] * diag + 1e-12)[:, :, None] * np.eye(8), g[:, :, None])[:, :, 0]
        candidate = H.reshape(k, 9).copy()
        candidate[:, :8] += step
        candidate = candidate.reshape(k, 3, 3)
        r_new, uvw_new = residuals(candidate, bi, mi, maski)
        c_new = cost(r_new)
        better = c_new < ci
        gain = np.where(better, (ci - c_new) / np.maximum(ci, 1e-300), 0.0)
        Hn[idx] = np.where(better[:, None, None], candidate, H)
        r[idx] = np.where(better[:, None, None], r_new, ri)
        for kept, new in zip(uvw, uvw_new):
            kept[idx[better]] = new[better]
        c[idx] = np.where(better, c_new, ci)
        lam[idx] = np.where(better, np.maximum(lami / 10, 1e-12), lami * 10)
        # An ML homography only seeds the closed form: a relative gain of 1e-10 is converged enough.
        active[idx] = ~(better & (gain < 1e-10)) & (lam[idx] < 1e12)
        if not active.any():
            break
    return Hn


def estimate(board: np.ndarray, image: np.ndarray) -> np.ndarray:
    """One view's homography: (N, 2) board points and pixels to (3, 3) H, DLT then ML."""
    valid = np.ones((1, len(board)), dtype=bool)
    return estimate_batch(board[None], image[None], valid, ["view"])[0]
