"""Zhang's method end to end, as a short pipeline of named stages.

`calibrate(observations, options)` is the one entry point:

    prepare -> seed -> refine -> robust_pass -> outlier_pass -> uncertainty -> pack

Each stage is a function of its own below; the paper's steps live in their own modules:
homography.py (step 1), closed_form.py (step 2), distortion_estimate.py (step 3), refine.py (step 4),
uncertainty.py (standard deviations and the conditioning check). The fisheye model has no pinhole
closed form: its seed is an equidistant lens fitted to the views' rays instead (fisheye_init.py).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from . import closed_form, fisheye_init, homography, uncertainty
from .camera_model import GLOBAL_NAMES, StackedPoints, global_vector, split_global
from .distortion import FISHEYE, FULL_ORDER, MODELS, as_dict, family, full_vector, model_names
from .distortion_estimate import estimate_linear
from .errors import NotEnoughDataError
from .options import INTRINSIC_NAMES, ROBUST_LOSSES, CalibrationOptions, parse_fixed
from .refine import Parametrisation, RefineResult, levenberg_marquardt, make_parametrisation
from .types import Calibration, Observations, ViewResult
from .validation import MIN_POINTS_PER_VIEW, check_observations, collinear

#: where each intrinsic sits in K
K_ENTRY = {"fx": (0, 0), "fy": (1, 1), "skew": (0, 1), "cx": (0, 2), "cy": (1, 2)}
#: Median of the norm of a 2-D Gaussian error with unit standard deviation per axis (Rayleigh median).
RAYLEIGH_MEDIAN = float(np.sqrt(2.0 * np.log(2.0)))
#: Rounds of reweighting (robust loss) and of rejection (outliers) before giving up on a fixed point.
ROBUST_ROUNDS = 20
OUTLIER_ROUNDS = 10
#: Where the reweighting has settled: no weight moves by more than this.
WEIGHT_TOLERANCE = 1e-6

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
    """

    obs: Observations
    options: CalibrationOptions
    pts: StackedPoints
    free_names: list[str]
    principal_point_held: bool
    warnings: list[str] = field(default_factory=list)

    @property
    def n_views(self) -> int:
        return len(self.obs.views)


@dataclass
class Seed:
    """The closed form's answer: the start of the refinement, and what the result reports of it.

    Attributes:
        g: (11,) global parameters (GLOBAL_NAMES); poses: (n, 6) rows (rvec, tvec).
        closed: {"K": (3, 3), "distortion": {name: value}}: K from V b = 0, the distortion from the
            first linear estimate.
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
    """

    result: RefineResult
    param: Parametrisation
    weights: np.ndarray
    rejected: np.ndarray

    @property
    def inlier(self) -> np.ndarray:
        return self.weights.astype(bool) & ~self.rejected


def stack(obs: Observations) -> StackedPoints:
    """All views' points in one (padded) StackedPoints, view by view."""
    board = obs.board.object_points
    return StackedPoints.from_views([board[v.point_ids] for v in obs.views], [v.image_points for v in obs.views])


def _report(progress: Progress | None, stage: str, fraction: float) -> None:
    if progress is not None:
        progress(stage, fraction)


# ---- the stages -----------------------------------------------------------------------------------

def prepare(obs: Observations, options: CalibrationOptions) -> Problem:
    """Check the input and the options, stack the points, and decide which parameters are free.

    One view cannot fix the principal point: it is then held at the image centre, with a warning.
    """
    options.check()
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
    if options.free_skew:
        names.insert(2, "skew")
    if held:
        names = [n for n in names if n not in ("cx", "cy")]
    names += list(MODELS[options.model])
    free = [n for n in GLOBAL_NAMES if n in names and n not in options.fixed]
    return Problem(obs, options, stack(obs), free, held, warnings)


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
    """Steps 1-2: per-view homographies, K from V b = 0, each view's pose (Zhang section 3.1)."""
    pts = problem.pts
    shape = (pts.n_views, pts.per_view)
    homographies = homography.estimate_batch(
        pts.board.reshape(*shape, 2), pts.image.reshape(*shape, 2), pts.valid.reshape(shape),
        [v.name for v in problem.obs.views],
    )
    K0 = _closed_form_intrinsics(problem, homographies)
    return K0, closed_form.extrinsics(K0, homographies)


def _fisheye_start(problem: Problem) -> tuple[np.ndarray, np.ndarray]:
    """The equidistant lens that best explains the views' rays, and their poses (fisheye_init.py)."""
    fixed = problem.options.fixed
    W, H = problem.obs.image_size
    centre = np.array([fixed.get("cx", (W - 1) / 2.0), fixed.get("cy", (H - 1) / 2.0)])
    aspect = fixed["fx"] / fixed["fy"] if {"fx", "fy"} <= set(fixed) else 1.0
    f = fixed.get("fx", fixed["fy"] * aspect if "fy" in fixed else None)
    K0, poses, _ = fisheye_init.equidistant_start(problem.pts, (W, H), centre, f, aspect)
    return _fixed_intrinsics(problem, K0), poses


