"""A board that is not flat: its bow along each axis, estimated with the lens (mrcal's calobject_warp).

A printed sheet on card, or a board held by hand, sags or bows. Zhang's method takes the board to be
flat; a bow of a few tenths of a millimetre over 300 mm then biases the focal length by a fraction of
a percent, and the residuals alone cannot say whether the board or the lens is to blame. As mrcal
does, the board's points are lifted off their plane by

    z(X, Y) = c_x (1 - u^2) + c_y (1 - v^2),   u, v in [-1, 1] across the board's points,

two extra global parameters (metres, along the board's +Z): the bow at the board's centre relative to
its edges, along each board axis. `refine_with_warp` is the maximum-likelihood refinement with them
free: the same Levenberg-Marquardt with a Schur complement as core/solve/refine.py, the two bow
parameters joining the lens's global block. Its normal equations are refine.py's `normal_blocks` of the
lifted board (core/lens/camera_model.py's `jacobian_stack` with a lift): the pose derivative of a
point (X, Y, z) is the usual -R [P]x M (core/rotation.py), and a bow parameter's is the pixel's
derivative along the board's normal times the basis.

The result's Schur complement is that of the lens alone with the bow marginalised (the inverse of the
lens block of the joint inverse), so core/trust/uncertainty.py's standard deviations of the lens
include what the bow leaves unknown.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..lens.camera_model import StackedPoints, project_points
from ..rotation import rodrigues_batch
from .refine import Parametrisation, RefineResult, _blocks, damped_step, normal_blocks, schur_complement

N_WARP = 2
WARP_NAMES = ("bow_x", "bow_y")
MAX_ITERATIONS = 100


@dataclass
class WarpFit:
    """Attributes:
        result: the refinement (residuals with the bow; schur: the lens block, bow marginalised).
        warp: (2,) c_x, c_y, metres.
        warp_inverse: (2, 2) the bow block of the inverse normal matrix (times sigma^2: its covariance).
    """

    result: RefineResult
    warp: np.ndarray
    warp_inverse: np.ndarray


def extent(board_points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) corners of the board points' bounding box, metres: u, v run -1..1 across it."""
    b = np.asarray(board_points, float).reshape(-1, 2)
    return b.min(axis=0), b.max(axis=0)


def basis(board: np.ndarray, box) -> np.ndarray:
    """(S, 2) d z / d (c_x, c_y) at each board point: (1 - u^2, 1 - v^2)."""
    low, high = box
    uv = 2 * (board - low) / np.maximum(high - low, 1e-12) - 1
    return 1 - uv ** 2


def lift(pts: StackedPoints, warp, box) -> np.ndarray:
    """(S,) each point's height above the board's plane, metres: z(X, Y) of the module docstring."""
    return basis(pts.board, box) @ np.asarray(warp, float)


def project(g, poses, pts: StackedPoints, warp, box, model: str) -> np.ndarray:
    """(S, 2) pixels of the bowed board's points."""
    return project_points(g, poses, pts, model, lift=lift(pts, warp, box))


def _normal_equations(g, poses, warp, pts, param: Parametrisation, box, sqrt_w, free_warp: bool):
    """refine.py's normal equations of the lifted board (camera_model.jacobian_stack with its lift), the
    bow's two columns (d pixel / d point . the board's normal, times the basis) after the lens's."""
    U, e_c, W, V, e_v = normal_blocks(g, poses, pts, param, sqrt_w, lift=lift(pts, warp, box),
                                      lift_basis=basis(pts.board, box) if free_warp else None)
    return U.sum(axis=0), e_c.sum(axis=0), W, V, e_v


def lifted_stack(flat: np.ndarray, poses: np.ndarray, pts: StackedPoints, box, p: int) -> np.ndarray:
    """`_normal_equations`' weighted stack at a flat board (no bow yet), from the flat refinement's own
    weighted stack (n, p + 7, 2 m) at the same point (RefineResult.stack): with the bow at 0 the lens,
    pose and residual rows are the flat board's, and the bow's two rows (camera_model.jacobian_stack's
    lift rows: d pixel / d point . the board's normal R e_z, times the basis) follow from the
    translation's rows, which are d pixel / d point themselves (weighted as the rest)."""
    n, m = pts.n_views, pts.per_view
    R, _ = rodrigues_batch(poses[:, :3])
    out = np.empty((n, p + N_WARP + 7, 2 * m))
    out[:, :p] = flat[:, :p]
    out[:, p + N_WARP:] = flat[:, p:]
    along = np.empty((n, 2, m))
    translation = flat[:, p + 3:p + 6].reshape(n, 3, 2, m)
    for i in range(2):
        along[:, i] = (translation[:, 0, i] * R[:, 0, 2, None] + translation[:, 1, i] * R[:, 1, 2, None]
                       + translation[:, 2, i] * R[:, 2, 2, None])
    basis_ = basis(pts.board, box).reshape(n, 1, m, N_WARP)
    for j in range(N_WARP):
        out[:, p + j] = (along * basis_[..., j]).reshape(n, 2 * m)
    return out


def _cost(g, poses, warp, pts, box, sqrt_w, model) -> float:
    r = (project(g, poses, pts, warp, box, model) - pts.image) * sqrt_w[:, None]
    cost = float(np.einsum("ni,ni->", r, r))
    return cost if np.isfinite(cost) else np.inf


