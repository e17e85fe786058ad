"""Zhang's method end to end: homographies, closed form, distortion, maximum-likelihood refinement.

`calibrate(observations, options)` is the one entry point. Each step lives in its own module:
homography.py (step 1), closed_form.py (step 2), distortion_estimate.py (step 3), refine.py (step 4),
uncertainty.py (standard deviations and the conditioning check).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Callable

import numpy as np

from . import closed_form, homography, uncertainty
from .camera_model import GLOBAL_NAMES, StackedPoints, global_vector, split_global
from .distortion import FULL_ORDER, MODELS, as_dict, full_vector, model_names
from .distortion_estimate import estimate_linear
from .errors import CalibrationError, InputError, NotEnoughDataError
from .projection import board_to_3d
from .refine import levenberg_marquardt, make_parametrisation
from .types import Calibration, Observations, ViewResult
from .validation import MIN_POINTS_PER_VIEW, check_observations, collinear

INTRINSIC_NAMES = ("fx", "fy", "skew", "cx", "cy")
#: where each intrinsic sits in K
K_ENTRY = {"fx": (0, 0), "fy": (1, 1), "skew": (0, 1), "cx": (0, 2), "cy": (1, 2)}
ROBUST_LOSSES = ("huber", "cauchy")
#: Median of the norm of a 2-D Gaussian error with unit standard deviation per axis (Rayleigh median).
RAYLEIGH_MEDIAN = float(np.sqrt(2.0 * np.log(2.0)))

Progress = Callable[[str, float], None]


@dataclass
class CalibrationOptions:
    """How to calibrate.

    Attributes:
        model: distortion model, one of distortion.MODELS.
        free_skew: estimate the skew (Blender cameras cannot show it); fixed at 0 otherwise.
        fix_aspect: fx = fy.
        fix_principal_point: hold (cx, cy) at the image centre ((W-1)/2, (H-1)/2).
        fixed: {name: value} for any parameter held at a value (fx, fy, skew, cx, cy, or a coefficient
            of the model, e.g. {"k3": 0.0}).
        robust: None, "huber" or "cauchy": a robust loss on each point's error norm.
        robust_scale_px: where the robust loss bends, pixels; None takes 2 sigma, sigma estimated from the
            median error of a plain fit.
        outlier_sigma: drop points whose error exceeds this many sigma and refit, until none is dropped.
        alternations: rounds of distortion estimate / pose refinement in the closed form (Zhang's
            technical report, section 3.3).
    """

    model: str = "brown"
    free_skew: bool = False
    fix_aspect: bool = False
    fix_principal_point: bool = False
    fixed: dict[str, float] = field(default_factory=dict)
    robust: str | None = None
    robust_scale_px: float | None = None
    outlier_sigma: float | None = None
    alternations: int = 2

    def check(self) -> None:
        names = model_names(self.model)
        allowed = set(INTRINSIC_NAMES) | set(names)
        unknown = set(self.fixed) - allowed
        if unknown:
            raise InputError(
                f"cannot fix {', '.join(sorted(unknown))}: model {self.model!r} has "
                f"{', '.join(INTRINSIC_NAMES + names)}"
            )
        for name, value in self.fixed.items():
            if not np.isfinite(value):
                raise InputError(f"the value fixed for {name} must be a finite number, not {value}")
        if "skew" in self.fixed and self.free_skew:
            raise InputError("the skew cannot be both free (--free-skew) and fixed at a value")
        if self.fix_aspect and ({"fx", "fy"} & set(self.fixed)):
            raise InputError("with a fixed aspect (fx = fy), fix neither fx nor fy on its own")
        if self.fix_principal_point and ({"cx", "cy"} & set(self.fixed)):
            raise InputError("--fix-principal-point holds cx, cy at the image centre; do not also fix them")
        if self.robust is not None and self.robust not in ROBUST_LOSSES:
            raise InputError(f"unknown robust loss {self.robust!r}; choose {' or '.join(ROBUST_LOSSES)}")
        if self.robust_scale_px is not None and not self.robust_scale_px > 0:
            raise InputError("the robust scale must be a positive number of pixels")
        if self.outlier_sigma is not None and not self.outlier_sigma > 1.0:
            raise InputError("outlier rejection needs a threshold above 1 sigma (3 to 5 is usual)")


def parse_fixed(items) -> dict[str, float]:
    """{name: value} from "k3=0, p1=0" or ["k3=0", "p1=0"]: how the CLI and the panel fix parameters."""
    if isinstance(items, str):
        items = items.replace(";", ",").split(",")
    fixed = {}
    for item in items:
        if not item.strip():
            continue
        name, sep, value = item.partition("=")
        try:
            if not sep:
                raise ValueError
            fixed[name.strip()] = float(value)
        except ValueError:
            raise InputError(f"fix parameters as NAME=VALUE, e.g. k3=0; got {item.strip()!r}") from None
    return fixed


def stack(obs: Observations) -> StackedPoints:
    """All views' points in one (padded) StackedPoints, view by view."""
    board = obs.board.object_points
    return StackedPoints.from_views([board[v.point_ids] for v in obs.views], [v.image_points for v in obs.views])