def seed(problem: Problem) -> Seed:
    """Steps 1-3: homographies, the closed form, and the distortion estimate alternated with the poses.

    Zhang's technical report, section 3.3: estimate the distortion linearly, refine the other parameters
    with it held (eq. (10)), and alternate `options.alternations` times. The fisheye model starts from
    an equidistant lens instead of the closed form (`_fisheye_start`); the alternation is the same.
    """
    pts, options = problem.pts, problem.options
    model = options.model
    K0, poses = _fisheye_start(problem) if family(model) == FISHEYE else _pinhole_start(problem)
    coefficient_names = model_names(options.model)
    free_coefficients = [n for n in coefficient_names if n not in options.fixed]
    full = full_vector(options.model, {n: options.fixed[n] for n in coefficient_names if n in options.fixed})
    g = global_vector(K0, full)
    closed = None
    if free_coefficients:
        non_distortion = [n for n in problem.free_names if n not in FULL_ORDER]
        for _ in range(options.alternations):
            K, full = split_global(g)
            full = estimate_linear(K, poses, pts, free_coefficients, full, model)
            if closed is None:
                closed = {"K": K0.copy(), "distortion": as_dict(options.model, full)}
            g = global_vector(K, full)
            # The distortion just estimated is held: only the intrinsics and poses move.
            held = make_parametrisation(g, non_distortion, options.fix_aspect, model)
            # Only a better start for the full refinement: a loose tolerance is enough.
            step = levenberg_marquardt(g, poses, pts, held, max_iterations=3, relative_tolerance=1e-6,
                                       raise_on_limit=False)
            g, poses = step.g, step.poses
        K, full = split_global(g)
        g = global_vector(K, estimate_linear(K, poses, pts, free_coefficients, full, model))
    if closed is None:
        closed = {"K": K0.copy(), "distortion": as_dict(options.model, full)}
    return Seed(g, poses, closed)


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
    result = levenberg_marquardt(start.g, start.poses, problem.pts, param)
    weights = problem.pts.valid.astype(float)
    return Fit(result, param, weights, np.zeros(len(weights), dtype=bool))


def robust_weights(norms: np.ndarray, loss: str, scale: float) -> np.ndarray:
    """IRLS weights of the loss on the error norm: Huber (quadratic to `scale`, then linear) or Cauchy."""
    if loss == "huber":
        return np.where(norms <= scale, 1.0, scale / np.maximum(norms, 1e-300))
    return 1.0 / (1.0 + (norms / scale) ** 2)


def robust_pass(problem: Problem, fit: Fit) -> Fit:
    """With a robust loss: refit with iteratively reweighted least squares until the weights settle.

    The loss bends at `robust_scale_px`, or at 2 sigma with sigma from the median error of the plain fit.
    """
    options, pts = problem.options, problem.pts
    if not options.robust:
        return fit
    result, weights = fit.result, fit.weights
    norms = np.linalg.norm(result.residuals[pts.valid], axis=1)
    scale = options.robust_scale_px or 2.0 * np.median(norms) / RAYLEIGH_MEDIAN
    for _ in range(ROBUST_ROUNDS):
        new_weights = pts.valid * robust_weights(np.linalg.norm(result.residuals, axis=1), options.robust, scale)
        settled = np.max(np.abs(new_weights - weights)) < WEIGHT_TOLERANCE
        weights = new_weights
        if settled:
            break
        result = levenberg_marquardt(result.g, result.poses, pts, fit.param, weights=weights)
    return Fit(result, fit.param, weights, fit.rejected)


def outlier_pass(problem: Problem, fit: Fit) -> Fit:
    """Drop points beyond `options.rejection_sigma` and refit, until none is dropped."""
    threshold = problem.options.rejection_sigma
    if not threshold:
        return fit
    pts = problem.pts
    result, weights, rejected = fit.result, fit.weights, fit.rejected.copy()
    for _ in range(OUTLIER_ROUNDS):
        norms = np.linalg.norm(result.residuals, axis=1)
        sigma = np.median(norms[pts.valid & ~rejected]) / RAYLEIGH_MEDIAN
        newly = pts.valid & ~rejected & (norms > threshold * sigma)
        if not newly.any():
            break
        rejected |= newly
        _check_enough_inliers(problem, rejected)
        weights = np.where(rejected, 0.0, weights)
        result = levenberg_marquardt(result.g, result.poses, pts, fit.param, weights=weights)
    return Fit(result, fit.param, weights, rejected)


