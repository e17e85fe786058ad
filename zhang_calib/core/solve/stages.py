"""Zhang's method for one lens model, as a short pipeline of named stages.

`calibrate_model(observations, options)` runs them in order:

    prepare -> seed -> refine -> robust_pass -> outlier_pass -> uncertainty -> pack -> quality

Each stage is a function of its own below; the paper's steps live in their own modules:
homography.py (step 1), closed_form.py (step 2), distortion_estimate.py (step 3), refine.py (step 4),
uncertainty.py (standard deviations and the conditioning check). The fisheye model has no pinhole
closed form: its seed is an equidistant lens fitted to the views' rays instead (fisheye_init.py).
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

from ..trust import advice, outliers, quality, uncertainty, view_jackknife
from . import board_warp, closed_form, fisheye_init, homography, point_weights
from ..lens.camera_model import GLOBAL_NAMES, StackedPoints, global_vector, split_global, tied
from ..lens.distortion import (ANAMORPHIC, FISHEYE, FULL_ORDER, MODELS, as_dict, family, full_vector,
                               linear_coefficients, model_names)
from .distortion_estimate import estimate_linear
from ..errors import NoPinholeCameraError, NotEnoughDataError
from ..options import AUTO, DEFAULT_OUTLIER_SIGMA, INTRINSIC_NAMES, CalibrationOptions
from .refine import Parametrisation, RefineResult, levenberg_marquardt, make_parametrisation
from ..types import Calibration, Observations, ViewResult
from ..validation import MIN_POINTS_PER_VIEW, check_board_normals, check_observations, check_solution, collinear

#: where each intrinsic sits in K
K_ENTRY = {"fx": (0, 0), "fy": (1, 1), "skew": (0, 1), "cx": (0, 2), "cy": (1, 2)}
#: Dropping more than this share of the points is said out loud, with the views it came from.
NOTABLE_DROP_SHARE = 0.01
#: Fewer systematic points than this (beyond the threshold, but moving with their neighbours) are not
#: worth a warning: they are in the quality object.
NOTABLE_SYSTEMATIC = 3
#: Rounds of reweighting (robust loss) and of rejection (outliers) before giving up on a fixed point.
ROBUST_ROUNDS = 20
OUTLIER_ROUNDS = 10
#: Where the reweighting has settled: no weight moves by more than this.
WEIGHT_TOLERANCE = 1e-6
#: The refinement also stops, at an accepted point, when the Gauss-Newton step from it would lower the
#: cost by less than this share (refine.predicted_decrease): what is left moves a parameter by at most
#: sqrt(share x degrees of freedom) of its sigma: 2e-4 sigma for 40,000 residuals, 4e-5 for the sample
#: photos' 1,400 (1e-10 left their k3 1.1e-5 from OpenCV's calibrateCamera; this leaves 6e-8).
PREDICTED_TOLERANCE = 1e-12
#: The refinement's first damping, a share of the normal equations' diagonal: the closed form's start is
#: close enough for nearly Gauss-Newton steps (random_scene's sets of 8 to 160 views: 61 iterations in
#: all where 1e-4 took 66; 150 x 140: 3 instead of 4; the eight models on 60 random views and on the
#: sample photos: 265 projections with derivatives where 1e-4 took 274, one model's four more).
FIRST_DAMPING = 1e-5

Progress = Callable[[str, float], None]


@dataclass
class Problem:
    """What every stage reads: the checked input, stacked for the solver, and what is free.

    Attributes:
        obs: the observations; options: the (checked) options.
        pts: every view's points, padded (camera_model.StackedPoints).
        free_names: the global parameters the refinement moves (GLOBAL_NAMES order).
        principal_point_held: (cx, cy) are held at the image centre (asked, or one view).
        warnings: sentences for the user, gathered by every stage.
        point_std: (S,) each slot's detected precision, px (point_weights.py), or None (not known for
            every view). Reported against the residuals either way (`corner_noise`).
        point_weights: (S,) the weights `refine` chose from point_std (None without it, or with
            `weigh_points` off).
        unexplained_px: the s_0 those weights allow for (point_weights.py).
    """

    obs: Observations
    options: CalibrationOptions
    pts: StackedPoints
    free_names: list[str]
    principal_point_held: bool
    warnings: list[str] = field(default_factory=list)
    point_std: np.ndarray | None = None
    point_weights: np.ndarray | None = None
    unexplained_px: float = 0.0

    @property
    def n_views(self) -> int:
        return len(self.obs.views)


@dataclass
class Seed:
    """The closed form's answer: the start of the refinement, and what the result reports of it.

    Attributes:
        g: (11,) global parameters (GLOBAL_NAMES); poses: (n, 6) rows (rvec, tvec).
        closed: {"K": (3, 3), "distortion": {name: value}, "start": str}: K from V b = 0 (or the
            equidistant start, EQUIDISTANT_START), the distortion from the first linear estimate.
    """

    g: np.ndarray
    poses: np.ndarray
    closed: dict


@dataclass
class Fit:
    """A refinement and how its points were weighed.

    Attributes:
        result: the Levenberg-Marquardt solution.
        param: which global parameters moved.
        weights: (S,) per-slot weights (0 for padding and rejected points).
        rejected: (S,) True for points dropped as outliers.
        suspects: (S,) True for points that look like wrong corners but were kept (no rejection asked).
        systematic: (S,) True for points beyond the threshold that move with their neighbours (misfit).
        sigma_px: the robust noise scale of the last outlier check (0 before one).
    """

    result: RefineResult
    param: Parametrisation
    weights: np.ndarray
    rejected: np.ndarray
    suspects: np.ndarray | None = None
    systematic: np.ndarray | None = None
    sigma_px: float = 0.0
    warp: board_warp.WarpFit | None = None

    @property
    def inlier(self) -> np.ndarray:
        return self.weights.astype(bool) & ~self.rejected


def stack(obs: Observations) -> StackedPoints:
    """All views' points in one (padded) StackedPoints, view by view."""
    board = obs.board.object_points
    counts = [len(v.point_ids) for v in obs.views]
    if counts and min(counts) == max(counts) > 0 and all(len(v.image_points) == len(v.point_ids) for v in obs.views):
        # As many points in every view (no padding): the board's points for all views in one gather,
        # the same arrays as from_views makes.
        n, m = len(counts), counts[0]
        return StackedPoints(board=np.asarray(board, dtype=float)[np.concatenate([v.point_ids for v in obs.views])],
                             image=np.concatenate([v.image_points for v in obs.views]).astype(float, copy=False),
                             view=np.repeat(np.arange(n), m), valid=np.ones(n * m, dtype=bool),
                             counts=np.array(counts), per_view=m)
    return StackedPoints.from_views([board[v.point_ids] for v in obs.views], [v.image_points for v in obs.views])


