"""Repeatability: the photos split in two halves, each calibrated on its own, and compared.

A standard deviation is a promise about repeatability: shoot the board again, and the lens moves by
about that much. The split-half check keeps it honestly, with the user's own photos: the even and the
odd photos (in their order, so each half spans the whole shoot) are calibrated apart with the same
model and options, each starting from the full solution and with each point weighed as the full
calibration weighed it (by its detected precision and the same s_0, core/solve/point_weights.py), and
their two lenses are compared with what
the result states. For a half, that is its pixel-noise covariance with each parameter widened as the
full calibration widened it (core/trust/view_jackknife.py; the full set's views, twice as many, are
the better judge of how far they disagree):

- **parameter by parameter**: the difference of each intrinsic and coefficient over the halves'
  combined stated sigma, sqrt(s_a^2 + s_b^2): about 1 for a repeatable lens, rarely over 3;
- **as pixels**: over the region both halves covered (the overlap of their corners' convex hulls), on
  the quality grid (thinned), the rays the full lens maps there are projected through both halves'
  lenses, with the small camera rotation that best re-aligns them removed (as for the aligned std,
  core/trust/quality.py). The difference d(p) is set beside what the halves' stated covariances
  predict for it, M_a C_a M_a^T + M_b C_b M_b^T with M a lens's aligned Jacobian. The headline is the
  **ratio** sqrt(mean |d|^2 / mean trace): about 1 when the stated uncertainty is right.

The ratio rests mostly on one direction of the lens (the effective number of directions, nu, is
about 1), so chance alone takes it to 2.5 in 1% of shoots: a ratio above both RATIO_WARNING and that
chance level (`chance_ratio`), or a parameter beyond SIGMAS_WARNING, means the lens moves more between
two halves of one shoot than the numbers say it can: a warning, with its likely causes, and the advice
to reshoot. The same comparison with the halves' pixel-noise covariance alone is kept beside it, to
show what the views' own disagreement adds.
"""
from __future__ import annotations

import numpy as np

from ..errors import CalibrationError
from ..lens.camera_model import GLOBAL_NAMES, global_vector, project_camera_points
from ..lens.distortion import full_vector
from ..lens.observed_hull import inside_hull
from ..options import CalibrationOptions
from ..rotation import rodrigues_to_matrix
from ..solve import point_weights, stages
from ..types import Calibration, Observations
from . import uncertainty
from .model_choice import candidate_options
from ..solve.refine import RefineResult, levenberg_marquardt, make_parametrisation
from .quality import aligned, aligning_operator, grid, grid_step, rays, rotation_jacobian
from .view_jackknife import LIKELY_CAUSES, chi2_ratio_quantile

#: Each half needs at least this many views: fewer calibrate too loosely to compare.
MIN_HALF_VIEWS = 4
#: Many-view sets (a clip) are compared on this many views at most, evenly spread (a fixed choice).
MAX_VIEWS = 120
#: Refinement iterations of a half, started from the full solution ...
HALF_ITERATIONS = 30
#: ... with this Levenberg-Marquardt damping at first (a share of the normal equations' diagonal): the
#: full solution is close, so the first steps are almost Gauss-Newton's, where the refinement's usual
#: start (1e-4) holds back the lens's ill-determined directions for the first few iterations ...
HALF_DAMPING = 1e-8
#: ... until the cost falls by less than this share an iteration: the check's figures then stand within
#: about 1e-4 of their own values of where a refinement to the last bit puts them (the sample photos,
#: bench/process.py's 150 views).
HALF_TOLERANCE = 1e-10
#: ... or, at an accepted point, when the Gauss-Newton step from it would lower the cost by less than
#: this share by the normal equations' own model (refine.predicted_decrease, which matches the step's
#: measured decrease to a few per cent so close to the solution): the point is final without one more
#: projection of the half. What is left then moves a parameter by at most sqrt(share x degrees of
#: freedom) of its sigma: 1e-3 sigma for 100,000 residuals. At bench/process.py's 150 views each half
#: stops after two iterations instead of three (1e-13 of its cost left), the figures within 1e-4 of
#: their sigma of before.
HALF_PREDICTED = 1e-11
#: The projection difference is compared on the quality grid thinned by this factor each way: a mean
#: over the region needs fewer points than a map.
GRID_THINNING = 2
#: The pixel ratio above which the stated uncertainty is said to be too small.
RATIO_WARNING = 2.0
#: A parameter whose halves differ by more than this many combined sigmas is named.
SIGMAS_WARNING = 3.0
#: What to do about a lens that does not repeat, for the advice.
RESHOOT = ("the even and the odd photos disagree more than their stated uncertainty allows: reshoot with the "
           "board flat and rigid (printed on or glued to glass, aluminium or foam board), still in each photo (on a "
           "stand, or with a timer), sharp and evenly lit, the focus and zoom locked, at varied angles; or try "
           "another --model")


