"""How well the data pin down each parameter: standard deviations and a conditioning check.

The covariance of the free parameters is sigma^2 (J^T J)^-1 at the optimum, with sigma^2 estimated
from the residuals, sum ||e||^2 / (2 N - P) (N inlier points, P free parameters). The global block
of (J^T J)^-1 is S^-1, the inverse Schur complement; a pose block is V^-1 + V^-1 W^T S^-1 W V^-1.

That is the covariance of independent pixel noise. Given the stacked points, the views are also
compared with each other (a jackknife over views, core/trust/view_jackknife.py): a parameter on which
they disagree more than their pixel noise explains takes its standard deviation from them, and the
covariance reported, which every later figure reads, is that wider one.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..lens.camera_model import GLOBAL_NAMES, StackedPoints
from ..errors import DegenerateGeometryError
from ..solve.refine import Parametrisation, RefineResult
from . import view_jackknife

#: Below this reciprocal condition number of the scaled S, some parameter combination is not
#: determined at all; below WEAK it is poorly determined.
SINGULAR = 1e-13
WEAK = 1e-8


@dataclass
class Uncertainty:
    """Attributes:
        std: {name: one standard deviation} for every free global parameter (GLOBAL_NAMES).
        covariance: (11, 11) covariance of the global parameters (GLOBAL_NAMES order), with the poses
            marginalised; rows and columns of fixed parameters are 0.
        pose_std: per view, (6,) standard deviations of (rvec [rad], tvec [m]).
        sigma_px: the estimated noise per coordinate, pixels.
        warnings: sentences about weakly determined parameters, and about views that disagree.
        noise_std: {name: std} of independent pixel noise alone (std is the larger where they differ).
        noise_covariance: (11, 11) the covariance of independent pixel noise alone, as `covariance`.
        views: the jackknife over views (None when no points were given to compare them).
    """

    std: dict[str, float]
    covariance: np.ndarray
    pose_std: list[np.ndarray]
    sigma_px: float
    warnings: list[str]
    noise_std: dict[str, float] = field(default_factory=dict)
    noise_covariance: np.ndarray | None = None
    views: view_jackknife.ViewSpread | None = None


def estimate(result: RefineResult, param: Parametrisation, weights, inlier, n_views: int,
             pts: StackedPoints | None = None, poses: bool = True) -> Uncertainty:
    """Standard deviations at the optimum; DegenerateGeometryError if the normal matrix is singular.

    With `pts` (the stacked points the fit used) the views are compared (module docstring) and the
    covariance and std are the larger of the two where they differ; without, pixel noise alone.
    `poses`: also each view's pose std (else its pose_std is empty: for a lens wanted alone)."""
    r2 = np.einsum("ni,ni->n", result.residuals, result.residuals)
    n_obs = 2 * int(inlier.sum())
    n_params = len(param.names) + 6 * n_views
    dof = max(n_obs - n_params, 1)
    sigma2 = float(np.sum(weights * r2) / dof)
    S = result.schur
    warnings: list[str] = []
    if S.size:
        d = np.sqrt(np.maximum(np.diag(S), 1e-300))
        Sn = S / np.outer(d, d)
        eigenvalues, eigenvectors = np.linalg.eigh(Sn)
        rcond = eigenvalues[0] / eigenvalues[-1]
        weakest = _describe(eigenvectors[:, 0], param.names)
        if rcond < SINGULAR:
            raise DegenerateGeometryError(
                f"the views do not determine {weakest}: the boards are too close to parallel or the "
                "camera only translated; tilt the board differently between photos, or fix those parameters"
            )
        if rcond < WEAK:
            warnings.append(f"weak geometry: {weakest} is poorly determined (condition {1 / rcond:.1e})")
        S_inv = np.linalg.inv(S)
        cov_c = sigma2 * S_inv
    else:
        S_inv = np.zeros((0, 0))
        cov_c = S_inv
    touched = param.columns.any(axis=1) if param.columns.size else np.zeros(len(GLOBAL_NAMES), bool)

    def deviations(cov_free: np.ndarray) -> tuple[np.ndarray, dict[str, float]]:
        cov = param.columns @ cov_free @ param.columns.T
        return cov, {GLOBAL_NAMES[i]: float(np.sqrt(max(cov[i, i], 0.0))) for i in np.flatnonzero(touched)}

    noise_cov_g, noise_std = deviations(cov_c)
    views = None
    if pts is not None and S.size:
        views = view_jackknife.jackknife(result, param, pts, weights, sigma2)
        cov_c = view_jackknife.widen(cov_c, views)
        warnings.extend(view_jackknife.warnings(views))
    cov_g, std = deviations(cov_c)

    pose_std = []
    if poses:
        V_inv = np.linalg.inv(result.V)
        Y = np.einsum("nij,npj->nip", V_inv, result.W)  # V^-1 W^T, (n, 6, p)
        cov_pose = V_inv + (Y @ S_inv) @ np.transpose(Y, (0, 2, 1))  # Y S^-1 Y^T, view by view
        # each view's row of std, from all views' diagonals at once
        pose_std = list(np.sqrt(np.maximum(np.diagonal(cov_pose, axis1=1, axis2=2), 0.0) * sigma2))
    return Uncertainty(std=std, covariance=cov_g, pose_std=pose_std, sigma_px=float(np.sqrt(sigma2)),
                       warnings=warnings, noise_std=noise_std, noise_covariance=noise_cov_g,
                       views=views)


def _describe(vector: np.ndarray, names: list[str]) -> str:
    """The parameters that dominate a (near-)null direction, e.g. 'fx and cy'."""
    weights = np.abs(vector)
    order = np.argsort(weights)[::-1]
    chosen = [names[i] for i in order if weights[i] > 0.3 * weights[order[0]]][:3]
    return " and ".join(chosen) if len(chosen) <= 2 else ", ".join(chosen[:-1]) + " and " + chosen[-1]
