"""A rig calibrated as one: every camera alone first, then all of them together by maximum likelihood.

1. **Each camera alone** (`calibrate`, any model, `auto` and the fisheye included). Its wrong corners
   stay dropped; its lens model and what it holds fixed stay as they were chosen.
2. **The seed.** At an instant seen by cameras a and b, T_b_a = T_b_board T_a_board^-1. Each camera's
   pose relative to the reference camera is chained from it through the cameras it shares instants
   with (the pair that shares most instants first), and is the mean over those instants after the
   ones that disagree with the rest are set aside. An instant whose cameras then disagree about where
   the board was (a symmetric board labelled turned by 180 degrees in one of them, or views that are
   not of one moment) is split into one instant per camera, with a warning: its views still refine
   their own lenses, but they no longer tie the cameras together.
3. **The joint refinement.** Levenberg-Marquardt over every camera's free intrinsics and distortion,
   each camera's pose relative to the reference (6 each, none for the reference), and one board pose
   per instant (6 each). A camera's point at instant i projects through

       x_cam = R_c (R_i X + t_i) + t_c,   pixel = lens_c(x_cam)   (core/lens/camera_model.py)

   so a board pose only touches its own instant's points. The normal equations have the block-arrow
   shape of the single camera's (core/solve/refine.py) with the cameras' parameters as the global block
   and the instants as the local ones; the Schur complement eliminates the board poses, so one
   iteration costs O(points) plus one 6 x 6 inversion per instant: linear in the instants.
4. **Wrong corners, judged in the joint solve** (core/trust/outliers.py, as one camera's outlier pass in
   stages.py): with the board pose shared by the cameras of an instant, a wrong corner can no longer
   pull its own view's pose along, so it stands out more than in its camera's solve alone (most of all
   in a view of few corners). With rejection asked (`--robust`, `--outlier-sigma`) every camera's wrong
   corners are dropped and the rig refitted until none is left; without, they are named in a warning.
5. **Uncertainty.** sigma^2 (J^T J)^-1 as for one camera (core/trust/uncertainty.py), with sigma^2
   from the joint residuals: each camera's intrinsics, each relative pose, each instant.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from ..errors import CalibrationError, ConvergenceError, DegenerateGeometryError, InputError, NotEnoughDataError
from ..lens.camera_model import GLOBAL_NAMES, StackedPoints, global_vector, project_camera_points, split_global, tied
from ..lens.distortion import ANAMORPHIC, as_dict, family, full_vector
from ..lens.undistort import rays_from_pixels
from ..options import DEFAULT_OUTLIER_SIGMA, CalibrationOptions
from ..rig.pairing import DEFAULT_MAX_OFFSET_MS, DEFAULT_RULE, pair_views
from ..rig.record import Instant, Rig, RigCamera, pose_matrix, pose_vectors
from ..rotation import cross_matrices, rodrigues_batch
from ..trust import advice, outliers, quality
from ..trust.model_choice import candidate_options
from ..types import Calibration, Observations, ViewResult
from .calibrate import calibrate
from .refine import MAX_ITERATIONS, Parametrisation, damped_step, make_parametrisation, schur_complement
from .stages import OUTLIER_ROUNDS, check_enough_inliers, points_by_view, prepare, views_phrase

Progress = Callable[[str, float], None]

#: An instant's cameras disagree when their estimates of the board's pose differ by more than
#: DISAGREE_SIGMAS of the estimates' own standard deviations (each view's pose std) and by more than
#: DISAGREE_DEG degrees of rotation or DISAGREE_SHARE of the board's distance.
DISAGREE_SIGMAS = 6.0
DISAGREE_DEG = 1.0
DISAGREE_SHARE = 0.02
#: Below this reciprocal condition number of the scaled Schur complement a parameter combination is not
#: determined (core/trust/uncertainty.py uses the same).
SINGULAR = 1e-13
WEAK = 1e-8
#: Fewer shared instants than this between a camera and the one it is chained to is said out loud.
FEW_SHARED = 3

_EX = cross_matrices(np.array([[1.0, 0.0, 0.0]]))[0]
_EY = cross_matrices(np.array([[0.0, 1.0, 0.0]]))[0]


@dataclass
class Member:
    """One camera in the joint problem.

    Attributes:
        name: the camera's name; obs: its observations; single: its calibration alone.
        param: its free intrinsics and distortion (refine.Parametrisation); model: its lens model.
        pts: its rig views' points, padded (camera_model.StackedPoints), in `views` order.
        views: indices into single.views of the views in the rig; instant: (n,) their instants.
        sqrt_w: (S,) per-slot weight: 0 for padding and for the points its own solve dropped.
        offset: where its parameters start in the global vector; q: how many (p + 6, or p for the reference).
        dropped, suspects: (S,) the points the joint solve's outlier pass dropped (rejection asked) or only
            named (not asked) as wrong corners (step 4).
    """

    name: str
    obs: Observations
    single: Calibration
    param: Parametrisation
    model: str
    pts: StackedPoints
    views: list[int]
    instant: np.ndarray
    sqrt_w: np.ndarray
    offset: int = 0
    q: int = 0
    dropped: np.ndarray | None = None
    suspects: np.ndarray | None = None

    @property
    def p(self) -> int:
        return self.param.columns.shape[1]


# ---- poses ---------------------------------------------------------------------------------------

def _view_pose(view: ViewResult) -> np.ndarray:
    return pose_matrix(view.rvec, view.tvec)


def _rotation_deg(A: np.ndarray, B: np.ndarray) -> float:
    """The angle between two rotations' (4, 4) or (3, 3) matrices, degrees."""
    R = A[:3, :3] @ B[:3, :3].T
    return float(np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1.0, 1.0))))