def split_halves(n: int) -> tuple[np.ndarray, np.ndarray]:
    """The views of each half: every other one of at most MAX_VIEWS, evenly spread over all `n`."""
    chosen = np.unique(np.linspace(0, n - 1, MAX_VIEWS).round().astype(int)) if n > MAX_VIEWS else np.arange(n)
    return chosen[0::2], chosen[1::2]


def _fit_half(obs: Observations, cal: Calibration, options: CalibrationOptions, indices: np.ndarray,
              full: RefineResult | None = None):
    """(g (11,), pixel-noise Uncertainty) of the views `indices`, refined from the full solution;
    `full`: the full calibration's final refinement, whose linearisation at that solution is the
    half's start where it is of the same points, parameters and weights (`_start_from`)."""
    half = Observations(obs.image_size, obs.board, [obs.views[i] for i in indices])
    problem = stages.prepare(half, options, checked=True)  # views of `obs`, checked when `cal` was made
    g = global_vector(np.asarray(cal.K, float), full_vector(cal.model, cal.distortion))
    poses = np.array([np.concatenate([cal.views[i].rvec, cal.views[i].tvec]) for i in indices])
    problem.point_weights = full_fit_weights(problem, cal)
    start = _start_from(full, problem, g, poses, indices) if problem.point_weights is None else None
    fit = stages.robust_pass(problem, refine_from(problem, g, poses, start))
    if options.rejection_sigma:  # without rejection the outlier pass only names suspects: not needed here
        fit = stages.outlier_pass(problem, fit)
    stages.check_fit(problem, fit)
    inlier = problem.pts.valid & ~fit.rejected
    return fit.result.g, uncertainty.estimate(fit.result, fit.param, fit.weights, inlier, problem.n_views, poses=False)


def full_fit_weights(problem: stages.Problem, cal: Calibration) -> np.ndarray | None:
    """(S,) the weights the full calibration gave the half's points, or None where it weighed none:
    each point by its detected precision with the full fit's s_0 (stages.refine), scaled to a median of
    1 over the half (a common factor, which moves neither the fit nor its covariance)."""
    noise = (cal.quality or {}).get("corner_noise") or {}
    if problem.point_std is None or not problem.options.weigh_points or not noise.get("weighted"):
        return None
    return point_weights.weights(problem.point_std, problem.pts.valid, float(noise.get("unexplained_px", 0.0)))


def _start_from(full: RefineResult | None, problem: stages.Problem, g: np.ndarray, poses: np.ndarray,
                indices: np.ndarray) -> tuple | None:
    """The half's (cost, residuals, blocks) at the full solution (g, poses) taken from the full
    refinement's linearisation there (RefineResult.linearised), or None where that is not of the same
    thing: another solution, other free parameters, another padding, or other weights than the half's
    (every real point 1: a robust loss, rejected points or point weights make them differ)."""
    if full is None or full.linearised is None:
        return None
    pts, param, sqrt_w, blocks = full.linearised
    half = problem.pts
    m = pts.per_view
    mine = make_parametrisation(g, problem.free_names, tie_aspect=problem.options.fix_aspect,
                                model=problem.options.model)
    if not (m == half.per_view and np.array_equal(full.g, g) and np.array_equal(full.poses[indices], poses)
            and mine.names == param.names and param.model == mine.model
            and np.array_equal(mine.columns, param.columns) and np.array_equal(mine.g_fixed, param.g_fixed)):
        return None
    slots = (indices[:, None] * m + np.arange(m)).reshape(-1)
    if not (np.array_equal(pts.board[slots], half.board) and np.array_equal(pts.image[slots], half.image)
            and np.array_equal(pts.valid[slots], half.valid) and np.all(sqrt_w[slots] == half.valid)):
        return None
    residuals = full.residuals[slots]
    weighted = residuals * sqrt_w[slots, None]
    return float(np.einsum("ij,ij->", weighted, weighted)), residuals, tuple(b[indices] for b in blocks)