def _report(progress: Progress | None, stage: str, fraction: float) -> None:
    if progress is not None:
        progress(stage, fraction)


# ---- the stages -----------------------------------------------------------------------------------

def prepare(obs: Observations, options: CalibrationOptions, checked: bool = False) -> Problem:
    """Check the input and the options, stack the points, and decide which parameters are free.

    One view cannot fix the principal point: it is then held at the image centre, with a warning.
    `checked`: the observations were checked already (auto checks them once for all its fits).
    """
    options.check()
    if options.model == AUTO:
        raise ValueError("prepare() takes one model; calibrate() chooses among them for 'auto'")
    if not checked:
        check_observations(obs)
    warnings: list[str] = []
    n = len(obs.views)
    if options.free_skew and n < 3:
        raise NotEnoughDataError(
            f"a free skew needs at least 3 views, and there {'is' if n == 1 else 'are'} {n}; "
            "add photos or keep the skew fixed at 0"
        )
    held = options.fix_principal_point or n == 1
    if n == 1 and not options.fix_principal_point:
        warnings.append("one view cannot fix the principal point: it was held at the image centre; add photos")
    names = ["fx", "fy", "cx", "cy"]
    if family(options.model) == ANAMORPHIC:
        names.remove("fx")  # fx = fy / squeeze (core/lens/anamorphic.py)
    if options.free_skew:
        names.insert(2, "skew")
    if held:
        names = [n for n in names if n not in ("cx", "cy")]
    names += list(MODELS[options.model])
    free = [n for n in GLOBAL_NAMES if n in names and n not in options.fixed]
    pts = stack(obs)
    std = point_weights.slot_std(obs, pts)
    return Problem(obs, options, pts, free, held, warnings, std)


def _closed_form_intrinsics(problem: Problem, homographies) -> np.ndarray:
    """K from V b = 0 with the options' constraints, and the fixed intrinsics set straight into it."""
    options, obs = problem.options, problem.obs
    W, H = obs.image_size
    centre = np.array([(W - 1) / 2.0, (H - 1) / 2.0])
    held = problem.principal_point_held
    zero_skew = not options.free_skew and (len(homographies) <= 2 or held)
    K, _ = closed_form.intrinsics(homographies, obs.image_size, zero_skew=zero_skew,
                                  principal_point=centre if held else None)
    return _fixed_intrinsics(problem, K)


def _fixed_intrinsics(problem: Problem, K: np.ndarray) -> np.ndarray:
    """K with the options' constraints applied: zero skew, fx = fy, the held centre, fixed values."""
    options = problem.options
    K = K.copy()
    if not options.free_skew:
        K[0, 1] = 0.0
    if options.fix_aspect:
        K[0, 0] = K[1, 1] = np.sqrt(K[0, 0] * K[1, 1])
    if problem.principal_point_held:
        W, H = problem.obs.image_size
        K[:2, 2] = [(W - 1) / 2.0, (H - 1) / 2.0]
    for name, value in options.fixed.items():
        if name in INTRINSIC_NAMES:
            K[K_ENTRY[name]] = value
    return K