def _mean_pose(Ts: list[np.ndarray]) -> np.ndarray:
    """The chordal mean of rigid transforms: the rotation nearest the mean matrix, the mean translation."""
    M = np.mean([T[:3, :3] for T in Ts], axis=0)
    U, _, Vt = np.linalg.svd(M)
    R = U @ np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))]) @ Vt
    out = np.eye(4)
    out[:3, :3] = R
    out[:3, 3] = np.mean([T[:3, 3] for T in Ts], axis=0)
    return out


@dataclass
class Estimate:
    """A pose estimate (4, 4) and its standard deviations: of its rotation (degrees), of its translation."""

    T: np.ndarray
    rot_deg: float
    move: float


def _view_estimate(view: ViewResult) -> Estimate:
    std = view.pose_std if view.pose_std is not None else np.zeros(6)
    return Estimate(_view_pose(view), float(np.degrees(np.linalg.norm(std[:3]))), float(np.linalg.norm(std[3:])))


def _disagree(a: Estimate, b: Estimate, distance: float) -> bool:
    """Two estimates of one pose that cannot both be right (module constants)."""
    rot, move = _rotation_deg(a.T, b.T), float(np.linalg.norm(a.T[:3, 3] - b.T[:3, 3]))
    return ((rot > DISAGREE_DEG and rot > DISAGREE_SIGMAS * np.hypot(a.rot_deg, b.rot_deg))
            or (move > DISAGREE_SHARE * distance and move > DISAGREE_SIGMAS * np.hypot(a.move, b.move)))


def _agreeing(estimates: list[Estimate], distance: float) -> np.ndarray:
    """(n,) True for the estimates that agree with the one most others agree with; two that disagree
    are both False (no one can tell which is wrong)."""
    n = len(estimates)
    friends = np.array([[not _disagree(a, b, distance) for b in estimates] for a in estimates])
    if n == 2:
        return np.full(2, bool(friends[0, 1]))
    best = int(np.argmax(friends.sum(axis=1)))
    return friends[best]


def _relative(a: Estimate, b: Estimate) -> Estimate:
    """T_b_a = T_b_x T_a_x^-1 from two views of one thing x, its std from theirs."""
    return Estimate(b.T @ np.linalg.inv(a.T), float(np.hypot(a.rot_deg, b.rot_deg)), float(np.hypot(a.move, b.move)))


def _board_distance(single: list[Calibration]) -> float:
    """The median distance from a camera to the board, in the board's units."""
    return float(np.median([np.linalg.norm(v.tvec) for cal in single for v in cal.views]))


def _chain(names: list[str], poses: list[dict[str, np.ndarray]], distance: float, warnings: list[str]) -> list[np.ndarray]:
    """T_cam_ref (4, 4) of every camera, chained from the reference through shared instants.

    Args:
        poses: per camera, {instant name: its view's T_cam_board (an Estimate)}.
    Raises:
        InputError: a camera that shares no instant with the reference, directly or through others.
    """
    n = len(names)
    shared = [[sorted(set(poses[a]) & set(poses[b])) for b in range(n)] for a in range(n)]
    T = [None] * n
    T[0] = np.eye(4)
    while any(t is None for t in T):
        links = [(len(shared[a][b]), a, b) for a in range(n) if T[a] is not None
                 for b in range(n) if T[b] is None and shared[a][b]]
        if not links:
            lost = [names[b] for b in range(n) if T[b] is None]
            raise InputError(
                f"camera{'s' if len(lost) > 1 else ''} {', '.join(lost)} share{'' if len(lost) > 1 else 's'} no instant "
                f"with {names[0]}, directly or through the other cameras, so nothing ties {'them' if len(lost) > 1 else 'it'} "
                "to the rig; check that the views pair up (the pairing rule, --pair, and the file names) and that "
                "the board was in both views at some instants")
        count, a, b = max(links)
        estimates = [_relative(poses[a][i], poses[b][i]) for i in shared[a][b]]  # T_b_a
        keep = _agreeing(estimates, distance) if len(estimates) > 2 else np.ones(len(estimates), bool)
        T[b] = _mean_pose([e.T for e, k in zip(estimates, keep) if k] or [e.T for e in estimates]) @ T[a]
        if count < FEW_SHARED:
            warnings.append(f"cameras {names[a]} and {names[b]} saw the board together at only {count} instant(s); "
                            f"{names[b]}'s place in the rig rests on {'it' if count == 1 else 'them'}: shoot more "
                            "views with the board in both")
    return T