def _report(progress: Progress | None, stage: str, fraction: float) -> None:
    if progress is not None:
        progress(stage, fraction)


def _free_global_names(options: CalibrationOptions) -> list[str]:
    names = ["fx", "fy", "cx", "cy"]
    if options.free_skew:
        names.insert(2, "skew")
    if options.fix_principal_point:
        names = [n for n in names if n not in ("cx", "cy")]
    names += list(MODELS[options.model])
    return [n for n in GLOBAL_NAMES if n in names and n not in options.fixed]


def _closed_form_intrinsics(obs: Observations, homographies, options: CalibrationOptions, warnings):
    n = len(homographies)
    W, H = obs.image_size
    centre = np.array([(W - 1) / 2.0, (H - 1) / 2.0])
    if options.free_skew and n < 3:
        raise NotEnoughDataError(
            f"a free skew needs at least 3 views, and there {'is' if n == 1 else 'are'} {n}; "
            "add photos or keep the skew fixed at 0"
        )
    principal_point_known = options.fix_principal_point or n == 1
    if n == 1 and not options.fix_principal_point:
        warnings.append(
            "one view cannot fix the principal point: it was held at the image centre; add photos"
        )
    zero_skew = not options.free_skew and (n <= 2 or principal_point_known)
    K, _ = closed_form.intrinsics(
        homographies, obs.image_size, zero_skew=zero_skew, principal_point=centre if principal_point_known else None
    )
    if not options.free_skew:
        K[0, 1] = 0.0
    if options.fix_aspect:
        K[0, 0] = K[1, 1] = np.sqrt(K[0, 0] * K[1, 1])
    if principal_point_known:
        K[:2, 2] = centre
    return K, principal_point_known


def _robust_weights(norms: np.ndarray, loss: str, scale: float) -> np.ndarray:
    """IRLS weights of the loss on the error norm: Huber (quadratic to `scale`, then linear) or Cauchy."""
    if loss == "huber":
        return np.where(norms <= scale, 1.0, scale / np.maximum(norms, 1e-300))
    return 1.0 / (1.0 + (norms / scale) ** 2)


