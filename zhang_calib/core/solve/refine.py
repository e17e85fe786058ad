"""Step 4 of Zhang's method: maximum-likelihood refinement of every parameter (section 3.2, eq. (10)).

Levenberg-Marquardt over the free global parameters (intrinsics and distortion) and a 6-vector pose
(Rodrigues rvec, tvec) per view. The normal equations have the block-arrow structure

    [ U    W_1 ... W_n ] [dc ]     [e_c]
    [ W_1^T V_1        ] [dv1] = - [e_1]
    [ ...        ...   ] [...]     [...]
    [ W_n^T        V_n ] [dvn]     [e_n]

with U p x p (p <= 11) and each V_i 6 x 6, because a pose only touches its own view's points. The
Schur complement S = U - sum W_i V_i^-1 W_i^T eliminates the poses, so one iteration costs O(points)
plus n inversions of 6 x 6 matrices: linear in the number of views. OpenCV's calibrateCamera instead
solves the dense (p + 6n)^2 system, which grows with the cube of n.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..lens.camera_model import GLOBAL_NAMES, N_GLOBAL, StackedPoints, jacobian_stack, project_points, tied
from ..errors import ConvergenceError

MAX_ITERATIONS = 200


@dataclass
class Parametrisation:
    """Which global parameters move, and how: g = g_fixed + columns @ c.

    Attributes:
        g_fixed: (11,) global values, GLOBAL_NAMES order; the fixed ones keep these.
        columns: (11, p) map from the p free parameters c to g. A unit column frees one name; a column
            with ones at fx and fy ties them (fixed aspect, fx = fy).
        names: (p,) a label per free parameter, e.g. "fx" or "fx=fy".
        model: the lens model g's coefficients belong to (core/lens/distortion.py), which says how they
            project (core/lens/camera_model.py); "brown" stands for every polynomial model.
    """

    g_fixed: np.ndarray
    columns: np.ndarray
    names: list[str]
    model: str = "brown"

    @property
    def touched_rows(self) -> np.ndarray:
        """Indices of the global parameters that some free parameter moves."""
        return np.flatnonzero(self.columns.any(axis=1)) if self.columns.size else np.zeros(0, dtype=int)

    @property
    def one_to_one(self) -> bool:
        """True when each free parameter is one global parameter, in GLOBAL_NAMES order (no ties)."""
        rows = self.touched_rows
        return len(rows) == self.columns.shape[1] and np.array_equal(self.columns[rows], np.eye(len(rows)))

    def free_values(self, g: np.ndarray) -> np.ndarray:
        """The c whose g matches `g` on the free directions (least squares on the tied ones)."""
        return np.linalg.lstsq(self.columns, g - self.g_fixed, rcond=None)[0]

    def globals(self, c: np.ndarray) -> np.ndarray:
        return self.g_fixed + self.columns @ c


@dataclass
class RefineResult:
    """What the refinement found.

    Attributes:
        g: (11,) global parameters; poses: (n, 6).
        residuals: (N, 2) projected minus observed, pixels, unweighted.
        iterations, termination: how it ended.
        schur: (p, p) undamped Schur complement at the solution (weighted), for the covariance.
        pose_blocks: (n, 6, 6) V_i and (n, p, 6) W_i at the solution, for the pose covariance.
        (schur, V and W are None from a refinement asked for no covariance.)
        linearised: (pts, param, sqrt_w, each view's blocks of normal_blocks) at the solution, what
            they were formed of and with, for whoever needs those blocks of the same points, parameters
            and weights again (core/trust/view_jackknife.py); None when not at hand.
        stack: the weighted stack (n, p + 7, 2 m) those blocks were formed from (`_weighted_stack`),
            for the board's bow check (core/solve/board_warp.py lifted_stack); None with linearised.
    """

    g: np.ndarray
    poses: np.ndarray
    residuals: np.ndarray
    iterations: int
    termination: str
    schur: np.ndarray
    V: np.ndarray
    W: np.ndarray
    history: list[float] = field(default_factory=list)
    linearised: tuple | None = None
    stack: np.ndarray | None = None


def normal_blocks(g, poses, pts: StackedPoints, param: Parametrisation, sqrt_w, lift=None, lift_basis=None):
    """Each view's blocks of J^T J and J^T r: (U_i (n, p, p), e_c_i (n, p), W_i (n, p, 6), V_i (n, 6, 6),
    e_v_i (n, 6)), with sqrt_w (S,) the square roots of the per-slot weights (0 for padding). One batched
    product of the stacked derivatives and residuals (camera_model.jacobian_stack) with themselves gives
    them all. With a lifted board (lift, lift_basis as jacobian_stack) its w parameters follow the free
    lens parameters in the global block (p counts them)."""
    return _blocks(_weighted_stack(g, poses, pts, param, sqrt_w, lift, lift_basis)[0])


def _weighted_stack(g, poses, pts: StackedPoints, param: Parametrisation, sqrt_w, lift=None, lift_basis=None):
    """(the stack of `normal_blocks`, (n, p + 7, 2 m), weighted; the (S, 2) unweighted residuals)."""
    rows = param.touched_rows
    n, m = pts.n_views, pts.per_view
    stack = jacobian_stack(g, poses, pts, rows, model=param.model, lift=lift, lift_basis=lift_basis)
    stack = stack.reshape(n, stack.shape[1], 2 * m)
    residuals = stack[:, -1].reshape(n, 2, m).transpose(0, 2, 1).reshape(-1, 2)  # a copy: (S, 2)
    if not param.one_to_one:  # tied parameters: their columns sum the derivatives of what they move
        tied = param.columns[rows].T @ stack[:, :len(rows)]
        stack = np.concatenate([tied, stack[:, len(rows):]], axis=1)
    if not np.all(sqrt_w == 1.0):
        stack *= np.tile(sqrt_w.reshape(n, m), (1, 2))[:, None, :]  # the u row then the v row
    return stack, residuals


def _blocks(stack):
    """normal_blocks' blocks from its stack."""
    p = stack.shape[1] - 7
    products = stack @ np.transpose(stack, (0, 2, 1))  # (n, p + 7, p + 7)
    return (products[:, :p, :p], products[:, :p, -1], np.ascontiguousarray(products[:, :p, p:p + 6]),
            np.ascontiguousarray(products[:, p:p + 6, p:p + 6]), np.ascontiguousarray(products[:, p:p + 6, -1]))