def _instant_poses(names, poses, T_cam_ref, instants: list[tuple[str, dict[str, str]]], distance: float,
                   warnings: list[str]):
    """One (4, 4) T_ref_board per instant, the instants whose cameras disagree split one per camera.

    Returns:
        [(instant name, {camera: view name}, T_ref_board)].
    """
    out = []
    split = []
    for name, views in instants:
        cams = [names.index(c) for c in views]
        estimates = [Estimate(np.linalg.inv(T_cam_ref[c]) @ poses[c][name].T, poses[c][name].rot_deg,
                              poses[c][name].move) for c in cams]
        if len(cams) > 1 and not _agreeing(estimates, distance).all():
            worst = max(_rotation_deg(a.T, b.T) for a in estimates for b in estimates)
            split.append(f"{name} ({worst:.1f} deg)")
            for c, estimate in zip(cams, estimates):
                out.append((f"{name}/{names[c]}", {names[c]: views[names[c]]}, estimate.T))
            continue
        out.append((name, dict(views), estimates[0].T if len(estimates) == 1 else _mean_pose([e.T for e in estimates])))
    if split:
        warnings.append(
            f"at {len(split)} instant(s) the cameras disagree about where the board was: {', '.join(split[:5])}"
            f"{' ...' if len(split) > 5 else ''}; each of their views was kept for its own camera's lens but not "
            "to tie the cameras together. A board that looks the same turned by 180 degrees (see the detection "
            "warning), or views that are not of one moment, do this")
    return out


# ---- the joint problem ---------------------------------------------------------------------------

def _member(name: str, obs: Observations, single: Calibration, options: CalibrationOptions) -> Member:
    opts = candidate_options(options, single.model)
    problem = prepare(obs, opts)
    g = global_vector(np.asarray(single.K, float), full_vector(single.model, single.distortion))
    param = make_parametrisation(g, problem.free_names, tie_aspect=opts.fix_aspect, model=single.model)
    return Member(name, obs, single, param, single.model, problem.pts, [], np.zeros(0, int), np.zeros(0))


def _stack_views(member: Member, view_index: dict[str, int], instant_of: dict[str, int]) -> None:
    """The member's points of its rig views, padded, their instants, and their weights."""
    board = member.obs.board.object_points
    views = [view_index[name] for name in instant_of]
    by_name = {v.name: v for v in member.obs.views}
    results = [member.single.views[i] for i in views]
    member.pts = StackedPoints.from_views([board[by_name[r.name].point_ids] for r in results],
                                          [by_name[r.name].image_points for r in results])
    member.views = views
    member.instant = np.array([instant_of[r.name] for r in results], dtype=int)
    w = np.zeros((member.pts.n_views, member.pts.per_view))
    for k, r in enumerate(results):
        w[k, :len(r.inlier)] = r.inlier
    member.sqrt_w = (w.reshape(-1) * member.pts.valid).astype(float)


def _camera_points(member: Member, rig_pose: np.ndarray | None, inst: np.ndarray):
    """The member's points in its camera frame (S, 3), and what their derivatives need."""
    pts = member.pts
    n, m = pts.n_views, pts.per_view
    poses = inst[member.instant]
    R_i, M_i = rodrigues_batch(poses[:, :3])
    X = pts.board[:, 0].reshape(n, m)
    Y = pts.board[:, 1].reshape(n, m)
    ref = np.stack([R_i[:, k, 0, None] * X + R_i[:, k, 1, None] * Y + poses[:, 3 + k, None] for k in range(3)], -1)
    if rig_pose is None:
        R_c, M_c = np.eye(3), np.eye(3)
        cam = ref
    else:
        R, M = rodrigues_batch(rig_pose[None, :3])
        R_c, M_c = R[0], M[0]
        cam = ref @ R_c.T + rig_pose[3:]
    return cam.reshape(-1, 3), ref.reshape(-1, 3), X.reshape(-1), Y.reshape(-1), R_i, M_i, R_c, M_c


def _residuals(member: Member, g: np.ndarray, rig_pose, inst) -> np.ndarray:
    cam = _camera_points(member, rig_pose, inst)[0]
    uv = project_camera_points(g, cam, member.model)[0]
    return uv - member.pts.image


def _terms(member: Member, g: np.ndarray, rig_pose, inst):
    """Weighted residuals (n, 2m) and Jacobians: global (n, 2m, q) and instant pose (n, 2m, 6), per view."""
    cam, ref, X, Y, R_i, M_i, R_c, M_c = _camera_points(member, rig_pose, inst)
    uv, d_g, d_point = project_camera_points(g, cam, member.model)
    w = member.sqrt_w[:, None]
    r = (uv - member.pts.image) * w
    rows = member.param.touched_rows
    J_c = (d_g[:, :, rows] @ member.param.columns[rows]) * w[:, :, None]  # (S, 2, p)
    D = d_point * w[:, :, None]
    DR = D @ R_c  # d pixel / d (the point in the reference frame)
    view = np.repeat(np.arange(member.pts.n_views), member.pts.per_view)
    Ax = -(R_i @ _EX @ M_i)[view]
    Ay = -(R_i @ _EY @ M_i)[view]
    J_inst = np.concatenate([X[:, None, None] * (DR @ Ax) + Y[:, None, None] * (DR @ Ay), DR], axis=2)
    parts = [J_c]
    if rig_pose is not None:
        parts += [-np.cross(DR, ref[:, None, :]) @ M_c, D]
    J_g = np.concatenate(parts, axis=2)
    n, m = member.pts.n_views, member.pts.per_view
    # (S, 2, k) -> (n, 2m, k), the u rows then the v rows of each view's slots
    def per_view(J):
        return np.transpose(J.reshape(n, m, 2, -1), (0, 2, 1, 3)).reshape(n, 2 * m, -1)
    return np.transpose(r.reshape(n, m, 2), (0, 2, 1)).reshape(n, 2 * m), per_view(J_g), per_view(J_inst)