def _pinhole_start(problem: Problem) -> tuple[np.ndarray, np.ndarray]:
    """Steps 1-2: per-view homographies, K from V b = 0, each view's pose (Zhang section 3.1).

    They depend on the points and the intrinsics' options alone, not on the distortion model: auto's
    chained candidates (one set of views, five models) find the last answer in `_last_pinhole_start`
    instead of solving it again (about 3 ms a model on 30 views)."""
    global _last_pinhole_start
    key = _pinhole_key(problem)
    known = _last_pinhole_start
    if known is not None and known[0] == key:
        return known[1].copy(), known[2].copy()
    pts = problem.pts
    shape = (pts.n_views, pts.per_view)
    homographies = homography.estimate_batch(
        pts.board.reshape(*shape, 2), pts.image.reshape(*shape, 2), pts.valid.reshape(shape),
        [v.name for v in problem.obs.views],
    )
    K0 = _closed_form_intrinsics(problem, homographies)
    poses = closed_form.extrinsics(K0, homographies)
    _last_pinhole_start = (key, K0.copy(), poses.copy())
    return K0, poses


#: (key, K0, poses) of the last `_pinhole_start` solved (its key: `_pinhole_key`), or None.
_last_pinhole_start: tuple | None = None


def _pinhole_key(problem: Problem) -> tuple:
    """What `_pinhole_start` depends on: the stacked points (a digest of their bytes), the views' names
    (its messages name them), the frame and the options that shape K."""
    import hashlib

    pts, options = problem.pts, problem.options
    digest = hashlib.blake2b(digest_size=32)
    for array in (pts.board, pts.image, pts.valid):
        digest.update(str((array.dtype, array.shape)).encode())
        digest.update(np.ascontiguousarray(array).tobytes())
    intrinsics = tuple(sorted((k, float(v)) for k, v in options.fixed.items() if k in INTRINSIC_NAMES))
    return (digest.digest(), pts.per_view, tuple(v.name for v in problem.obs.views),
            tuple(int(x) for x in problem.obs.image_size), problem.principal_point_held, bool(options.free_skew),
            bool(options.fix_aspect), intrinsics)


def _fisheye_start(problem: Problem) -> tuple[np.ndarray, np.ndarray]:
    """The equidistant lens that best explains the views' rays, and their poses (fisheye_init.py)."""
    fixed = problem.options.fixed
    W, H = problem.obs.image_size
    centre = np.array([fixed.get("cx", (W - 1) / 2.0), fixed.get("cy", (H - 1) / 2.0)])
    aspect = fixed["fx"] / fixed["fy"] if {"fx", "fy"} <= set(fixed) else 1.0
    f = fixed.get("fx", fixed["fy"] * aspect if "fy" in fixed else None)
    K0, poses, _ = fisheye_init.equidistant_start(problem.pts, (W, H), centre, f, aspect)
    return _fixed_intrinsics(problem, K0), poses


#: The `closed` record's "start": K0 and the poses from V b = 0, or from an equidistant lens.
CLOSED_FORM_START, EQUIDISTANT_START = "closed form", "equidistant lens"


def _closed_form(problem: Problem):
    """Steps 1-3 once: (K0, the poses from it, the fixed coefficients (6,), the free coefficient
    names, the `closed` record: K0, the linear distortion with K0 and those poses, and which start
    gave them; and that linear distortion's coefficients). The fisheye model has no pinhole closed form: its K0 and poses are the equidistant start
    (`_fisheye_start`); so are those of a polynomial or division model whose closed form finds no camera."""
    pts, options = problem.pts, problem.options
    model = options.model
    start = EQUIDISTANT_START
    if family(model) == FISHEYE:
        K0, poses = _fisheye_start(problem)
    else:
        try:
            K0, poses = _pinhole_start(problem)
            start = CLOSED_FORM_START
        except NoPinholeCameraError:
            # A strong distortion bends the boards beyond what a pinhole's homographies explain, so V b
            # = 0 gives no camera; the rays of an equidistant lens still start the refinement. Without
            # distortion to fit there is nothing such a start could explain.
            if not model_names(model):
                raise
            K0, poses = _fisheye_start(problem)
    coefficient_names = model_names(model)
    free_coefficients = [n for n in linear_coefficients(model) if n not in options.fixed]
    full = full_vector(model, {n: options.fixed[n] for n in coefficient_names if n in options.fixed})
    if family(model) == ANAMORPHIC:
        K0, full = _anamorphic_start(K0, full, options)
    linear = estimate_linear(K0, poses, pts, free_coefficients, full, model) if free_coefficients else full
    closed = {"K": K0.copy(), "distortion": as_dict(model, linear), "start": start}
    return K0, poses, full, free_coefficients, closed, linear


def _anamorphic_start(K0: np.ndarray, full: np.ndarray, options: CalibrationOptions):
    """K0 and the coefficients with one squeeze: the fixed one (K0's fx made fy / squeeze), or K0's fy / fx."""
    squeeze = FULL_ORDER.index("squeeze")
    K0 = K0.copy()
    if "squeeze" in options.fixed:
        K0[0, 0] = K0[1, 1] / full[squeeze]
    else:
        full = full.copy()
        full[squeeze] = K0[1, 1] / K0[0, 0]
    return K0, full


