"""Each point weighed by its detected precision, and that precision checked against the residuals.

Detection estimates how precisely it placed each chessboard corner (`View.point_std_px`,
detect/corner_symmetry.py): a blurred or low-contrast corner is known less well. The maximum-likelihood
solve then weighs each point by 1 / (s_i^2 + s_0^2): s_i is its detected precision, and s_0 what the
residuals hold beyond the detected precision (the lens model's misfit, a board that is not flat,
corners wrong by more than their fit says). Without s_0 a few very sharp corners would carry the whole
solve on real photos, whose residuals are mostly not detection noise. A blurred corner then counts
less instead of being dropped.

    s_0^2 = max(0, mean(||e||^2) / 2 * 2N / (2N - P) - mean(s_i^2))

from the unweighted fit's residuals e (per coordinate, corrected for the P parameters fitted). The
weights are scaled to a median of 1, so the noise the covariance estimates from the residuals
(core/trust/uncertainty.py) is that of a median point.

`noise_report` is what the calibration reports: the detected precision, the residuals per
coordinate, their ratio, and s_0.
"""
from __future__ import annotations

import numpy as np

from ..lens.camera_model import StackedPoints
from ..types import Observations


def slot_std(obs: Observations, pts: StackedPoints) -> np.ndarray | None:
    """(S,) each slot's detected precision, px, in `stack`'s layout (a padding slot repeats its view's
    first point), or None unless every view has one."""
    if not obs.views or any(v.point_std_px is None for v in obs.views):
        return None
    out = np.empty(pts.n_views * pts.per_view)
    for i, view in enumerate(obs.views):
        start = i * pts.per_view
        k = len(view.point_std_px)
        out[start:start + k] = view.point_std_px
        out[start + k:start + pts.per_view] = view.point_std_px[0]
    return out


def unexplained_px(residuals: np.ndarray, std: np.ndarray, inlier: np.ndarray, n_params: int) -> float:
    """s_0 (module docstring): what the residuals hold beyond the detected precision, px per coordinate."""
    n2 = 2 * int(inlier.sum())
    per_coordinate = float(np.sum(residuals[inlier] ** 2) / max(n2 - n_params, 1))
    return float(np.sqrt(max(per_coordinate - float(np.mean(std[inlier] ** 2)), 0.0)))


def weights(std: np.ndarray, valid: np.ndarray, extra_px: float) -> np.ndarray:
    """(S,) 1 / (s_i^2 + s_0^2), scaled to a median of 1 over the valid slots; 0 on padding."""
    variance = std ** 2 + extra_px ** 2
    w = 1.0 / np.maximum(variance, 1e-12)
    return valid * w / np.median(w[valid])


def noise_report(residuals: np.ndarray, std: np.ndarray, inlier: np.ndarray, n_params: int,
                 extra_px: float) -> dict:
    """The quality object's `corner_noise`: detected precision against the residuals, px per coordinate."""
    n2 = 2 * int(inlier.sum())
    residual = float(np.sqrt(np.sum(residuals[inlier] ** 2) / max(n2 - n_params, 1)))
    estimated = float(np.sqrt(np.mean(std[inlier] ** 2)))
    return {"estimated_px": estimated, "median_px": float(np.median(std[inlier])), "residual_px": residual,
            "ratio": residual / estimated if estimated > 0 else None, "unexplained_px": float(extra_px)}