@dataclass
class State:
    """c: per camera its free parameters; rig: (C, 6) T_cam_ref (row 0 unused); inst: (n, 6) T_ref_board."""

    c: list[np.ndarray]
    rig: np.ndarray
    inst: np.ndarray

    def g(self, members: list[Member], k: int) -> np.ndarray:
        return members[k].param.globals(self.c[k])

    def rig_pose(self, k: int):
        return None if k == 0 else self.rig[k]

    def step(self, members, dG: np.ndarray, dv: np.ndarray) -> "State":
        c = [ck + dG[m.offset:m.offset + m.p] for ck, m in zip(self.c, members)]
        rig = self.rig.copy()
        for k, m in enumerate(members[1:], start=1):
            rig[k] += dG[m.offset + m.p:m.offset + m.q]
        return State(c, rig, self.inst + dv)


def _cost(members, state: State) -> float:
    total = 0.0
    for k, m in enumerate(members):
        r = _residuals(m, state.g(members, k), state.rig_pose(k), state.inst) * m.sqrt_w[:, None]
        total += float(np.einsum("ni,ni->", r, r))
    return total if np.isfinite(total) else np.inf


def _normal_equations(members, state: State, n_inst: int):
    P = sum(m.q for m in members)
    U = np.zeros((P, P))
    e_G = np.zeros(P)
    W = np.zeros((n_inst, P, 6))
    V = np.zeros((n_inst, 6, 6))
    e_v = np.zeros((n_inst, 6))
    for k, m in enumerate(members):
        r, A, B = _terms(m, state.g(members, k), state.rig_pose(k), state.inst)
        At = np.transpose(A, (0, 2, 1))
        sl = slice(m.offset, m.offset + m.q)
        U[sl, sl] += (At @ A).sum(axis=0)
        e_G[sl] += np.einsum("nqk,nk->q", At, r)
        W[m.instant, sl] += At @ B  # one view per camera and instant: no index repeats
        V[m.instant] += np.transpose(B, (0, 2, 1)) @ B
        e_v[m.instant] += np.einsum("nkj,nk->nj", B, r)
    return U, e_G, W, V, e_v


def refine_jointly(members: list[Member], state: State, n_inst: int, max_iterations: int = MAX_ITERATIONS,
                   relative_tolerance: float = 1e-10):
    """Levenberg-Marquardt with the board poses eliminated (module docstring, step 3).

    Returns:
        (state, iterations, termination, (U, W, V) at the solution).
    Raises:
        ConvergenceError: no finite start, or the limit reached far from a minimum.
    """
    cost = _cost(members, state)
    if not np.isfinite(cost):
        raise ConvergenceError("the rig's starting estimate puts the board behind a camera; the cameras' single "
                               "calibrations disagree about the instants: check the pairing of the views")
    lam = 1e-4
    termination = f"iteration limit ({max_iterations}) reached"
    last_decrease = np.inf
    iterations = 0
    U, e_G, W, V, e_v = _normal_equations(members, state, n_inst)

    def evaluate(dG, dv):
        candidate = state.step(members, dG, dv)
        return candidate, _cost(members, candidate)

    for iterations in range(1, max_iterations + 1):
        step = damped_step(U, e_G, W, V, e_v, lam, cost, evaluate, relative_tolerance)
        lam, accepted = step.lam, step.point is not None
        if accepted:
            last_decrease = (cost - step.cost) / max(cost, 1e-300)
            state, cost = step.point, step.cost
        if not accepted:
            termination = "converged: no step reduces the cost further"
            break
        U, e_G, W, V, e_v = _normal_equations(members, state, n_inst)
        if last_decrease < relative_tolerance:
            termination = f"converged: relative cost decrease below {relative_tolerance:g}"
            break
    else:
        if last_decrease > 1e-6:
            raise ConvergenceError(f"the rig's joint refinement did not converge in {max_iterations} iterations; "
                                   "the cameras' single calibrations may disagree: check the pairing of the views")
    return state, iterations, termination, (U, W, V)


# ---- wrong corners --------------------------------------------------------------------------------

def _stacked_views(member: Member) -> list[ViewResult]:
    """The member's views in the order of its stacked points."""
    return [member.single.views[i] for i in member.views]