def refine_from(problem: stages.Problem, g: np.ndarray, poses: np.ndarray, start: tuple | None = None) -> stages.Fit:
    """The half's refinement from the full solution: nearly Gauss-Newton's steps from it (HALF_DAMPING),
    to a tolerance far below the halves' own uncertainty (HALF_TOLERANCE, HALF_PREDICTED), each point
    weighed by `problem.point_weights` (None: all alike); `start`: its (cost, residuals, blocks)
    there, if known (`_start_from`)."""
    weights = problem.pts.valid.astype(float) if problem.point_weights is None else problem.point_weights
    param = make_parametrisation(g, problem.free_names, tie_aspect=problem.options.fix_aspect,
                                 model=problem.options.model)
    result = levenberg_marquardt(g, poses, problem.pts, param, max_iterations=HALF_ITERATIONS,
                                 relative_tolerance=HALF_TOLERANCE, raise_on_limit=False, damping=HALF_DAMPING,
                                 predicted_tolerance=HALF_PREDICTED, start=start,
                                 weights=problem.point_weights)
    return stages.Fit(result, param, weights, np.zeros(len(problem.pts.valid), bool))


def stated_factors(cal: Calibration) -> np.ndarray:
    """(11,) per global parameter (GLOBAL_NAMES), the full calibration's std over its pixel-noise std:
    how much wider than pixel noise it states each parameter is (1 where the views agreed)."""
    noise = ((cal.quality or {}).get("view_agreement") or {}).get("std_pixel_noise") or {}
    return np.array([cal.std[n] / noise[n] if noise.get(n) and n in cal.std else 1.0 for n in GLOBAL_NAMES])


def align_rotation(g: np.ndarray, points: np.ndarray, target: np.ndarray, model: str, rounds: int = 5) -> np.ndarray:
    """(3,) the small camera rotation w that best maps the lens g's image of `points` (N, 3), turned by
    w, onto `target` (N, 2) pixels: Gauss-Newton on the rotation alone."""
    w = np.zeros(3)
    for _ in range(rounds):
        turned = points @ rodrigues_to_matrix(w).T
        uv, _, d_point = project_camera_points(g, turned, model=model, by_g=False)
        J = rotation_jacobian(d_point, turned).reshape(-1, 3)
        w = w - np.linalg.lstsq(J, (uv - target).reshape(-1), rcond=None)[0]
    return w


