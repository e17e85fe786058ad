"""Honest outliers: a robust noise scale, chi-square thresholds, and wrong corners told apart from misfit.

- **Scale.** sigma is 1.4826 times the median absolute deviation of every residual coordinate: a few
  wrong corners cannot inflate it, and unlike a median over the points kept so far it does not
  shrink as points are dropped (which made rejection feed on itself: 17 % of a clean set at 3 sigma).
- **Threshold.** A residual (e_u, e_v) of Gaussian noise has |e|^2 / sigma^2 ~ chi-square with 2
  degrees of freedom. "k sigma" means the two-sided tail of k sigma in one dimension, p = erfc(k /
  sqrt 2), so a point is beyond it when |e|^2 / sigma^2 > chi2.isf(p, 2) = -2 ln p, the closed form
  of the chi-square survival function with 2 degrees of freedom, exp(-x / 2) (4 sigma: 4.4 sigma in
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

from ..lens.camera_model import StackedPoints

#: MAD to standard deviation for Gaussian data.
MAD_TO_SIGMA = 1.4826
#: How many board neighbours predict a point's residual (with a quadratic surface: 6 unknowns).
NEIGHBOURS = 12
#: Points are judged in blocks of this many, to bound the memory of the neighbour search.
BLOCK_SLOTS = 4096
#: The innovations' own scale is estimated on at most this many points (a fixed subsample).
SCALE_SAMPLE = 4000


def robust_sigma(residuals: np.ndarray) -> float:
    """sigma per coordinate, pixels, from the MAD of (N, 2) residuals (both coordinates pooled)."""
    values = np.asarray(residuals, dtype=float).reshape(-1)
    if len(values) == 0:
        return 0.0
    return float(MAD_TO_SIGMA * np.median(np.abs(values - np.median(values))))


def norm_threshold(sigmas: float) -> float:
    """The chi-square (2 dof) threshold on |e|^2 / sigma^2 that "k sigma" means (module docstring).

    The chi-square law with 2 degrees of freedom is the exponential of mean 2: isf(p) = -2 ln p, in
    closed form (scipy.stats would take most of a second to import, in every calibration).
    """
    p = math.erfc(sigmas / math.sqrt(2.0))
    return -2.0 * math.log(p) if p > 0.0 else math.inf


def innovations(pts: StackedPoints, residuals: np.ndarray, usable: np.ndarray, slots: np.ndarray) -> np.ndarray:
    """(len(slots), 2) each given slot's residual minus the quadratic surface fitted to the residuals
    of its NEIGHBOURS nearest usable board points in the same view, evaluated at the point (0 with
    fewer than 6 neighbours).

    Args:
        slots: (K,) indices of the slots to judge; only they are computed (the others never need it).
    """
    m = pts.per_view
    out = np.zeros((len(slots), 2))
    k = min(NEIGHBOURS, m - 1)
    if k < 6 or len(slots) == 0:
        return out
    board_x = pts.board[:, 0].reshape(-1, m)  # (views, m)
    board_y = pts.board[:, 1].reshape(-1, m)
    by_view = usable.reshape(-1, m)
    # Views of one layout (the same board points in the same slots, the same ones usable) give a point
    # the same neighbours and the same surface design: each (layout, slot) is worked out once, on the
    # first view of that layout, and only the residuals differ from view to view.
    seen: dict[bytes, int] = {}
    first_view, layout = [], np.empty(len(by_view), np.int64)
    for i, key in enumerate(map(bytes, np.concatenate([board_x, board_y, by_view], axis=1))):
        layout[i] = seen.setdefault(key, len(seen))
        if layout[i] == len(first_view):
            first_view.append(i)
    first_view = np.array(first_view)
    for start in range(0, len(slots), BLOCK_SLOTS):
        chosen = slots[start:start + BLOCK_SLOTS]
        view, own = np.divmod(chosen, m)
        kinds, kind = np.unique(layout[view] * m + own, return_inverse=True)
        typical = first_view[kinds // m] * m + kinds % m  # a slot of each kind
        nearest, found, design = _surface_design(pts, board_x, board_y, by_view, typical, k)
        normal = np.swapaxes(design, -1, -2) @ design  # (kinds, 6, 6)
        # A little ridge on the curvature only: neighbours on one line still give a plane (or a line).
        normal = normal + 1e-3 * np.diag([0.0, 0.0, 0.0, 1.0, 1.0, 1.0])
        normal[:, 0, 0] += 1e-9
        # The surface's value at the point (its row 0) is linear in the neighbours' residuals, with
        # weights that depend on the kind alone: row 0 of normal^-1 design^T (design is 0 at the
        # neighbours not found), formed once a kind and applied to every slot's residuals.
        at_point = np.linalg.solve(normal, np.swapaxes(design, -1, -2))[:, 0, :]  # (kinds, k)
        neighbour = (view * m)[:, None] + nearest[kind]
        surface = np.einsum("ck,ckd->cd", at_point[kind], residuals[neighbour])  # (c, 2)
        enough = found.sum(axis=1)[kind] >= 6
        out[start:start + BLOCK_SLOTS] = np.where(enough[:, None], residuals[chosen] - surface, 0.0)
    return out


def _surface_design(pts: StackedPoints, board_x, board_y, by_view, chosen: np.ndarray, k: int):
    """For each slot in `chosen`: its k nearest usable board points in its view (slots within the view,
    (c, k)), which of them are real (1.0, or 0.0 past the usable ones), and the quadratic surface's
    design at them ((c, k, 6), offsets in units of the neighbourhood's size)."""
    m = pts.per_view
    view, own = np.divmod(chosen, m)
    at = pts.board[chosen]
    dx = board_x[view] - at[:, 0, None]
    dy = board_y[view] - at[:, 1, None]
    d = np.sqrt(dx * dx + dy * dy)  # (c, m), as np.linalg.norm over the pair
    d[~by_view[view]] = np.inf  # unusable points
    d[np.arange(len(chosen)), own] = np.inf  # and itself
    nearest = np.argpartition(d, k - 1, axis=1)[:, :k]  # (c, k)
    found = (np.take_along_axis(d, nearest, axis=1) < np.inf).astype(float)
    offsets = pts.board[(view * m)[:, None] + nearest] - at[:, None, :]  # (c, k, 2)
    # In units of the neighbourhood's size, so the quadratic terms are of the linear ones' size.
    spread = np.sqrt(np.sum(found[..., None] * offsets**2, axis=(1, 2)) / np.maximum(found.sum(axis=1), 1))
    u = offsets / np.maximum(spread, 1e-30)[:, None, None]
    x, y = u[..., 0], u[..., 1]
    design = np.stack([np.ones_like(x), x, y, x * x, x * y, y * y], axis=-1) * found[..., None]
    return nearest, found, design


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
    candidates = np.flatnonzero(beyond)
    if len(candidates) == 0:
        return beyond, beyond.copy(), sigma
    everyone = np.flatnonzero(usable)
    if len(everyone) > SCALE_SAMPLE:  # a fixed subsample: the same points always give the same scale
        everyone = np.random.default_rng(0).choice(everyone, SCALE_SAMPLE, replace=False)
    sigma_innovation = robust_sigma(innovations(pts, residuals, usable, everyone)) or sigma
    innovation = innovations(pts, residuals, usable, candidates)
    isolated = np.zeros(len(residuals), bool)
    isolated[candidates] = np.einsum("ni,ni->n", innovation, innovation) / sigma_innovation**2 > limit
    return beyond & isolated, beyond & ~isolated, sigma