def seed(problem: Problem) -> Seed:
    """Steps 1-3: homographies, the closed form, and the distortion estimate alternated with the poses.

    Zhang's technical report, section 3.3: estimate the distortion linearly, refine the other parameters
    with it held (eq. (10)), and alternate `options.alternations` times. The fisheye starts from an
    equidistant lens instead of the closed form; the alternation is the same.
    """
    K0, poses, full, free_coefficients, closed, linear = _closed_form(problem)
    g = tied(global_vector(K0, full), problem.options.model)
    K, unpacked = split_global(g)
    if (free_coefficients and problem.options.alternations == 0 and np.array_equal(K, K0)
            and np.array_equal(unpacked, full)):
        # No alternation: `alternate` would estimate the distortion once, from these very K0, poses and
        # coefficients, which is the closed form's own estimate: the same numbers, solved once.
        return Seed(global_vector(K, linear), poses, closed)
    g, poses = alternate(problem, g, poses, free_coefficients)
    return Seed(g, poses, closed)


def alternate(problem: Problem, g: np.ndarray, poses: np.ndarray, free_coefficients: list[str]):
    """(g, poses) after `options.alternations` rounds of the linear distortion estimate and a short
    refinement of the intrinsics and poses with that distortion held, then one more estimate (`seed`)."""
    pts, options = problem.pts, problem.options
    model = options.model
    if free_coefficients:
        non_distortion = [n for n in problem.free_names if n not in FULL_ORDER]
        for _ in range(options.alternations):
            K, full = split_global(g)
            full = estimate_linear(K, poses, pts, free_coefficients, full, model)
            g = global_vector(K, full)
            # The distortion just estimated is held: only the intrinsics and poses move.
            held = make_parametrisation(g, non_distortion, options.fix_aspect, model)
            # Only a better start for the full refinement: a loose tolerance is enough.
            step = levenberg_marquardt(g, poses, pts, held, max_iterations=3, relative_tolerance=1e-6,
                                       raise_on_limit=False, covariance=False)
            g, poses = step.g, step.poses
        K, full = split_global(g)
        g = global_vector(K, estimate_linear(K, poses, pts, free_coefficients, full, model))
    return g, poses


def seed_from(problem: Problem, earlier: Calibration) -> Seed:
    """Start from an earlier calibration of the same views instead of the closed form: its K, poses and
    the coefficients the model shares with it (the others start at 0, the fixed ones at their values).

    `auto` fits a chain of models, each holding the previous one: starting each from the one before
    skips the alternation and most of the iterations. The closed form itself (cheap) is still solved,
    for the result's record of it (its homographies and K shared by the chain: `_pinhole_start`).
    """
    options = problem.options
    closed = _closed_form(problem)[4]
    names = model_names(options.model)
    # Coefficients of one name mean one thing only within a family (a fisheye's k1 is not Brown's).
    same_family = family(earlier.model) == family(options.model)
    shared = {n: v for n, v in earlier.distortion.items() if n in names and same_family}
    shared.update({n: options.fixed[n] for n in names if n in options.fixed})
    K = np.array(earlier.K, dtype=float)
    for name, value in options.fixed.items():
        if name in INTRINSIC_NAMES:
            K[K_ENTRY[name]] = value
    full = full_vector(options.model, shared)
    if family(options.model) == ANAMORPHIC and "squeeze" not in shared:
        K, full = _anamorphic_start(K, full, options)
    poses = np.array([np.concatenate([v.rvec, v.tvec]) for v in earlier.views])
    return Seed(tied(global_vector(K, full), options.model), poses, closed)


def refine(problem: Problem, start: Seed) -> Fit:
    """Step 4: the maximum-likelihood refinement of every free parameter and pose (eq. (14))."""
    param = make_parametrisation(start.g, problem.free_names, tie_aspect=problem.options.fix_aspect,
                                 model=problem.options.model)
    n_params = len(param.names) + 6 * problem.n_views
    n_points = int(problem.pts.valid.sum())
    if 2 * n_points <= n_params:
        raise NotEnoughDataError(
            f"{n_points} points give {2 * n_points} equations for {n_params} unknowns; "
            "add views or points, or fix parameters"
        )
    result = levenberg_marquardt(start.g, start.poses, problem.pts, param, predicted_tolerance=PREDICTED_TOLERANCE,
                                 damping=FIRST_DAMPING)
    weights = problem.pts.valid.astype(float)
    if problem.point_std is not None:
        problem.unexplained_px = point_weights.unexplained_px(result.residuals, problem.point_std,
                                                              problem.pts.valid, n_params)
    if problem.point_std is not None and problem.options.weigh_points:  # by each point's precision
        weights = point_weights.weights(problem.point_std, problem.pts.valid, problem.unexplained_px)
        problem.point_weights = weights
        result = levenberg_marquardt(result.g, result.poses, problem.pts, param, weights=weights,
                                     predicted_tolerance=PREDICTED_TOLERANCE, damping=FIRST_DAMPING)
    return Fit(result, param, weights, np.zeros(len(weights), dtype=bool))