def projection_difference(cal: Calibration, corners: list[np.ndarray], lenses: list[tuple]) -> dict | None:
    """The aligned projection difference of two lenses over the region both covered, beside what their
    covariances predict for it (module docstring); None when they share no region.

    Args:
        cal: the full calibration: its grid, and its lens's rays at the grid's pixels.
        corners: per lens, (N, 2) the corners it was calibrated on (their hull is its region).
        lenses: per lens, (g (11,), model, covariance (11, 11), pixel-noise covariance (11, 11)).
    """
    _, _, xs, ys = grid(cal.image_size, GRID_THINNING * grid_step(cal.image_size))
    X, Y = np.meshgrid(xs, ys)
    pixels = np.column_stack([X.ravel(), Y.ravel()])
    points, ok = rays(cal, pixels)
    both = ok & inside_hull(corners[0], pixels) & inside_hull(corners[1], pixels)
    if both.sum() < 3:
        return None
    region = points[both]
    aligned_jacobians = []
    for g, model, _, _ in lenses:  # each lens's aligned Jacobian M over the region
        _, d_g, d_point = project_camera_points(g, region, model=model)
        d_rotation = rotation_jacobian(d_point, region)
        aligned_jacobians.append(aligned(d_g, d_rotation, aligning_operator(d_g, d_rotation)))
    (g_a, model_a, _, _), (g_b, model_b, _, _) = lenses
    uv_a = project_camera_points(g_a, region, model=model_a, by_g=False)[0]
    w = align_rotation(g_b, region, uv_a, model_b)
    uv_b = project_camera_points(g_b, region @ rodrigues_to_matrix(w).T, model=model_b, by_g=False)[0]
    apart = np.linalg.norm(uv_a - uv_b, axis=1)

    def spread(slot: int) -> np.ndarray:  # (N, 2, 2) the predicted covariance of d at each point
        # M C M^T point by point, as two batched products (one three-operand einsum loops over all five)
        return sum((M @ lens[slot]) @ np.transpose(M, (0, 2, 1)) for M, lens in zip(aligned_jacobians, lenses))

    stated, noise = spread(2), spread(3)
    expected = np.sqrt(np.maximum(np.trace(stated, axis1=1, axis2=2), 0.0))  # the RMS length of d
    expected_noise = np.sqrt(np.maximum(np.trace(noise, axis1=1, axis2=2), 0.0))

    def ratio(predicted: np.ndarray) -> float | None:
        mean = float(np.mean(predicted ** 2))
        return float(np.sqrt(np.mean(apart ** 2) / mean)) if mean > 0 else None  # None: nothing predicted

    # Under the stated covariances d = M_a e_a - M_b e_b, so mean |d|^2 over its expectation is a weighted
    # sum of chi^2_1, the weights the eigenvalues of mean([M_a, -M_b]^T [M_a, -M_b]) diag(C_a, C_b) over
    # their sum: about chi^2_nu / nu (Satterthwaite), nu from those weights.
    joint = np.concatenate([aligned_jacobians[0], -aligned_jacobians[1]], axis=2)
    covariance = np.zeros((joint.shape[2],) * 2)
    size = aligned_jacobians[0].shape[2]
    covariance[:size, :size], covariance[size:, size:] = lenses[0][2], lenses[1][2]
    weights = np.linalg.eigvals(np.einsum("nik,nil->kl", joint, joint) @ covariance).real
    nu = float(weights.sum() ** 2 / max(float(np.sum(weights ** 2)), 1e-300))
    return {"region_fraction": float(both.mean()), "median_px": float(np.median(apart)),
            "worst_px": float(apart.max()), "predicted_median_px": float(np.median(expected)),
            "ratio": ratio(expected), "directions": nu, "chance_ratio": float(np.sqrt(chi2_ratio_quantile(nu))),
            "predicted_median_px_pixel_noise": float(np.median(expected_noise)),
            "ratio_pixel_noise": ratio(expected_noise)}


def _parameters(cal: Calibration, lenses, stated: list[dict], noise: list[dict]) -> list[dict]:
    """One row per free parameter: both halves' values, the difference in combined sigmas (stated, and
    of pixel noise alone)."""
    rows = []
    for name in cal.std:
        k = GLOBAL_NAMES.index(name)
        a, b = (float(g[k]) for g in lenses)
        sigma = float(np.hypot(stated[0].get(name, 0.0), stated[1].get(name, 0.0)))
        sigma0 = float(np.hypot(noise[0].get(name, 0.0), noise[1].get(name, 0.0)))
        rows.append({"name": name, "halves": [a, b], "difference": a - b, "sigma": sigma,
                     "sigmas": abs(a - b) / sigma if sigma > 0 else None,  # None: no noise at all
                     "sigmas_pixel_noise": abs(a - b) / sigma0 if sigma0 > 0 else None})
    return rows


def _deviations(covariance: np.ndarray) -> dict[str, float]:
    return {name: float(np.sqrt(max(covariance[k, k], 0.0))) for k, name in enumerate(GLOBAL_NAMES)}