def refine_with_warp(g0: np.ndarray, poses0: np.ndarray, warp0: np.ndarray, pts: StackedPoints,
                     param: Parametrisation, box, weights: np.ndarray | None = None, free_warp: bool = True,
                     max_iterations: int = MAX_ITERATIONS, relative_tolerance: float = 1e-10) -> WarpFit:
    """Minimise sum_i w_i ||projected_i - observed_i||^2 over the free lens parameters, the poses and
    (with free_warp) the bow, by Levenberg-Marquardt with a Schur solve (core/solve/refine.py's method).

    Args: as refine.levenberg_marquardt, plus warp0 (2,) metres and box, the board's `extent`.
    """
    sqrt_w = np.sqrt(pts.valid * (1.0 if weights is None else weights))
    c = param.free_values(g0)
    p = len(c)
    x = np.concatenate([c, warp0]) if free_warp else c.copy()
    warp_fixed = np.asarray(warp0, float)

    def unpack(x):
        return param.globals(x[:p]), (x[p:] if free_warp else warp_fixed)

    poses = poses0.copy()
    g, warp = unpack(x)
    cost = _cost(g, poses, warp, pts, box, sqrt_w, param.model)
    lam, iterations, termination = 1e-4, 0, f"iteration limit ({max_iterations}) reached"
    U, e_c, W, V, e_v = _normal_equations(g, poses, warp, pts, param, box, sqrt_w, free_warp)

    def evaluate(dx, dv):
        g_new, warp_new = unpack(x + dx)
        return (x + dx, poses + dv), _cost(g_new, poses + dv, warp_new, pts, box, sqrt_w, param.model)

    for iterations in range(1, max_iterations + 1):
        step = damped_step(U, e_c, W, V, e_v, lam, cost, evaluate, relative_tolerance)
        if step.point is None:
            termination = "converged: no step reduces the cost further"
            break
        decrease = (cost - step.cost) / max(cost, 1e-300)
        (x, poses), cost, lam = step.point, step.cost, step.lam
        g, warp = unpack(x)
        U, e_c, W, V, e_v = _normal_equations(g, poses, warp, pts, param, box, sqrt_w, free_warp)
        if decrease < relative_tolerance:
            termination = f"converged: relative cost decrease below {relative_tolerance:g}"
            break
    g, warp = unpack(x)
    S = schur_complement(U, W, V)
    if free_warp:
        S_inv = np.linalg.inv(S)
        lens_schur = np.linalg.inv(S_inv[:p, :p]) if p else np.zeros((0, 0))
        warp_inverse = S_inv[p:, p:]
    else:
        lens_schur, warp_inverse = S, np.zeros((N_WARP, N_WARP))
    result = RefineResult(g=g, poses=poses, residuals=project(g, poses, pts, warp, box, param.model) - pts.image,
                          iterations=iterations, termination=termination, schur=lens_schur,
                          V=V, W=W[:, :p], history=[cost])
    return WarpFit(result, np.asarray(warp, float), warp_inverse)


def gauss_newton_step(g0: np.ndarray, poses0: np.ndarray, warp0: np.ndarray, pts: StackedPoints,
                      param: Parametrisation, box, weights: np.ndarray | None = None,
                      stack: np.ndarray | None = None) -> WarpFit:
    """One undamped Gauss-Newton step of `refine_with_warp`'s problem (the bow free) from (g0, poses0,
    warp0): from a converged flat fit, the bow that the linearised problem wants, and the lens and poses
    with it. The Schur complement and the bow's block of the inverse are those at the start; the
    residuals are those at the step's end. `stack`: a flat board's refinement's weighted stack at
    (g0, poses0) with these points, parameters and weights (RefineResult.stack; warp0 then 0), whose
    rows the bow's are added to (`lifted_stack`) instead of differentiating every point again."""
    sqrt_w = np.sqrt(pts.valid * (1.0 if weights is None else weights))
    c = param.free_values(g0)
    p = len(c)
    if stack is None:
        U, e_c, W, V, e_v = _normal_equations(g0, poses0, warp0, pts, param, box, sqrt_w, True)
    else:
        U, e_c, W, V, e_v = _blocks(lifted_stack(stack, poses0, pts, box, p))
        U, e_c = U.sum(axis=0), e_c.sum(axis=0)
    V_inv = np.linalg.inv(V)
    Y = W @ V_inv
    S = U - np.einsum("npk,nqk->pq", Y, W)
    dx = np.linalg.solve(S, -e_c + np.einsum("npk,nk->p", Y, e_v))
    dv = -np.einsum("nij,nj->ni", V_inv, e_v + np.einsum("npk,p->nk", W, dx))
    x = np.concatenate([c, warp0]) + dx
    g, warp, poses = param.globals(x[:p]), x[p:], poses0 + dv
    S_inv = np.linalg.inv(S)
    residuals = project(g, poses, pts, warp, box, param.model) - pts.image
    weighted = residuals * sqrt_w[:, None]
    result = RefineResult(g=g, poses=poses, residuals=residuals, iterations=1, termination="one Gauss-Newton step",
                          schur=np.linalg.inv(S_inv[:p, :p]) if p else np.zeros((0, 0)), V=V, W=W[:, :p],
                          history=[float(np.einsum("ni,ni->", weighted, weighted))])
    return WarpFit(result, np.asarray(warp, float), S_inv[p:, p:])