def robust_weights(norms: np.ndarray, loss: str, scale: float) -> np.ndarray:
    """IRLS weights of the loss on the error norm: Huber (quadratic to `scale`, then linear) or Cauchy."""
    if loss == "huber":
        return np.where(norms <= scale, 1.0, scale / np.maximum(norms, 1e-300))
    return 1.0 / (1.0 + (norms / scale) ** 2)


def robust_pass(problem: Problem, fit: Fit) -> Fit:
    """With a robust loss: refit with iteratively reweighted least squares until the weights settle.

    The loss bends at `robust_scale_px`, or at 2 sigma with sigma the robust scale of the plain fit's
    residuals (outliers.robust_sigma).
    """
    options, pts = problem.options, problem.pts
    if not options.robust:
        return fit
    result, weights = fit.result, fit.weights
    scale = options.robust_scale_px or 2.0 * outliers.robust_sigma(result.residuals[pts.valid])
    base = pts.valid if problem.point_weights is None else problem.point_weights
    for _ in range(ROBUST_ROUNDS):
        new_weights = base * robust_weights(np.linalg.norm(result.residuals, axis=1), options.robust, scale)
        settled = np.max(np.abs(new_weights - weights)) < WEIGHT_TOLERANCE
        weights = new_weights
        if settled:
            break
        result = levenberg_marquardt(result.g, result.poses, pts, fit.param, weights=weights)
    return Fit(result, fit.param, weights, fit.rejected)


def outlier_pass(problem: Problem, fit: Fit) -> Fit:
    """Find the wrong corners (core/trust/outliers.py); with rejection asked, drop them and refit until none
    is left. Points beyond the threshold that move with their neighbours are systematic: always kept.

    Without rejection the wrong corners are only marked (`suspects`), for a warning.
    """
    threshold = problem.options.rejection_sigma
    pts = problem.pts
    result, weights, rejected = fit.result, fit.weights, fit.rejected.copy()
    for _ in range(OUTLIER_ROUNDS):
        gross, systematic, sigma = outliers.classify(pts, result.residuals, pts.valid & ~rejected,
                                                     threshold or DEFAULT_OUTLIER_SIGMA)
        if not threshold:
            return Fit(result, fit.param, weights, rejected, gross, systematic, sigma)
        if not gross.any():
            break
        rejected |= gross
        check_enough_inliers(pts, pts.valid & ~rejected, problem.obs.views)
        weights = np.where(rejected, 0.0, weights)
        result = levenberg_marquardt(result.g, result.poses, pts, fit.param, weights=weights)
    return Fit(result, fit.param, weights, rejected, np.zeros_like(rejected), systematic, sigma)


def check_enough_inliers(pts: StackedPoints, usable: np.ndarray, views, what: str = "outlier rejection") -> None:
    """Raise NotEnoughDataError naming the first view that `usable` (S,) leaves with too few points, or with
    points on one line; `views` are the stacked views, in order, with their names."""
    for i, view in enumerate(views):
        sl = pts.view_slice(i)
        keep = usable[sl]
        if keep.sum() < MIN_POINTS_PER_VIEW or collinear(pts.board[sl][keep]):
            raise NotEnoughDataError(
                f"{what} left view {view.name!r} with {int(keep.sum())} usable points; "
                "drop that view or raise the outlier threshold"
            )


def warp_pass(problem: Problem, fit: Fit) -> Fit:
    """With `board_warp`: refit with the board's bow free (board_warp.py), the weights kept."""
    if not problem.options.board_warp:
        return fit
    box = board_warp.extent(problem.obs.board.object_points)
    warped = board_warp.refine_with_warp(fit.result.g, fit.result.poses, np.zeros(board_warp.N_WARP), problem.pts,
                                         fit.param, box, weights=fit.weights)
    return replace(fit, result=warped.result, warp=warped)


#: A bow is worth saying when it is this many standard deviations from flat ...
BOW_SIGMAS = 3.0
#: ... and moves the focal length by this many of the flat fit's standard deviations.
BOW_FOCAL_SIGMAS = 2.0
#: The check's one Gauss-Newton step stands for the full refit when it finds the bow within this share
#: of BOW_SIGMAS of flat: there the problem is linear in the bow (the step and the refit agree to a
#: thousandth of the bow's std, and of fx's in the shift), and no refit could make it significant.
BOW_STEP_SHARE = 0.5


def bow_record(warp: board_warp.WarpFit, sigma_px: float, modelled: bool) -> dict:
    """The quality object's `board_warp`: the bow along each board axis and its std, mm."""
    std = np.sqrt(np.maximum(np.diag(warp.warp_inverse), 0.0)) * sigma_px
    return {"modelled": modelled, "bow_mm": (1000 * warp.warp).tolist(), "std_mm": (1000 * std).tolist(),
            "shape": "z = bow_x (1 - u^2) + bow_y (1 - v^2), u and v from -1 to 1 across the board's points"}