def _summed(blocks):
    """normal_blocks' blocks with the global ones summed over the views: (U, e_c, W, V, e_v)."""
    U, e_c, W, V, e_v = blocks
    return U.sum(axis=0), e_c.sum(axis=0), W, V, e_v


def _linearised(g, poses, pts: StackedPoints, param: Parametrisation, sqrt_w):
    """(the weighted cost, the (S, 2) unweighted residuals, the weighted stack the normal equations are
    formed from) at (g, poses): one jacobian_stack gives the residuals with their derivatives. The stack
    is None where the cost is not finite (a point behind the camera)."""
    stack, residuals = _weighted_stack(g, poses, pts, param, sqrt_w)
    weighted = stack[:, -1]
    cost = float(np.einsum("ij,ij->", weighted, weighted))
    return (cost, residuals, stack) if np.isfinite(cost) else (np.inf, residuals, None)


def schur_complement(U, W, V) -> np.ndarray:
    """S = U - sum_i W_i V_i^-1 W_i^T."""
    Y = np.transpose(np.linalg.solve(V, np.transpose(W, (0, 2, 1))), (0, 2, 1))  # W_i V_i^-1
    return U - np.einsum("npk,nqk->pq", Y, W)


def _schur_solve(S_part, e_c, W, V_inv, e_v) -> tuple[np.ndarray, np.ndarray]:
    """(dc, dv) solving the block-arrow normal equations [[U, W^T], [W, V]] (dc, dv) = -(e_c, e_v) through
    the Schur complement, from S_part (U, damped or not) and each pose block's inverse V_inv.

    Raises:
        np.linalg.LinAlgError: a singular Schur complement."""
    Y = W @ V_inv  # (n, p, 6)
    S = S_part - np.einsum("npk,nqk->pq", Y, W)
    dc = np.linalg.solve(S, -e_c + np.einsum("npk,nk->p", Y, e_v))
    dv = -np.einsum("nij,nj->ni", V_inv, e_v + np.einsum("npk,p->nk", W, dc))
    return dc, dv


def predicted_decrease(U, e_c, W, V, e_v) -> float:
    """How much the undamped (Gauss-Newton) step lowers the cost by the normal equations' linear model,
    -e^T H^-1 e (the model's cost at the step is cost + e^T dx, with H dx = -e); inf when H is singular."""
    try:
        dc, dv = _schur_solve(U, e_c, W, np.linalg.inv(V), e_v)
    except np.linalg.LinAlgError:
        return np.inf
    return float(-(e_c @ dc + np.einsum("ni,ni->", e_v, dv)))