def _slot_names(member: Member, mask: np.ndarray) -> dict[str, list[int]]:
    """{view name: [point ids]} of the member's slots set in `mask`."""
    return points_by_view(member.pts, _stacked_views(member), mask)


def outlier_pass(members: list[Member], options: list[CalibrationOptions], refined, n_inst: int):
    """Step 4 (module docstring): every camera's wrong corners judged on the joint residuals; dropped and
    the rig refitted until none is left where rejection is asked, only marked where it is not.

    Args:
        refined: refine_jointly's answer. Returns: refine_jointly's answer after the pass.
    Raises:
        NotEnoughDataError: rejection left a view with too few points.
    """
    for m in members:
        m.dropped = np.zeros(len(m.sqrt_w), bool)
        m.suspects = np.zeros(len(m.sqrt_w), bool)
    for _ in range(OUTLIER_ROUNDS):
        state, found = refined[0], False
        for k, (m, opts) in enumerate(zip(members, options)):
            threshold = opts.rejection_sigma
            residuals = _residuals(m, state.g(members, k), state.rig_pose(k), state.inst)
            gross, _, _ = outliers.classify(m.pts, residuals, m.sqrt_w > 0, threshold or DEFAULT_OUTLIER_SIGMA)
            if not threshold:
                m.suspects = gross
                continue
            if gross.any():
                m.sqrt_w = np.where(gross, 0.0, m.sqrt_w)
                m.dropped |= gross
                try:
                    check_enough_inliers(m.pts, m.sqrt_w > 0, _stacked_views(m),
                                         "outlier rejection in the rig's joint solve")
                except NotEnoughDataError as error:
                    raise NotEnoughDataError(f"camera {m.name}: {error}") from None
                found = True
        if not found:
            break
        refined = refine_jointly(members, state, n_inst)
    return refined


def _outlier_findings(m: Member, threshold: float | None) -> tuple[dict, list[str]]:
    """The camera's quality `outliers` with the joint solve's findings added, and the sentences that say
    what the joint solve found that the camera's solve alone had not."""
    found = dict((m.single.quality or {}).get("outliers") or {})
    by_view = {name: list(ids) for name, ids in (found.get("by_view") or {}).items()}
    sigmas = threshold or DEFAULT_OUTLIER_SIGMA
    sentences = []
    dropped = _slot_names(m, m.dropped)
    if dropped:
        for name, ids in dropped.items():
            by_view.setdefault(name, []).extend(ids)
        count = sum(len(ids) for ids in dropped.values())
        sentences.append(f"{count} point(s) unlike their neighbours and beyond {sigmas:g} sigma in the rig's joint "
                         f"solve were dropped as wrong corners: {views_phrase(dropped)}")
    alone = (found.get("suspected") or {})
    suspected = _slot_names(m, m.suspects)
    new = {name: [i for i in ids if i not in alone.get(name, [])] for name, ids in suspected.items()}
    new = {name: ids for name, ids in new.items() if ids}
    if new:
        count = sum(len(ids) for ids in new.values())
        sentences.append(f"{count} point(s) look like wrong corners in the rig's joint solve (beyond {sigmas:g} sigma "
                         f"and unlike their neighbours): {views_phrase(new)}; calibrate with --robust to drop them")
    found.update(dropped=sum(len(ids) for ids in by_view.values()), by_view=by_view, suspected=suspected,
                 threshold_sigma=float(sigmas))
    return found, sentences


# ---- uncertainty ---------------------------------------------------------------------------------

def _labels(members: list[Member]) -> list[str]:
    out = []
    for k, m in enumerate(members):
        out += [f"{m.name} {n}" for n in m.param.names]
        if k:
            out += [f"{m.name}'s {n}" for n in ("rotation x", "rotation y", "rotation z", "x", "y", "z")]
    return out


def _covariance(members, U, W, V, sigma2: float, warnings: list[str]):
    """The covariances at the solution, sigma^2 (J^T J)^-1 by blocks (core/trust/uncertainty.py):
    (of the global vector (P, P), between it and each instant's pose (n, P, 6), of each instant's pose
    (n, 6, 6)).

    Raises:
        DegenerateGeometryError: a parameter combination the views do not determine.
    """
    S = schur_complement(U, W, V)
    d = np.sqrt(np.maximum(np.diag(S), 1e-300))
    eigenvalues, eigenvectors = np.linalg.eigh(S / np.outer(d, d))
    rcond = eigenvalues[0] / eigenvalues[-1]
    labels = _labels(members)
    weights = np.abs(eigenvectors[:, 0])
    weakest = " and ".join(labels[i] for i in np.argsort(weights)[::-1][:2] if weights[i] > 0.3 * weights.max())
    if rcond < SINGULAR:
        raise DegenerateGeometryError(f"the rig's views do not determine {weakest}; tilt the board more between "
                                      "instants, and show it to the cameras together at varied angles")
    if rcond < WEAK:
        warnings.append(f"weak geometry in the rig: {weakest} is poorly determined (condition {1 / rcond:.1e})")
    S_inv = np.linalg.inv(S)
    V_inv = np.linalg.inv(V)
    Z = np.einsum("nij,npj->nip", V_inv, W)  # V^-1 W^T, (n, 6, P)
    cross = -np.einsum("pq,niq->npi", S_inv, Z)  # -S^-1 W V^-1
    cov_inst = V_inv + np.einsum("nip,pq,njq->nij", Z, S_inv, Z)
    return sigma2 * S_inv, sigma2 * cross, sigma2 * cov_inst