def bow_check(obs: Observations, options: CalibrationOptions, cal: Calibration,
              full: RefineResult | None = None) -> dict | None:
    """The board's bow estimated from a calibration made flat, and a warning when it matters: beyond
    BOW_SIGMAS from flat and moving fx by more than BOW_FOCAL_SIGMAS of its own std. None when the
    check cannot run (the calibration has no pose for some view, or fx was not estimated).

    The estimate is one Gauss-Newton step from the flat solution with the bow free; where that finds
    a bow beyond BOW_STEP_SHARE of BOW_SIGMAS, the bow is refitted with the lens and poses to
    convergence (board_warp.refine_with_warp) and the refit is what is reported. `full`: the refinement
    that made `cal`, if at hand: the step's normal equations then grow from its stack at that solution
    where it is of the same points, parameters and weights (`_flat_stack`)."""
    if "fx" not in cal.std or len(cal.views) != len(obs.views) or not cal.std["fx"] > 0:
        return None
    problem = prepare(obs, options, checked=True)  # the observations were checked when `cal` was made
    g = global_vector(np.asarray(cal.K, float), full_vector(options.model, cal.distortion))
    poses = np.array([np.concatenate([v.rvec, v.tvec]) for v in cal.views])
    param = make_parametrisation(g, problem.free_names, tie_aspect=options.fix_aspect, model=options.model)
    inlier = np.zeros(len(problem.pts.valid))
    for i, view in enumerate(cal.views):
        inlier[problem.pts.view_slice(i)] = view.inlier
    base = problem.point_std if options.weigh_points else None
    weights = inlier if base is None else inlier * point_weights.weights(base, problem.pts.valid, cal.quality.get(
        "corner_noise", {}).get("unexplained_px", 0.0))
    box = board_warp.extent(obs.board.object_points)
    dof = max(2 * int(inlier.astype(bool).sum()) - len(param.names) - 6 * len(poses) - board_warp.N_WARP, 1)

    def figures(warped: board_warp.WarpFit) -> dict:
        residuals = warped.result.residuals
        sigma = float(np.sqrt(np.sum(weights * np.einsum("ni,ni->n", residuals, residuals)) / dof))
        return bow_record(warped, sigma, modelled=False)

    warped = board_warp.gauss_newton_step(g, poses, np.zeros(board_warp.N_WARP), problem.pts, param, box,
                                          weights=weights, stack=_flat_stack(full, problem.pts, param, g, poses,
                                                                             weights))
    record = figures(warped)
    if np.any(np.abs(record["bow_mm"]) > BOW_STEP_SHARE * BOW_SIGMAS * np.maximum(record["std_mm"], 1e-12)):
        warped = board_warp.refine_with_warp(g, poses, np.zeros(board_warp.N_WARP), problem.pts, param, box,
                                             weights=weights, max_iterations=30, relative_tolerance=1e-8)
        record = figures(warped)
    bow, std = np.array(record["bow_mm"]), np.array(record["std_mm"])
    shift = float(warped.result.g[0] - cal.fx)
    record["fx_shift_px"] = shift
    significant = np.any(np.abs(bow) > BOW_SIGMAS * np.maximum(std, 1e-12))
    if significant and abs(shift) > BOW_FOCAL_SIGMAS * cal.std["fx"]:
        k = int(np.argmax(np.abs(bow)))
        record["warning"] = (
            f"the board seems bowed by about {abs(bow[k]):.2g} mm (along x {bow[0]:+.2g} +- {std[0]:.1g} mm, "
            f"along y {bow[1]:+.2g} +- {std[1]:.1g} mm), which moves fx by {shift:+.3g} px, "
            f"{abs(shift) / cal.std['fx']:.0f} times its uncertainty: flatten the board or use --board-warp")
    return record


def _flat_stack(full: RefineResult | None, pts: StackedPoints, param: Parametrisation, g: np.ndarray,
                poses: np.ndarray, weights: np.ndarray) -> np.ndarray | None:
    """The refinement `full`'s weighted stack at its solution (RefineResult.stack) if it is of these
    points, parameters and weights at (g, poses), else None."""
    if full is None or full.stack is None or full.linearised is None:
        return None
    known, known_param, sqrt_w, _ = full.linearised
    same = (np.array_equal(full.g, g) and np.array_equal(full.poses, poses) and known.per_view == pts.per_view
            and known_param.names == param.names and known_param.model == param.model
            and np.array_equal(known_param.columns, param.columns)
            and np.array_equal(known_param.g_fixed, param.g_fixed)
            and np.array_equal(known.board, pts.board) and np.array_equal(known.image, pts.image)
            and np.array_equal(known.valid, pts.valid)
            and np.array_equal(sqrt_w, np.sqrt(pts.valid * weights)))
    return full.stack if same else None


def check_fit(problem: Problem, fit: Fit) -> None:
    """A solve that converged to a camera that cannot be, or that views of one orientation cannot fix,
    is an error naming the probable cause."""
    K, _ = split_global(fit.result.g)
    errors2 = np.einsum("ni,ni->n", fit.result.residuals, fit.result.residuals)
    check_solution(K, problem.obs.image_size, float(np.sqrt(errors2[fit.inlier].mean())))
    if problem.n_views > 1 and not problem.principal_point_held:
        check_board_normals(fit.result.poses[:, :3])