def calibrate(
    obs: Observations,
    options: CalibrationOptions | None = None,
    progress: Progress | None = None,
) -> Calibration:
    """Calibrate a camera from the observations of a planar board (Zhang 2000).

    Args:
        obs: image size, board and per-view image points.
        options: model and constraints; CalibrationOptions() when None.
        progress: called as progress(stage, fraction in 0..1) between steps.
    Returns:
        the Calibration, with the closed-form values, standard deviations and per-point residuals.
    Raises:
        CalibrationError (InputError, NotEnoughDataError, DegenerateGeometryError, ConvergenceError)
        with a sentence for the user.
    """
    options = options or CalibrationOptions()
    options.check()
    check_observations(obs)
    warnings: list[str] = []
    n_views = len(obs.views)

    _report(progress, "homographies", 0.0)
    pts = stack(obs)
    shape = (pts.n_views, pts.per_view)
    homographies = homography.estimate_batch(
        pts.board.reshape(*shape, 2), pts.image.reshape(*shape, 2), pts.valid.reshape(shape),
        [v.name for v in obs.views],
    )

    _report(progress, "closed form", 0.2)
    K0, pp_fixed = _closed_form_intrinsics(obs, homographies, options, warnings)
    for name, value in options.fixed.items():
        if name in INTRINSIC_NAMES:
            K0[K_ENTRY[name]] = value
    poses = closed_form.extrinsics(K0, homographies)

    coefficient_names = model_names(options.model)
    free_coefficients = [n for n in coefficient_names if n not in options.fixed]
    full = full_vector(options.model, {n: options.fixed[n] for n in coefficient_names if n in options.fixed})
    free_names = _free_global_names(options)
    if pp_fixed:
        free_names = [n for n in free_names if n not in ("cx", "cy")]
    closed = None
    g = global_vector(K0, full)
    if free_coefficients:
        # Zhang's technical report, section 3.3: estimate the distortion linearly, then refine the other
        # parameters with it held (eq. (10)), and alternate.
        held = make_parametrisation(g, [n for n in free_names if n not in FULL_ORDER], options.fix_aspect)
        for _ in range(options.alternations):
            K, full = split_global(g)
            full = estimate_linear(K, poses, pts, free_coefficients, full)
            if closed is None:
                closed = {"K": K0.copy(), "distortion": as_dict(options.model, full)}
            g = global_vector(K, full)
            held.g_fixed[5:] = full
            # Only a better start for the full refinement: a loose tolerance is enough.
            step = levenberg_marquardt(
                g, poses, pts, held, max_iterations=3, relative_tolerance=1e-6, raise_on_limit=False
            )
            g, poses = step.g, step.poses
        K, full = split_global(g)
        g = global_vector(K, estimate_linear(K, poses, pts, free_coefficients, full))
    if closed is None:
        closed = {"K": K0.copy(), "distortion": as_dict(options.model, full)}

    _report(progress, "refinement", 0.4)
    param = make_parametrisation(g, free_names, tie_aspect=options.fix_aspect)
    n_params = len(param.names) + 6 * n_views
    n_points = int(pts.valid.sum())
    if 2 * n_points <= n_params:
        raise NotEnoughDataError(
            f"{n_points} points give {2 * n_points} equations for {n_params} unknowns; "
            "add views or points, or fix parameters"
        )
    weights = pts.valid.astype(float)
    result = levenberg_marquardt(g, poses, pts, param)

    if options.robust:
        norms = np.linalg.norm(result.residuals[pts.valid], axis=1)
        scale = options.robust_scale_px or 2.0 * np.median(norms) / RAYLEIGH_MEDIAN
        for _ in range(20):
            new_weights = pts.valid * _robust_weights(
                np.linalg.norm(result.residuals, axis=1), options.robust, scale
            )
            converged = np.max(np.abs(new_weights - weights)) < 1e-6
            weights = new_weights
            if converged:
                break
            result = levenberg_marquardt(result.g, result.poses, pts, param, weights=weights)

    rejected_mask = np.zeros(len(pts.image), dtype=bool)
    if options.outlier_sigma:
        for _ in range(10):
            norms = np.linalg.norm(result.residuals, axis=1)
            sigma = np.median(norms[pts.valid & ~rejected_mask]) / RAYLEIGH_MEDIAN
            newly = pts.valid & ~rejected_mask & (norms > options.outlier_sigma * sigma)
            if not newly.any():
                break
            rejected_mask |= newly
            _check_enough_inliers(obs, pts, rejected_mask)
            weights = np.where(rejected_mask, 0.0, weights)
            result = levenberg_marquardt(result.g, result.poses, pts, param, weights=weights)

    _report(progress, "uncertainty", 0.9)
    inlier = pts.valid & ~rejected_mask
    stats = uncertainty.estimate(result, param, weights, inlier, n_views)
    warnings.extend(stats.warnings)

    K, full = split_global(result.g)
    errors2 = np.einsum("ni,ni->n", result.residuals, result.residuals)
    views = []
    for i, view in enumerate(obs.views):
        sl = pts.view_slice(i)
        keep = inlier[sl]
        views.append(
            ViewResult(
                name=view.name,
                rvec=result.poses[i, :3].copy(),
                tvec=result.poses[i, 3:].copy(),
                rms_px=float(np.sqrt(errors2[sl][keep].mean())),
                point_ids=view.point_ids.copy(),
                residuals=-result.residuals[sl],
                inlier=keep.copy(),
                pose_std=stats.pose_std[i],
            )
        )
    rejected = [
        (obs.views[pts.view[j]].name, int(obs.views[pts.view[j]].point_ids[j - pts.view[j] * pts.per_view]))
        for j in np.flatnonzero(rejected_mask)
    ]
    if rejected:
        warnings.append(f"{len(rejected)} point(s) beyond {options.outlier_sigma:g} sigma were dropped as outliers")
    rms_all = float(np.sqrt(errors2[inlier].mean()))
    median_view_rms = float(np.median([v.rms_px for v in views]))
    for v in views:
        if n_views >= 3 and v.rms_px > 3.0 * median_view_rms and v.rms_px > 0.5:
            warnings.append(
                f"view {v.name!r} has an RMS of {v.rms_px:.2f} px, over 3 times the median: check it "
                "(motion blur, a mis-detected corner, a moving board) or drop it"
            )
    if n_views < 3:
        warnings.append(f"only {n_views} view(s): the estimate is weak; 10 to 20 photos at varied angles are better")
    theta = float(np.degrees(np.arctan2(K[0, 0], K[0, 1]))) if options.free_skew else None
    _report(progress, "done", 1.0)
    return Calibration(
        image_size=tuple(int(x) for x in obs.image_size),
        model=options.model,
        K=K,
        distortion=as_dict(options.model, full),
        board=obs.board,
        rms_px=rms_all,
        std=stats.std,
        views=views,
        closed_form=closed,
        theta_deg=theta,
        iterations=result.iterations,
        termination=result.termination,
        rejected=rejected,
        warnings=warnings,
        options=asdict(options),
    )


def _check_enough_inliers(obs: Observations, pts: StackedPoints, rejected: np.ndarray) -> None:
    for i, view in enumerate(obs.views):
        sl = pts.view_slice(i)
        keep = ~rejected[sl]
        if keep.sum() < MIN_POINTS_PER_VIEW or collinear(pts.board[sl][keep]):
            raise NotEnoughDataError(
                f"outlier rejection left view {view.name!r} with {int(keep.sum())} usable points; "
                "drop that view or raise the outlier threshold"
            )


__all__ = ["CalibrationOptions", "calibrate", "stack", "FULL_ORDER"]
