"""Honest outliers: a robust noise scale, chi-square thresholds, and wrong corners told apart from misfit.

- **Scale.** sigma is 1.4826 times the median absolute deviation of every residual coordinate: a few
  wrong corners cannot inflate it, and unlike a median over the points kept so far it does not
  shrink as points are dropped (which made rejection feed on itself: 17 % of a clean set at 3 sigma).
- **Threshold.** A residual (e_u, e_v) of Gaussian noise has |e|^2 / sigma^2 ~ chi-square with 2
  degrees of freedom. "k sigma" means the two-sided tail of k sigma in one dimension, p = erfc(k /
  sqrt 2), so a point is beyond it when |e|^2 / sigma^2 > chi2.isf(p, 2) (4 sigma: 4.4 sigma in
  the norm).
- **Wrong corner or misfit.** A wrong corner is off on its own; a model that is too simple, or a
  bent board, moves neighbouring corners together, smoothly. So each point's residual is also
  compared with what its board neighbours predict for it: the innovation e_i - a_i, where a
  quadratic surface e = a + B (X - X_i) + ... is fitted by least squares to the residuals of its
  NEIGHBOURS nearest board points in the same view (so a misfit's gradient and curvature, strongest at
  a board's corners, are followed too), on its own robust scale. A point beyond the threshold in both is a gross outlier;
  beyond it only in the residual, it is systematic, and is never dropped.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.stats import chi2

from .camera_model import StackedPoints

#: MAD to standard deviation for Gaussian data.
MAD_TO_SIGMA = 1.4826
#: How many board neighbours predict a point's residual (with a quadratic surface: 6 unknowns).
NEIGHBOURS = 12
#: Views are processed in blocks of this many, to bound the memory of the neighbour search.
BLOCK_VIEWS = 512


def robust_sigma(residuals: np.ndarray) -> float:
    """sigma per coordinate, pixels, from the MAD of (N, 2) residuals (both coordinates pooled)."""
    values = np.asarray(residuals, dtype=float).reshape(-1)
    if len(values) == 0:
        return 0.0
    return float(MAD_TO_SIGMA * np.median(np.abs(values - np.median(values))))


def norm_threshold(sigmas: float) -> float:
    """The chi-square (2 dof) threshold on |e|^2 / sigma^2 that "k sigma" means (module docstring)."""
    return float(chi2.isf(math.erfc(sigmas / math.sqrt(2.0)), 2))


def innovations(pts: StackedPoints, residuals: np.ndarray, usable: np.ndarray) -> np.ndarray:
    """(S, 2) each point's residual minus the plane fitted to the residuals of its NEIGHBOURS nearest
    usable board points in the same view, evaluated at the point (0 with too few neighbours)."""
    n, m = pts.n_views, pts.per_view
    board = pts.board.reshape(n, m, 2)
    res = residuals.reshape(n, m, 2)
    use = usable.reshape(n, m)
    out = np.zeros((n, m, 2))
    for start in range(0, n, BLOCK_VIEWS):
        b = board[start:start + BLOCK_VIEWS]
        d = np.linalg.norm(b[:, :, None, :] - b[:, None, :, :], axis=-1)  # (v, m, m)
        d[:, np.arange(m), np.arange(m)] = np.inf  # not its own neighbour
        d[~use[start:start + BLOCK_VIEWS][:, None, :].repeat(m, axis=1)] = np.inf
        k = min(NEIGHBOURS, m - 1)
        if k < 3:
            continue
        nearest = np.argpartition(d, k - 1, axis=2)[:, :, :k]  # (v, m, k)
        found = (np.take_along_axis(d, nearest, axis=2) < np.inf).astype(float)
        here = res[start:start + BLOCK_VIEWS]
        gather = np.broadcast_to(np.arange(len(b))[:, None, None], nearest.shape)
        neighbour_res = here[gather, nearest]  # (v, m, k, 2)
        offsets = b[gather, nearest] - b[:, :, None, :]  # board position relative to the point
        # Offsets in units of the neighbourhood's size, so the quadratic terms are of the linear ones' size.
        spread = np.sqrt(np.sum(found[..., None] * offsets**2, axis=(2, 3)) / np.maximum(found.sum(axis=2), 1))
        u = offsets / np.maximum(spread, 1e-30)[:, :, None, None]
        x, y = u[..., 0], u[..., 1]
        design = np.stack([np.ones_like(x), x, y, x * x, x * y, y * y], axis=-1) * found[..., None]
        normal = np.swapaxes(design, -1, -2) @ design  # (v, m, 6, 6)
        rhs = np.swapaxes(design, -1, -2) @ (neighbour_res * found[..., None])  # (v, m, 6, 2)
        # A little ridge on the curvature only: neighbours on one line still give a plane (or a line).
        normal = normal + 1e-3 * np.diag([0.0, 0.0, 0.0, 1.0, 1.0, 1.0])
        normal[..., 0, 0] += 1e-9
        plane = np.linalg.solve(normal, rhs)  # (v, m, 6, 2); row 0 is the fit at the point
        enough = found.sum(axis=2) >= 6
        out[start:start + BLOCK_VIEWS] = np.where(enough[..., None], here - plane[:, :, 0, :], 0.0)
    return out.reshape(-1, 2)


def classify(pts: StackedPoints, residuals: np.ndarray, usable: np.ndarray, sigmas: float):
    """Which usable points are gross outliers, and which are beyond the threshold but systematic.

    Args:
        pts: the stacked observations; residuals: (S, 2) px; usable: (S,) the points to judge (and to
            estimate the scales from).
        sigmas: the threshold, "k sigma" (module docstring).
    Returns:
        (gross (S,) bool, systematic (S,) bool, sigma px).
    """
    sigma = robust_sigma(residuals[usable])
    if sigma <= 0:
        nothing = np.zeros(len(residuals), bool)
        return nothing, nothing, sigma
    limit = norm_threshold(sigmas)
    beyond = usable & (np.einsum("ni,ni->n", residuals, residuals) / sigma**2 > limit)
    innovation = innovations(pts, residuals, usable)
    sigma_innovation = robust_sigma(innovation[usable]) or sigma
    isolated = np.einsum("ni,ni->n", innovation, innovation) / sigma_innovation**2 > limit
    return beyond & isolated, beyond & ~isolated, sigma