def split_half(obs: Observations, cal: Calibration, full: RefineResult | None = None) -> dict:
    """The quality object's `repeatability` (docs/formats.md), for the calibration `cal` of `obs`;
    `full`: its final refinement, if at hand (`_fit_half`).

    Returns:
        {"split": how the views were halved, "views": [[names], [names]], "parameters": [rows],
        "projection": {...} or None, "ratio": the headline ratio or None, "worst": the row with the
        most sigmas, "warning": bool, "note": why there is no check ("" if there is one)}.
    """
    first, second = split_halves(len(obs.views))
    base = {"split": "even and odd photos", "views": [[obs.views[i].name for i in h] for h in (first, second)],
            "parameters": [], "projection": None, "ratio": None, "worst": None, "warning": False}
    if len(second) < MIN_HALF_VIEWS:
        return {**base, "note": f"{len(obs.views)} views are too few to calibrate each half apart "
                                f"(at least {2 * MIN_HALF_VIEWS})"}
    options = candidate_options(CalibrationOptions.from_json(cal.options), cal.model)  # the chosen model
    try:
        fits = [_fit_half(obs, cal, options, h, full) for h in (first, second)]
    except CalibrationError as error:
        return {**base, "note": f"a half of the photos could not be calibrated on its own: {error}"}
    lenses = [g for g, _ in fits]
    # What the result states, for a half: its pixel-noise covariance, each parameter widened as the
    # full calibration widened it (its views are the better judge of that: twice as many).
    factors = stated_factors(cal)
    noise = [s.noise_covariance for _, s in fits]
    stated = [c * np.outer(factors, factors) for c in noise]
    rows = _parameters(cal, lenses, [_deviations(c) for c in stated], [_deviations(c) for c in noise])
    corners = [np.concatenate([obs.views[i].image_points for i in h]) for h in (first, second)]
    projection = projection_difference(cal, corners, [(g, cal.model, c, c0) for g, c, c0 in zip(lenses, stated, noise)])
    known = [row for row in rows if row["sigmas"] is not None]
    worst = max(known, key=lambda row: row["sigmas"]) if known else None
    ratio = projection["ratio"] if projection else None
    limit = max(RATIO_WARNING, projection["chance_ratio"]) if projection else RATIO_WARNING
    warning = bool((ratio is not None and ratio > limit) or (worst and worst["sigmas"] > SIGMAS_WARNING))
    return {**base, "parameters": rows, "projection": projection, "ratio": ratio, "worst": worst,
            "warning": warning, "note": ""}


def comparison(check: dict) -> str:
    """How far apart the halves' lenses are, against what the result states, in one clause."""
    projection, worst = check.get("projection"), check.get("worst")
    parts = []
    if projection and projection.get("ratio") is not None:
        parts.append(f"the even and the odd photos, calibrated apart, give lenses {projection['median_px']:.2g} px apart "
                     f"over the {100 * projection['region_fraction']:.0f}% of the frame both covered, "
                     f"{projection['ratio']:.1f} times what the stated uncertainty predicts "
                     f"({projection['predicted_median_px']:.2g} px)")
    if worst:
        parts.append(f"the parameter furthest apart is {worst['name']}, by {worst['sigmas']:.1f} of their combined sigmas")
    return "; ".join(parts) or "the even and the odd photos were calibrated apart"


def add_to(cal: Calibration, obs: Observations, full: RefineResult | None = None) -> None:
    """Run the check on `cal` and record it: the quality object's `repeatability`, and, when the lens
    does not repeat, a warning with its likely causes and the advice to reshoot. `full`: the final
    refinement that made `cal`, if at hand: the halves start from its linearisation (`_fit_half`)."""
    if cal.quality is None:
        cal.quality = {}
    check = split_half(obs, cal, full)
    cal.quality["repeatability"] = check
    if check["warning"]:
        cal.warnings.append(f"{comparison(check)}: the lens is less certain than stated. Likely causes: {LIKELY_CAUSES}")
        cal.quality.setdefault("advice", []).append(RESHOOT)