def measure_uncertainty(problem: Problem, fit: Fit) -> uncertainty.Uncertainty:
    """Standard deviations of every free parameter and pose, the larger of pixel noise's and the views'
    (core/trust/view_jackknife.py); raises on undetermined parameters."""
    inlier = problem.pts.valid & ~fit.rejected
    # The views are compared on the flat board's Jacobian (view_jackknife.py); a fit with the board's bow
    # free has residuals that Jacobian does not describe, so its std are pixel noise's alone.
    compared = problem.pts if fit.warp is None else None
    stats = uncertainty.estimate(fit.result, fit.param, fit.weights, inlier, problem.n_views, compared)
    problem.warnings.extend(stats.warnings)
    if family(problem.options.model) == ANAMORPHIC and "fx" not in stats.std:
        # fx = fy / squeeze is no parameter of its own, but the user reads its std as for any lens.
        g, rows = fit.result.g, [GLOBAL_NAMES.index("fy"), GLOBAL_NAMES.index("squeeze")]
        d = np.array([1.0 / g[rows[1]], -g[1] / g[rows[1]] ** 2])
        variance = float(d @ stats.covariance[np.ix_(rows, rows)] @ d)
        if variance > 0:
            stats.std["fx"] = float(np.sqrt(variance))
    return stats


def _view_results(problem: Problem, fit: Fit, stats: uncertainty.Uncertainty) -> list[ViewResult]:
    pts, result = problem.pts, fit.result
    inlier = pts.valid & ~fit.rejected
    errors2 = np.einsum("ni,ni->n", result.residuals, result.residuals)
    # Each view's RMS over its inliers, for all views at once (NaN for a view without one, as a mean of none).
    kept = inlier.reshape(pts.n_views, pts.per_view)
    with np.errstate(invalid="ignore", divide="ignore"):
        rms = np.sqrt(np.where(kept, errors2.reshape(kept.shape), 0.0).sum(axis=1) / kept.sum(axis=1))
    views = []
    for i, view in enumerate(problem.obs.views):
        sl = pts.view_slice(i)
        keep = inlier[sl]
        views.append(ViewResult(
            name=view.name,
            rvec=result.poses[i, :3].copy(),
            tvec=result.poses[i, 3:].copy(),
            rms_px=float(rms[i]),
            point_ids=view.point_ids.copy(),
            residuals=-result.residuals[sl],
            inlier=keep.copy(),
            pose_std=stats.pose_std[i],
        ))
    return views


def _view_warnings(problem: Problem, views: list[ViewResult]) -> None:
    """Too few views (a view far worse than the others is in the advice: core/trust/advice.py)."""
    n = problem.n_views
    if n < 3 and not problem.options.grid:  # a lens grid is one or a few shots by design (grid.py)
        problem.warnings.append(f"only {n} view(s): the estimate is weak; 10 to 20 photos at varied angles are better")


def points_by_view(pts: StackedPoints, views, mask: np.ndarray) -> dict[str, list[int]]:
    """{view name: [point ids]} of the slots set in `mask`; `views` are the stacked views, in order, with
    their names and point ids."""
    out: dict[str, list[int]] = {}
    for j in np.flatnonzero(mask):
        view = views[pts.view[j]]
        out.setdefault(view.name, []).append(int(view.point_ids[j - pts.view[j] * pts.per_view]))
    return out


def views_phrase(by_view: dict[str, list[int]], most: int = 4) -> str:
    ranked = sorted(by_view.items(), key=lambda item: -len(item[1]))
    text = ", ".join(f"{name} ({len(ids)})" for name, ids in ranked[:most])
    return text + (f" and {len(ranked) - most} more" if len(ranked) > most else "")


def outlier_report(problem: Problem, fit: Fit) -> dict:
    """The quality object's `outliers`, and the warnings that say what was dropped, kept or suspected."""
    sigmas = problem.options.rejection_sigma or DEFAULT_OUTLIER_SIGMA
    dropped = points_by_view(problem.pts, problem.obs.views, fit.rejected)
    systematic = points_by_view(problem.pts, problem.obs.views, fit.systematic if fit.systematic is not None else fit.rejected & False)
    suspects = points_by_view(problem.pts, problem.obs.views, fit.suspects if fit.suspects is not None else fit.rejected & False)
    n_points = int(problem.pts.valid.sum())
    n_dropped = int(fit.rejected.sum())
    if n_dropped:
        text = (f"{n_dropped} point(s) unlike their neighbours and beyond {sigmas:g} sigma were dropped as wrong "
                f"corners: {views_phrase(dropped)}")
        if n_dropped > NOTABLE_DROP_SHARE * n_points:
            text += f"; that is {100 * n_dropped / n_points:.1f}% of the points: look at those photos"
        problem.warnings.append(text)
    if suspects:
        count = sum(len(ids) for ids in suspects.values())
        problem.warnings.append(f"{count} point(s) look like wrong corners (beyond {sigmas:g} sigma and unlike their "
                                f"neighbours): {views_phrase(suspects)}; calibrate with --robust to drop them")
    if sum(len(ids) for ids in systematic.values()) >= NOTABLE_SYSTEMATIC:
        count = sum(len(ids) for ids in systematic.values())
        problem.warnings.append(
            f"{count} point(s) beyond {sigmas:g} sigma move together with their neighbours, so the residuals look "
            f"systematic (a lens model too simple, a bent or moving board), not like wrong corners; they were kept: "
            f"{views_phrase(systematic)}")
    return {"dropped": n_dropped, "by_view": dropped, "suspected": suspects, "systematic": systematic,
            "sigma_px": fit.sigma_px, "threshold_sigma": float(sigmas)}