@dataclass
class Step:
    """A damped step's answer: the accepted point (None when no damping reduced the cost), its cost, the
    damping for the next iteration, and the step itself (dc (p,), dv (n, 6))."""

    point: object
    cost: float
    lam: float
    dc: np.ndarray | None = None
    dv: np.ndarray | None = None


def damped_step(U, e_c, W, V, e_v, lam: float, cost: float, evaluate, relative_tolerance: float) -> Step:
    """One Levenberg-Marquardt iteration on the block-arrow normal equations (module docstring): the damped
    system solved through its Schur complement, the damping raised tenfold until a step reduces the cost.

    Args:
        U, e_c, W, V, e_v: the normal equations; lam: the damping to start from; cost: the current cost.
        evaluate: evaluate(dc, dv) -> (point, cost) of the step's candidate.
    Returns:
        the Step; its point is None when no step reduces the cost, or only by rounding.
    """
    diag_U = np.maximum(np.diag(U), 1e-30)
    diag_V = np.maximum(np.diagonal(V, axis1=1, axis2=2), 1e-30)
    idx = np.arange(6)
    while lam < 1e16:
        Vd = V.copy()
        Vd[:, idx, idx] += lam * diag_V
        Vd_inv = np.linalg.inv(Vd)
        try:
            dc, dv = _schur_solve(U + lam * np.diag(diag_U), e_c, W, Vd_inv, e_v)
        except np.linalg.LinAlgError:
            lam *= 10
            continue
        point, new_cost = evaluate(dc, dv)
        if new_cost < cost:
            return Step(point, new_cost, max(lam / 10, 1e-12), dc, dv)
        if new_cost - cost <= relative_tolerance * cost:
            break  # flat to rounding: more damping cannot find a better point
        lam *= 10
    return Step(None, cost, lam)