def _compose_vector(rig: np.ndarray, inst: np.ndarray) -> np.ndarray:
    rvec, tvec = pose_vectors(pose_matrix(rig[:3], rig[3:]) @ pose_matrix(inst[:3], inst[3:]))
    return np.concatenate([rvec, tvec])


def _composed_std(rig: np.ndarray, inst: np.ndarray, cov12: np.ndarray) -> np.ndarray:
    """(6,) std of T_cam_board = T_cam_ref T_ref_board from the (12, 12) covariance of (rig, instant)."""
    x = np.concatenate([rig, inst])
    J = np.empty((6, 12))
    for j in range(12):
        h = 1e-7 * max(1.0, abs(x[j]))
        up, down = x.copy(), x.copy()
        up[j] += h
        down[j] -= h
        J[:, j] = (_compose_vector(up[:6], up[6:]) - _compose_vector(down[:6], down[6:])) / (2 * h)
    return np.sqrt(np.maximum(np.diag(J @ cov12 @ J.T), 0.0))


# ---- the answer ----------------------------------------------------------------------------------

def epipolar_errors(rig: Rig) -> list[dict]:
    """Per pair of cameras with shared instants: the RMS distance of each corner's ray from the epipolar
    plane of its partner's, as an angle times the camera's focal length (pixels; near the image centre
    of a pinhole this is the distance from the epipolar line in the undistorted image). Both directions
    count; inlier corners seen by both cameras at an instant only."""
    rows = []
    cams = rig.cameras
    for a in range(len(cams)):
        for b in range(a + 1, len(cams)):
            A, B = cams[a], cams[b]
            T_ba = pose_matrix(B.rvec, B.tvec) @ np.linalg.inv(pose_matrix(A.rvec, A.tvec))
            if np.linalg.norm(T_ba[:3, 3]) < 1e-12:
                continue
            errors, instants = [], 0
            views_a = {v.name: v for v in A.calibration.views}
            views_b = {v.name: v for v in B.calibration.views}
            obs_a = _view_points(A.calibration)
            obs_b = _view_points(B.calibration)
            for instant in rig.instants:
                if A.name not in instant.views or B.name not in instant.views:
                    continue
                va, vb = views_a[instant.views[A.name]], views_b[instant.views[B.name]]
                pa, pb = obs_a[va.name], obs_b[vb.name]
                common = sorted(set(pa) & set(pb))
                if not common:
                    continue
                instants += 1
                ua = np.array([pa[i] for i in common])
                ub = np.array([pb[i] for i in common])
                ra, ok_a = _rays(A.calibration, ua)
                rb, ok_b = _rays(B.calibration, ub)
                ok = ok_a & ok_b
                ra, rb = ra[ok], rb[ok]
                R, t = T_ba[:3, :3], T_ba[:3, 3]
                normal_b = np.cross(t, ra @ R.T)  # the epipolar plane of a's ray, in b's frame
                normal_a = np.cross(-R.T @ t, rb @ R)  # and of b's ray, in a's frame
                errors += list(_plane_angle(normal_b, rb) * _focal(B.calibration))
                errors += list(_plane_angle(normal_a, ra) * _focal(A.calibration))
            if errors:
                rows.append({"cameras": [A.name, B.name], "rms_px": float(np.sqrt(np.mean(np.square(errors)))),
                             "instants": instants, "points": len(errors) // 2})
    return rows


def _view_points(cal: Calibration) -> dict[str, dict[int, np.ndarray]]:
    """{view name: {point id: observed pixel}} of the inlier points (observed = projected + residual)."""
    from ..lens.projection import project

    full = full_vector(cal.model, cal.distortion)
    out = {}
    for view in cal.views:
        projected = project(np.asarray(cal.K, float), full, view.rvec, view.tvec,
                            cal.board.object_points[view.point_ids], model=cal.model)
        observed = projected + view.residuals
        out[view.name] = {int(i): observed[k] for k, i in enumerate(view.point_ids) if view.inlier[k]}
    return out


def _rays(cal: Calibration, uv: np.ndarray):
    return rays_from_pixels(np.asarray(cal.K, float), full_vector(cal.model, cal.distortion), uv, cal.model)


def _plane_angle(normals: np.ndarray, rays: np.ndarray) -> np.ndarray:
    n = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    r = rays / np.linalg.norm(rays, axis=1, keepdims=True)
    return np.arcsin(np.clip(np.abs(np.einsum("ij,ij->i", n, r)), 0.0, 1.0))


def _focal(cal: Calibration) -> float:
    return 0.5 * (cal.fx + cal.fy)


def _check_cameras(cameras: list[tuple[str, Observations]]) -> None:
    if len(cameras) < 2:
        raise InputError(f"a rig needs two cameras or more, not {len(cameras)}; calibrate one camera with `calibrate`")
    names = [name for name, _ in cameras]
    for name in names:
        if not isinstance(name, str) or not name.strip():
            raise InputError(f"a rig camera's name must be text, not {name!r}")
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise InputError(f"two cameras are called {twice[0]!r}; give each its own name (--names)")
    board = cameras[0][1].board.object_points
    for name, obs in cameras[1:]:
        other = obs.board.object_points
        if other.shape != board.shape or not np.allclose(other, board, rtol=0, atol=1e-9):
            raise InputError(f"camera {name} saw another board than {cameras[0][0]} ({len(other)} points, not "
                             f"{len(board)}, or other lengths); a rig is calibrated with one board, seen by every camera")


def calibrate_rig(cameras: list[tuple[str, Observations]], options: CalibrationOptions | list[CalibrationOptions] | None = None,
                  rule: str = DEFAULT_RULE, max_offset_ms: float = DEFAULT_MAX_OFFSET_MS,
                  progress: Progress | None = None, singles: list[Calibration] | None = None) -> Rig:
    """Calibrate cameras fixed to each other (module docstring).

    Args:
        cameras: [(name, observations)], the reference camera first; every camera sees the same board.
        options: one CalibrationOptions for every camera, or one per camera (their models may differ).
        rule, max_offset_ms: how views pair into instants (core/rig/pairing.py).
        progress: called as progress(stage, fraction in 0..1).
        singles: the cameras' calibrations alone, if already made (the same views and options).
    Returns:
        the Rig, its cameras' calibrations refined together.
    Raises:
        InputError: fewer than two cameras, a name twice, different boards, views that do not pair, a
            camera tied to the reference by no shared instant; and whatever calibrating a camera raises.
    """
    _check_cameras(cameras)
    names = [name for name, _ in cameras]
    if options is None or isinstance(options, CalibrationOptions):
        options = [options or CalibrationOptions()] * len(cameras)
    if len(options) != len(cameras):
        raise InputError(f"{len(options)} sets of options for {len(cameras)} cameras; give one, or one per camera")
    pairing = pair_views([(name, [v.name for v in obs.views]) for name, obs in cameras], rule, max_offset_ms)
    warnings: list[str] = []
    if singles is None:
        singles = []
        for k, ((name, obs), opts) in enumerate(zip(cameras, options)):
            if progress is not None:
                progress(f"camera {name}", 0.8 * k / len(cameras))
            try:
                singles.append(calibrate(obs, replace(opts, fixed=dict(opts.fixed))))
            except CalibrationError as error:  # the same sentence, saying which camera
                raise type(error)(f"camera {name}: {error}") from None
    if progress is not None:
        progress("rig", 0.8)
    members = [_member(name, obs, cal, opts) for (name, obs), cal, opts in zip(cameras, singles, options)]

    poses = [{inst: _view_estimate(cal.views[[v.name for v in cal.views].index(views[name])])
              for inst, views in pairing.instants if name in views} for name, cal in zip(names, singles)]
    distance = _board_distance(singles)
    T_cam_ref = _chain(names, poses, distance, warnings)
    instants = _instant_poses(names, poses, T_cam_ref, pairing.instants, distance, warnings)

    offset = 0
    for k, m in enumerate(members):
        view_index = {v.name: i for i, v in enumerate(m.single.views)}
        instant_of = {views[m.name]: i for i, (_, views, _) in enumerate(instants) if m.name in views}
        _stack_views(m, view_index, instant_of)
        m.offset, m.q = offset, m.p + (6 if k else 0)
        offset += m.q
    n_inst = len(instants)
    n_points = int(sum(m.sqrt_w.astype(bool).sum() for m in members))
    n_params = offset + 6 * n_inst
    if 2 * n_points <= n_params:
        raise NotEnoughDataError(f"the rig's {n_points} points give {2 * n_points} equations for {n_params} unknowns; "
                                 "add views")
    rig0 = np.zeros((len(members), 6))
    for k in range(1, len(members)):
        rig0[k] = np.concatenate(pose_vectors(T_cam_ref[k]))
    inst0 = np.array([np.concatenate(pose_vectors(T)) for _, _, T in instants])
    start = State([m.param.free_values(global_vector(np.asarray(m.single.K, float),
                                                    full_vector(m.model, m.single.distortion))) for m in members],
                  rig0, inst0)
    refined = outlier_pass(members, options, refine_jointly(members, start, n_inst), n_inst)
    state, iterations, termination, (U, W, V) = refined
    n_points = int(sum(m.sqrt_w.astype(bool).sum() for m in members))

    # sigma^2 from the joint residuals, then every covariance
    residuals = [_residuals(m, state.g(members, k), state.rig_pose(k), state.inst) for k, m in enumerate(members)]
    weighted = sum(float(np.sum((r * m.sqrt_w[:, None]) ** 2)) for r, m in zip(residuals, members))
    sigma2 = weighted / max(2 * n_points - n_params, 1)
    cov_G, cross, cov_inst = _covariance(members, U, W, V, sigma2, warnings)

    rig_cameras = []
    for k, (m, r) in enumerate(zip(members, residuals)):
        cov_c = cov_G[m.offset:m.offset + m.p, m.offset:m.offset + m.p]
        rig_cov = cov_G[m.offset + m.p:m.offset + m.q, m.offset + m.p:m.offset + m.q] if k else None
        cal = _member_calibration(m, state, k, r, cov_c, cross, cov_inst, rig_cov, iterations, termination,
                                  options[k].rejection_sigma)
        rig_pose = state.rig[k] if k else np.zeros(6)
        rig_cameras.append(RigCamera(m.name, cal, rig_pose[:3], rig_pose[3:],
                                     None if rig_cov is None else np.sqrt(np.maximum(np.diag(rig_cov), 0.0))))
    inlier_r2 = [np.sum(r ** 2, axis=1)[m.sqrt_w > 0] for r, m in zip(residuals, members)]
    rig = Rig(
        cameras=rig_cameras,
        instants=[Instant(name, views, state.inst[i, :3], state.inst[i, 3:], np.sqrt(np.maximum(np.diag(cov_inst[i]), 0)))
                  for i, (name, views, _) in enumerate(instants)],
        pairing=pairing.to_json(),
        rms_px=float(np.sqrt(np.concatenate(inlier_r2).mean())),
        iterations=iterations,
        termination=termination,
        warnings=warnings,
    )
    rig.epipolar = epipolar_errors(rig)
    if progress is not None:
        progress("done", 1.0)
    return rig


def _member_calibration(m: Member, state: State, k: int, residuals: np.ndarray, cov_c, cross, cov_inst,
                        rig_cov, iterations: int, termination: str, threshold: float | None) -> Calibration:
    """The camera's calibration refined with the rig: its lens, std and quality from the joint solve, and
    one view per instant it saw, T_cam_board = T_cam_ref T_ref_board."""
    g = tied(m.param.globals(state.c[k]), m.model)  # an anamorphic lens's fx is fy / squeeze
    K, full = split_global(g)
    cov_g = m.param.columns @ cov_c @ m.param.columns.T
    touched = m.param.touched_rows
    std = {GLOBAL_NAMES[i]: float(np.sqrt(max(cov_g[i, i], 0.0))) for i in touched}
    if family(m.model) == ANAMORPHIC and "fy" in std:  # fx = fy / squeeze, no parameter: its std through both
        rows = [GLOBAL_NAMES.index("fy"), GLOBAL_NAMES.index("squeeze")]
        d = np.array([1.0 / g[rows[1]], -g[rows[0]] / g[rows[1]] ** 2])
        std["fx"] = float(np.sqrt(max(float(d @ cov_g[np.ix_(rows, rows)] @ d), 0.0)))
    pts = m.pts
    errors2 = np.sum(residuals ** 2, axis=1)
    inlier = m.sqrt_w > 0
    views = []
    for j, index in enumerate(m.views):
        single = m.single.views[index]
        sl = pts.view_slice(j)
        i = m.instant[j]
        if k == 0:
            pose = state.inst[i]
            pose_std = np.sqrt(np.maximum(np.diag(cov_inst[i]), 0.0))
        else:
            rig_rows = slice(m.offset + m.p, m.offset + m.q)
            cov12 = np.block([[rig_cov, cross[i, rig_rows]], [cross[i, rig_rows].T, cov_inst[i]]])
            pose = _compose_vector(state.rig[k], state.inst[i])
            pose_std = _composed_std(state.rig[k], state.inst[i], cov12)
        keep = inlier[sl]
        views.append(ViewResult(
            name=single.name, rvec=pose[:3].copy(), tvec=pose[3:].copy(),
            rms_px=float(np.sqrt(errors2[sl][keep].mean())) if keep.any() else float("nan"),
            point_ids=single.point_ids.copy(), residuals=-residuals[sl], inlier=keep.copy(), pose_std=pose_std))
    found, sentences = _outlier_findings(m, threshold)
    cal = replace(
        m.single, K=K, distortion=as_dict(m.model, full), std=std, views=views,
        rejected=list(m.single.rejected or []) + [(name, i) for name, ids in _slot_names(m, m.dropped).items()
                                                 for i in ids],
        rms_px=float(np.sqrt(errors2[inlier].mean())), rms_px_all=float(np.sqrt(errors2[pts.valid].mean())),
        iterations=iterations, termination=termination,
        theta_deg=float(np.degrees(np.arctan2(K[0, 0], K[0, 1]))) if m.single.theta_deg is not None else None,
        quality={**(m.single.quality or {}), "outliers": found},
    )
    cal.quality.update(quality.assess(cal, cov_g, m.single.options.get("trust_px", quality.TRUST_THRESHOLD_PX)))
    cal.quality["advice"] = advice.advise(cal)
    # The coefficients the camera's views alone left undetermined may be determined with the rig's.
    alone = set(advice.undetermined_coefficients(m.single))
    cal.warnings = [w for w in m.single.warnings if w not in alone] + sentences + advice.undetermined_coefficients(cal)
    return cal