def _check_enough_inliers(problem: Problem, rejected: np.ndarray) -> None:
    pts = problem.pts
    for i, view in enumerate(problem.obs.views):
        sl = pts.view_slice(i)
        keep = ~rejected[sl]
        if keep.sum() < MIN_POINTS_PER_VIEW or collinear(pts.board[sl][keep]):
            raise NotEnoughDataError(
                f"outlier rejection left view {view.name!r} with {int(keep.sum())} usable points; "
                "drop that view or raise the outlier threshold"
            )


def measure_uncertainty(problem: Problem, fit: Fit) -> uncertainty.Uncertainty:
    """Standard deviations of every free parameter and pose; raises on undetermined parameters."""
    inlier = problem.pts.valid & ~fit.rejected
    stats = uncertainty.estimate(fit.result, fit.param, fit.weights, inlier, problem.n_views)
    problem.warnings.extend(stats.warnings)
    return stats


def _view_results(problem: Problem, fit: Fit, stats: uncertainty.Uncertainty) -> list[ViewResult]:
    pts, result = problem.pts, fit.result
    inlier = pts.valid & ~fit.rejected
    errors2 = np.einsum("ni,ni->n", result.residuals, result.residuals)
    views = []
    for i, view in enumerate(problem.obs.views):
        sl = pts.view_slice(i)
        keep = inlier[sl]
        views.append(ViewResult(
            name=view.name,
            rvec=result.poses[i, :3].copy(),
            tvec=result.poses[i, 3:].copy(),
            rms_px=float(np.sqrt(errors2[sl][keep].mean())),
            point_ids=view.point_ids.copy(),
            residuals=-result.residuals[sl],
            inlier=keep.copy(),
            pose_std=stats.pose_std[i],
        ))
    return views


def _view_warnings(problem: Problem, views: list[ViewResult]) -> None:
    """A view far worse than the others, and too few views."""
    n = problem.n_views
    median_view_rms = float(np.median([v.rms_px for v in views]))
    for v in views:
        if n >= 3 and v.rms_px > 3.0 * median_view_rms and v.rms_px > 0.5:
            problem.warnings.append(
                f"view {v.name!r} has an RMS of {v.rms_px:.2f} px, over 3 times the median: check it "
                "(motion blur, a mis-detected corner, a moving board) or drop it"
            )
    if n < 3:
        problem.warnings.append(f"only {n} view(s): the estimate is weak; 10 to 20 photos at varied angles are better")


def pack(problem: Problem, fit: Fit, stats: uncertainty.Uncertainty, start: Seed) -> Calibration:
    """The Calibration: parameters, per-view results, what was dropped, and every warning."""
    pts, options, result = problem.pts, problem.options, fit.result
    views = _view_results(problem, fit, stats)
    rejected = [
        (problem.obs.views[pts.view[j]].name,
         int(problem.obs.views[pts.view[j]].point_ids[j - pts.view[j] * pts.per_view]))
        for j in np.flatnonzero(fit.rejected)
    ]
    if rejected:
        problem.warnings.append(
            f"{len(rejected)} point(s) beyond {options.rejection_sigma:g} sigma were dropped as outliers")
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
        std=stats.std,
        views=views,
        closed_form=start.closed,
        theta_deg=float(np.degrees(np.arctan2(K[0, 0], K[0, 1]))) if options.free_skew else None,
        iterations=result.iterations,
        termination=result.termination,
        rejected=rejected,
        warnings=problem.warnings,
        options=options.to_json(),
    )


def calibrate(
    obs: Observations,
    options: CalibrationOptions | None = None,
    progress: Progress | None = None,
) -> Calibration:
    """Calibrate a camera from the observations of a planar board (Zhang 2000).

    Args:
        obs: image size, board and per-view image points.
        options: model and constraints; CalibrationOptions() when None.
        progress: called as progress(stage, fraction in 0..1) between stages.
    Returns:
        the Calibration, with the closed-form values, standard deviations and per-point residuals.
    Raises:
        CalibrationError (InputError, NotEnoughDataError, DegenerateGeometryError, ConvergenceError)
        with a sentence for the user.
    """
    problem = prepare(obs, options or CalibrationOptions())
    _report(progress, "closed form", 0.0)
    start = seed(problem)
    _report(progress, "refinement", 0.4)
    fit = outlier_pass(problem, robust_pass(problem, refine(problem, start)))
    _report(progress, "uncertainty", 0.9)
    stats = measure_uncertainty(problem, fit)
    _report(progress, "done", 1.0)
    return pack(problem, fit, stats, start)


__all__ = ["CalibrationOptions", "calibrate", "parse_fixed", "stack", "ROBUST_LOSSES", "FULL_ORDER"]