def levenberg_marquardt(
    g0: np.ndarray,
    poses0: np.ndarray,
    pts: StackedPoints,
    param: Parametrisation,
    weights: np.ndarray | None = None,
    max_iterations: int = MAX_ITERATIONS,
    relative_tolerance: float = 1e-10,
    raise_on_limit: bool = True,
    covariance: bool = True,
    damping: float = 1e-4,
    predicted_tolerance: float | None = None,
    start: tuple | None = None,
) -> RefineResult:
    """Minimise sum_i w_i ||projected_i - observed_i||^2 by Levenberg-Marquardt with a Schur solve.

    Args:
        g0: (11,) starting global parameters; the fixed ones are taken from `param.g_fixed`.
        poses0: (n, 6) starting poses.
        pts: the stacked observations.
        param: which global parameters are free.
        weights: (S,) per-slot weights (robust loss, outliers at 0), or None for all ones; padding
            slots always weigh 0.
        covariance: False when only the point found is wanted (a start for another refinement): the
            normal equations are then not formed again at it, and the result's schur, V and W are None.
        damping: the first iteration's damping, a share of the normal equations' diagonal (divided by
            10 after each accepted step, multiplied by 10 after each refused one); a start known to be
            close may take a small one, for nearly Gauss-Newton steps.
        predicted_tolerance: also stop, at an accepted point, when the Gauss-Newton step from it would
            lower the cost by less than this share by the normal equations' own model (-e^T H^-1 e,
            `predicted_decrease`, formed once the measured decrease is below 10 times the square root
            of this share): the point is then final without measuring one more candidate. None: stop
            on the measured decrease alone.
        start: (the weighted cost, the (S, 2) unweighted residuals, each view's blocks of
            normal_blocks) at (g0, poses0), of these points, parameters and weights, known already (a
            refinement's `linearised` of the same views): used instead of measuring them again.
    Returns:
        a RefineResult.
    Raises:
        ConvergenceError: when no step reduces a finite cost, or the iteration limit is reached far
            from a minimum.
    """
    sqrt_w = np.sqrt(pts.valid * (1.0 if weights is None else weights))
    c = param.free_values(g0)
    g = param.globals(c)
    poses = poses0.copy()
    # Each point is measured with its derivatives (`_linearised`): the candidate of a step is mostly
    # accepted, and its normal equations are then formed from what measured its cost.
    if start is None:
        cost, residuals, stack = _linearised(g, poses, pts, param, sqrt_w)
        blocks = _blocks(stack) if np.isfinite(cost) else None
    else:
        (cost, residuals, blocks), stack = start, None
    if not np.isfinite(cost):
        raise ConvergenceError(
            "the starting estimate puts the board behind the camera or at infinity; check the "
            "point order of the board and the image points"
        )
    lam = damping
    history = [cost]
    termination = f"iteration limit ({max_iterations}) reached"
    iterations = 0
    last_decrease = np.inf
    U, e_c, W, V, e_v = _summed(blocks)

    def evaluate(dc, dv):
        cost, residuals, stack = _linearised(param.globals(c + dc), poses + dv, pts, param, sqrt_w)
        return (c + dc, poses + dv, residuals, stack), cost

    for iterations in range(1, max_iterations + 1):
        step = damped_step(U, e_c, W, V, e_v, lam, cost, evaluate, relative_tolerance)
        lam, accepted = step.lam, step.point is not None
        if accepted:
            last_decrease = (cost - step.cost) / max(cost, 1e-300)
            (c, poses, residuals, stack), cost = step.point, step.cost
            g = param.globals(c)
        history.append(cost)
        if not accepted:
            termination = "converged: no step reduces the cost further"
            break
        moved = np.concatenate([step.dc, step.dv.reshape(-1)])
        scale = np.concatenate([c, poses.reshape(-1)])
        done = None
        if last_decrease < relative_tolerance:
            done = f"converged: relative cost decrease below {relative_tolerance:g}"
        elif np.linalg.norm(moved) <= 1e-14 * (np.linalg.norm(scale) + 1e-14):
            done = "converged: step below 1e-14 of the parameters"
        if covariance or not (done or iterations == max_iterations):  # the normal equations at the point
            blocks = _blocks(stack)
            U, e_c, W, V, e_v = _summed(blocks)
            # Checked only once the measured decrease is below 10 sqrt(tolerance): near the solution
            # the next gain is about the square of the last one times a few hundredths (150 x 140:
            # 2.7e-5, then 2.2e-11; a split-half's 4.6e-4, then 9e-9), so before that it is not
            # below the tolerance.
            if (predicted_tolerance is not None and not done and last_decrease < 10 * np.sqrt(predicted_tolerance)
                    and predicted_decrease(U, e_c, W, V, e_v) < predicted_tolerance * cost):
                done = f"converged: the next step would lower the cost by less than {predicted_tolerance:g}"
        else:
            U = W = V = blocks = None
        if done:
            termination = done
            break
    else:
        if raise_on_limit and last_decrease > 1e-6:
            raise ConvergenceError(
                f"the refinement did not converge in {max_iterations} iterations (the cost was still "
                f"falling by {last_decrease:.1e} per step); the starting estimate is poor: check the "
                "board settings (square size, counts) and drop bad photos"
            )
    if iterations == 1 and not history[-1] < history[0] and not np.isfinite(history[0]):
        raise ConvergenceError("the refinement could not reduce the reprojection error at all")
    projected = g
    g = tied(g, param.model)  # an anamorphic model's fx slot follows fy / squeeze
    return RefineResult(
        g=g,
        poses=poses,
        # the last point's, as its cost was measured (again only where tying moved g)
        residuals=residuals if g is projected else project_points(g, poses, pts, param.model) - pts.image,
        iterations=iterations,
        termination=termination,
        schur=schur_complement(U, W, V) if U is not None else None,
        V=V,
        W=W,
        history=history,
        # the blocks at the solution (U is None where they were not formed there), unless tying moved g
        linearised=(pts, param, sqrt_w, blocks) if U is not None and g is projected else None,
        stack=stack if U is not None and g is projected and stack is not None else None,
    )


def make_parametrisation(
    g0: np.ndarray,
    free_names: list[str],
    tie_aspect: bool,
    model: str = "brown",
) -> Parametrisation:
    """Build the map for the free names (GLOBAL_NAMES) of `model`; with tie_aspect, fx and fy move as one."""
    columns = []
    names = []
    for name in free_names:
        if tie_aspect and name == "fy":
            continue
        column = np.zeros(N_GLOBAL)
        column[GLOBAL_NAMES.index(name)] = 1.0
        if tie_aspect and name == "fx":
            column[GLOBAL_NAMES.index("fy")] = 1.0
            name = "fx=fy"
        columns.append(column)
        names.append(name)
    columns = np.array(columns).T if columns else np.zeros((N_GLOBAL, 0))
    touched = columns.any(axis=1) if columns.size else np.zeros(N_GLOBAL, dtype=bool)
    g_fixed = np.where(touched, 0.0, g0)
    return Parametrisation(g_fixed=g_fixed, columns=columns, names=names, model=model)