def _corner_noise(problem: Problem, fit: Fit) -> dict:
    """{"corner_noise": the detected precision against the residuals (point_weights.noise_report)}, or {}."""
    if problem.point_std is None:
        return {}
    n_params = len(fit.param.names) + 6 * problem.n_views
    report = point_weights.noise_report(fit.result.residuals, problem.point_std, fit.inlier, n_params,
                                        problem.unexplained_px)
    return {"corner_noise": {**report, "weighted": problem.point_weights is not None}}


def pack(problem: Problem, fit: Fit, stats: uncertainty.Uncertainty, start: Seed) -> Calibration:
    """The Calibration: parameters, per-view results, what was dropped, and every warning."""
    pts, options, result = problem.pts, problem.options, fit.result
    views = _view_results(problem, fit, stats)
    rejected = [(name, pid) for name, ids in points_by_view(problem.pts, problem.obs.views, fit.rejected).items() for pid in ids]
    outliers_found = outlier_report(problem, fit)
    errors2 = np.einsum("ni,ni->n", result.residuals, result.residuals)
    _view_warnings(problem, views)
    K, full = split_global(result.g)
    return Calibration(
        image_size=tuple(int(x) for x in problem.obs.image_size),
        model=options.model,
        K=K,
        distortion=as_dict(options.model, full),
        board=problem.obs.board,
        rms_px=float(np.sqrt(errors2[fit.inlier].mean())),
        rms_px_all=float(np.sqrt(errors2[pts.valid].mean())),
        std=stats.std,
        views=views,
        closed_form=start.closed,
        theta_deg=float(np.degrees(np.arctan2(K[0, 0], K[0, 1]))) if options.free_skew else None,
        iterations=result.iterations,
        termination=result.termination,
        rejected=rejected,
        warnings=problem.warnings,
        # Record what was solved: a principal point held for want of views is as fixed as one asked for.
        options=replace(options, fix_principal_point=problem.principal_point_held).to_json(),
        quality={"outliers": outliers_found, **_corner_noise(problem, fit),
                 **({"board_warp": bow_record(fit.warp, stats.sigma_px, True)} if fit.warp is not None else {})},
        photos={v.name: problem.obs.photos[v.name] for v in problem.obs.views if v.name in problem.obs.photos},
    )


def calibrate_model(
    obs: Observations,
    options: CalibrationOptions,
    progress: Progress | None = None,
    start: Calibration | None = None,
    candidate: bool = False,
    solved: list | None = None,
) -> Calibration:
    """Calibrate with the one model `options.model` names (not `auto`: calibrate() chooses for that).

    Args and Returns: as calibrate(); `start` is an earlier calibration of the same views to start
    from (`seed_from`) instead of the closed form. `candidate`: one of auto's candidates, whose
    observations auto has checked: its quality maps are made, but not its trusted region or advice
    (auto judges those once, for the model it chooses, with the model doubt). `solved`: a list the final
    refinement's RefineResult is appended to, for checks that reuse its linearisation (core/trust/
    repeatability.py).
    """
    problem = prepare(obs, options, checked=candidate)
    _report(progress, "closed form", 0.0)
    initial = seed(problem) if start is None else seed_from(problem, start)
    _report(progress, "refinement", 0.4)
    fit = warp_pass(problem, outlier_pass(problem, robust_pass(problem, refine(problem, initial))))
    check_fit(problem, fit)
    _report(progress, "uncertainty", 0.9)
    stats = measure_uncertainty(problem, fit)
    cal = pack(problem, fit, stats, initial)
    if solved is not None:
        solved.append(fit.result)
    cal.quality = {**quality.assess(cal, stats.covariance, options.trust_px, obs.image_circle,
                                    trusted=not candidate), **cal.quality}
    cal.quality["view_agreement"] = view_jackknife.agreement(stats.views, stats.noise_std, stats.std)
    if fit.warp is not None:
        cal.quality["view_agreement"]["note"] = ("with the board's bow free the views are not compared: the std are "
                                                 "pixel noise's")
    if not candidate:
        cal.quality["advice"] = advice.advise(cal)
    cal.warnings.extend(advice.undetermined_coefficients(cal))
    _report(progress, "done", 1.0)
    return cal


