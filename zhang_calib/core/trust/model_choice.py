"""`--model auto`: the simplest distortion model the photos support, chosen by cross-validation over views.

Every candidate (CANDIDATES, simplest first) is fitted to all views (at most CHOICE_VIEWS of them, a
fixed subsample for many-view sets; the chosen model is then fitted to them all). The views (at most
CV_VIEWS of them) are split into CV_FOLDS folds; each fold's
views are held out in turn, the lens is refitted on the others (starting from the full solution, so
a few iterations suffice), and each held-out view is predicted: its pose alone is fitted with that
lens held, and its mean squared error is what the model did not learn from it.

A lens that sees more than WIDE_FOV_DEG across the frame's diagonal (through any candidate that fitted
and holds the frame's corners), that bends the boards so far that Zhang's closed form finds no pinhole
camera (the candidates then start from an equidistant lens), or that no candidate fits at all, is where
every polynomial model breaks down: WIDE_CANDIDATES (Blender's division models, then the fisheye) are then fitted and scored too,
after the others, from their own start. Coming last, they are chosen only when no polynomial model is
within noise of the best. So are ANAMORPHIC_CANDIDATES (3DE's anamorphic model), when a candidate's pixel
aspect fy / fx shows a squeeze.

A candidate with the board's bow free (WARP_CANDIDATES, `brown+warp`) is fitted only when the bow
check of its flat model (solve/stages.py: bow_check, the bow freed from the flat fit) says the bow
moves the focal length beyond its uncertainty; otherwise its row says why it was not tried. A bow
that matters little would rarely win the paired test, and fitting and cross-validating it on every
calibration made auto 1.3-1.7 times as slow on flat boards (bench/auto_cost.py).

The best model has the lowest cross-validated error. A simpler model is as good "within noise" when
its per-view excess over the best, d_v = log(mse(v) / mse_best(v)), has a mean no larger than
NOISE_SIGMAS standard errors of that mean: a paired test over the same held-out views, on the log
so that views with larger errors (blur, a steep angle) do not drown the others. The simplest model
within noise of the best is chosen, and the table is kept in the result; but never one that folds
back inside the frame (or inside the image circle: its formula turns round there and maps two rays to
one pixel) while one that does not is within noise too. Where every candidate within noise folds,
the simplest is kept, and its fold bounds the trusted region (the summary says so).

The candidates the same test cannot tell from the chosen one (`rivals`: no worse than it beyond
noise) are the model doubt: the largest aligned projection difference to any of them
(core/trust/model_doubt.py) joins the std in deciding where the lens is trusted.
"""
from __future__ import annotations

import numpy as np

from . import advice, model_doubt, trusted_region
from .candidate_fits import candidate_options, fit_candidates, fit_chain
from ..errors import CalibrationError
from ..solve.stages import EQUIDISTANT_START, CalibrationOptions, Problem, bow_check, calibrate_model, prepare, stack
from ..lens.camera_model import StackedPoints, project_points
from ..solve.refine import levenberg_marquardt, make_parametrisation, normal_blocks
from ..options import AUTO, AUTO_CANDIDATES, WARP_SUFFIX, candidate_model
from ..types import Calibration, Observations, View
from ..validation import check_observations

CANDIDATES = AUTO_CANDIDATES
#: Candidates with the board's bow free: fitted only when their flat model's bow check says the bow
#: matters (`_bow_not_worth_trying`).
WARP_CANDIDATES = tuple(c for c in CANDIDATES if c.endswith(WARP_SUFFIX))
#: Tried after CANDIDATES for a wide lens (module docstring), in this order.
WIDE_CANDIDATES = ("division1", "division2", "fisheye")
#: Tried after the others when a fitted candidate's pixel aspect fy / fx shows a squeeze (`_squeezed`).
ANAMORPHIC_CANDIDATES = ("anamorphic4",)
#: A pixel aspect further than this from 1 (and than 5 of its standard deviations) shows a squeeze: an
#: anamorphic lens, or pixels that are not square.
SQUEEZE_SHOWS = 0.01
#: A diagonal field of view past which the wide candidates are tried, degrees.
WIDE_FOV_DEG = 100.0
CV_FOLDS = 5
#: For many-view sets the cross-validation runs on a fixed subsample of this many views ...
CV_VIEWS = 40
#: ... and the candidates are fitted on at most this many (a fixed subsample); the chosen model is then
#: fitted to every view. Choosing among five models does not need 20,000 views.
CHOICE_VIEWS = 150
#: How many standard errors of the paired difference still count as "within noise".
NOISE_SIGMAS = 2.0
#: Refinement iterations of a fold, started from the full solution ...
FOLD_ITERATIONS = 3
#: ... until the cost falls by less than this share per step: the held-out error needs three digits,
#: not ten, and a fold started from the full solution is there in two or three steps.
FOLD_TOLERANCE = 1e-6
#: A candidate whose held-out RMS is, beyond noise, more than this many times the best's so far is
#: clearly worse: its remaining folds are not run (it can be neither chosen nor a rival).
CLEARLY_WORSE = 1.5
#: Gauss-Newton steps of a fold's refit from the full solution, and of each left-out view's pose
#: (`_Folds`).
FOLD_STEPS = 1
POSE_STEPS = 2
#: With fewer than three views nothing can be held out: auto uses this model.
FEW_VIEWS_MODEL = "radial2"
#: Levenberg-Marquardt iterations of a fold whose board's bow is free (`_WarpFolds`).
WARP_FOLD_ITERATIONS = 30


def _inlier_points(obs: Observations, cal: Calibration, indices) -> StackedPoints:
    """The stacked inlier points of the views `indices` (the full fit's outliers left out)."""
    kept = [View(obs.views[i].name, obs.views[i].image_points[cal.views[i].inlier],
                 obs.views[i].point_ids[cal.views[i].inlier]) for i in indices]
    return stack(Observations(obs.image_size, obs.board, kept))


def _gauss_newton_step(U, e_c, W, V, e_v):
    """(dc (p,), dv (n, 6)): the Gauss-Newton step of the block-arrow normal equations (core/solve/refine.py)
    from per-view blocks; LinAlgError where they are singular or badly conditioned."""
    Y = np.transpose(np.linalg.solve(V, np.transpose(W, (0, 2, 1))), (0, 2, 1))  # W_i V_i^-1
    S = U.sum(axis=0) - np.einsum("npk,nqk->pq", Y, W)
    rhs = -e_c.sum(axis=0) + np.einsum("npk,nk->p", Y, e_v)
    if S.size and np.linalg.cond(S) > 1e12:
        raise np.linalg.LinAlgError("the fold's normal matrix is singular")
    dc = np.linalg.solve(S, rhs) if S.size else np.zeros(0)
    dv = -np.einsum("nij,nj->ni", np.linalg.inv(V), e_v + np.einsum("npk,p->nk", W, dc))
    return dc, dv


class _FullFit:
    """A candidate's full solution, where its leave-a-fold-out refits start: the lens g, the poses and
    the free parameters."""

    def __init__(self, problem: Problem, cal: Calibration):
        from ..lens.camera_model import global_vector
        from ..lens.distortion import full_vector

        self.problem, self.cal = problem, cal
        self.g = global_vector(np.asarray(cal.K, float), full_vector(cal.model, cal.distortion))
        self.poses = np.array([np.concatenate([v.rvec, v.tvec]) for v in cal.views])
        self.param = make_parametrisation(self.g, problem.free_names, tie_aspect=problem.options.fix_aspect,
                                          model=cal.model)


class _Folds(_FullFit):
    """Leave-a-fold-out refits of one candidate, each one Gauss-Newton step from the full solution.

    At the full solution every view's pose gradient is zero and the lens gradients of all views sum to
    zero, so the views left out pull the lens by exactly their own lens gradient: the training set's
    optimum is one Newton step away, to second order, with its normal matrix the full one less the
    left-out views' blocks (U - sum U_i, and the other views' pose blocks as they are). The blocks are
    computed once, at the full solution, for every view; a fold costs a p x p solve. Where that step
    is singular (a fold that leaves too little), the training set is refitted by Levenberg-Marquardt.
    """

    def __init__(self, problem: Problem, cal: Calibration):
        super().__init__(problem, cal)
        everything = _inlier_points(problem.obs, cal, range(len(cal.views)))
        self.blocks = normal_blocks(self.g, self.poses, everything, self.param, np.sqrt(everything.valid * 1.0))

    def lens_without(self, fold: np.ndarray) -> np.ndarray:
        """(11,) the lens refitted without the views of `fold`."""
        U, e_c, W, V, e_v = self.blocks
        train = np.setdiff1d(np.arange(len(V)), fold)
        c, poses = self.param.free_values(self.g), self.poses[train]
        pts = None  # the training views' points: stacked only if a step needs them (the blocks hold the first)
        blocks = (U[train], e_c[train], W[train], V[train], e_v[train])
        try:
            for step_number in range(FOLD_STEPS):
                if step_number:
                    if pts is None:
                        pts = _inlier_points(self.problem.obs, self.cal, train)
                    blocks = normal_blocks(self.param.globals(c), poses, pts, self.param, np.sqrt(pts.valid * 1.0))
                dc, dv = _gauss_newton_step(*blocks)
                c, poses = c + dc, poses + dv
            if np.all(np.isfinite(c)):
                return self.param.globals(c)
        except np.linalg.LinAlgError:
            pass
        if pts is None:
            pts = _inlier_points(self.problem.obs, self.cal, train)
        return levenberg_marquardt(self.g, self.poses[train], pts, self.param, max_iterations=FOLD_ITERATIONS,
                                   relative_tolerance=FOLD_TOLERANCE, raise_on_limit=False).g

    def held_out_mse(self, fold: np.ndarray) -> np.ndarray:
        """(len(fold),) each left-out view's mean squared error, px^2, predicted by the lens refitted
        without the fold: only its pose is fitted (POSE_STEPS Gauss-Newton steps from the full fit's,
        each view's 6 x 6 system on its own), and the better of the steps' errors kept."""
        lens = self.lens_without(fold)
        pts = _inlier_points(self.problem.obs, self.cal, fold)
        held = make_parametrisation(lens, [], tie_aspect=False, model=self.cal.model)
        poses = self.poses[fold].copy()
        weights = np.sqrt(pts.valid * 1.0)
        best = None
        for step in range(POSE_STEPS + 1):
            errors2 = np.einsum("ni,ni->n", *(2 * [project_points(lens, poses, pts, self.cal.model) - pts.image]))
            mse = np.array([errors2[pts.view_slice(i)].mean() for i in range(len(fold))])
            best = mse if best is None else np.fmin(best, mse)
            if step < POSE_STEPS:
                _, _, _, V, e_v = normal_blocks(lens, poses, pts, held, weights)
                try:
                    poses = poses - np.linalg.solve(V, e_v[:, :, None])[:, :, 0]
                except np.linalg.LinAlgError:
                    break
        return best


class _WarpFolds(_FullFit):
    """Leave-a-fold-out refits of a candidate whose board's bow is free (core/solve/board_warp.py): the
    bow is a global too, refitted with the lens by Levenberg-Marquardt from the full solution and held
    with it while each left-out view's pose is fitted."""

    def held_out_mse(self, fold: np.ndarray) -> np.ndarray:
        """(len(fold),) each left-out view's mean squared error, px^2, predicted by the lens and bow
        refitted without the fold."""
        from ..solve import board_warp

        obs, cal = self.problem.obs, self.cal
        train = np.setdiff1d(np.arange(len(obs.views)), fold)
        box = board_warp.extent(obs.board.object_points)
        warp0 = np.asarray(cal.quality["board_warp"]["bow_mm"]) / 1000
        fitted = board_warp.refine_with_warp(self.g, self.poses[train], warp0, _inlier_points(obs, cal, train),
                                             self.param, box, max_iterations=WARP_FOLD_ITERATIONS,
                                             relative_tolerance=1e-8)
        test_pts = _inlier_points(obs, cal, fold)
        held = make_parametrisation(fitted.result.g, [], tie_aspect=False, model=cal.model)
        result = board_warp.refine_with_warp(fitted.result.g, self.poses[fold], fitted.warp, test_pts, held, box,
                                             free_warp=False, max_iterations=WARP_FOLD_ITERATIONS).result
        errors2 = np.einsum("ni,ni->n", result.residuals, result.residuals)
        return np.array([errors2[test_pts.view_slice(i)].mean() for i in range(len(fold))])


def clearly_worse(mse: np.ndarray, reference: np.ndarray) -> bool:
    """True when held-out errors `mse` exceed `reference`'s (the same views, at least 3) by more than
    CLEARLY_WORSE in RMS even at the low end of the paired test's NOISE_SIGMAS interval."""
    if len(mse) < 3:
        return False
    d = np.log(mse) - np.log(reference)
    se = d.std(ddof=1) / np.sqrt(len(d))
    return bool(d.mean() - NOISE_SIGMAS * se > 2 * np.log(CLEARLY_WORSE))


def cross_validate(obs: Observations, options: CalibrationOptions, cal: Calibration, views: np.ndarray,
                   reference: np.ndarray | None = None) -> np.ndarray:
    """Each view's held-out mean squared error (px^2) for the model of `cal`, (len(views),).

    With `reference` (the best candidate's errors on the same views), the folds stop as soon as this
    model is `clearly_worse`: the errors of the views done so far come back, fewer than len(views).
    Each fold's refit is one Gauss-Newton step from the full solution (`cal`): see `_Folds`; with the
    board's bow free, Levenberg-Marquardt with the bow (`_WarpFolds`).
    """
    problem = prepare(obs, options, checked=True)
    refits = (_WarpFolds if options.board_warp else _Folds)(problem, cal)
    folds = np.array_split(views, min(CV_FOLDS, len(views)))
    mse = np.empty(len(views))
    start = 0
    for fold in folds:
        mse[start:start + len(fold)] = refits.held_out_mse(fold)
        start += len(fold)
        if reference is not None and start < len(views) and clearly_worse(mse[:start], reference[:start]):
            return mse[:start]
    return mse


def within_noise(mse: np.ndarray, reference: np.ndarray) -> bool:
    """True when held-out errors `mse` are no worse than `reference`'s (same views) beyond noise: the
    mean of d = log(mse / reference) is at most NOISE_SIGMAS standard errors of it."""
    d = np.log(mse) - np.log(reference)
    se = d.std(ddof=1) / np.sqrt(len(d)) if len(d) > 1 else 0.0
    return bool(d.mean() <= NOISE_SIGMAS * se)


def choose(table: list[dict], mse: dict[str, np.ndarray], folds: dict[str, bool] | None = None) -> str:
    """The simplest model whose held-out error is within noise of the best's, preferring one that does
    not fold inside the frame (`folds`: {model: True if it does}) (module docstring)."""
    folds = folds or {}
    best = min(mse, key=lambda m: mse[m].mean())
    candidates = [row["model"] for row in table if within_noise(mse[row["model"]], mse[best])]  # simplest first
    unfolded = [m for m in candidates if not folds.get(m, False)]
    return (unfolded or candidates or [best])[0]


def rivals(chosen: str, mse: dict[str, np.ndarray]) -> list[str]:
    """The other candidates no worse than `chosen` beyond noise: the photos cannot tell them apart."""
    return [m for m in mse if m != chosen and within_noise(mse[m], mse[chosen])]


def folds_in_frame(cal: Calibration) -> bool:
    """True when the lens has no ray at some point of the quality grid or at a frame corner, inside its
    image circle if it has one: its formula folds back there."""
    from ..lens.image_circle import inside
    from .quality import frame_corners

    quality = cal.quality or {}
    circle = quality.get("image_circle")
    layout = quality.get("projection_std_px")
    if layout:
        folded = ~np.isfinite(trusted_region.grid_values(layout)) & inside(circle, trusted_region.grid_points(layout))
        if folded.any():
            return True
    lit = inside(circle, frame_corners(cal.image_size))
    return any(std is None and seen for std, seen in zip(quality.get("corner_std_px") or [], lit))


def _bow_not_worth_trying(obs: Observations, options: CalibrationOptions, candidate: str,
                          flat: Calibration | None, checked: dict | None = None) -> str:
    """Why a "+warp" candidate is skipped ("" to fit it): it is fitted only where its flat model's bow
    check (solve/stages.py: bow_check) says the bow moves fx beyond its uncertainty. Otherwise the bow
    changes nothing that matters, and fitting and cross-validating it would only make auto slower.
    `checked`: {flat model: the check's record, None where it could not run}, filled in."""
    model = candidate_model(candidate)[0]
    if options.board_warp:
        return ""  # the user asked for the bow: every candidate frees it anyway
    if flat is None:
        return f"not tried: {model} did not fit, so its bow could not be checked"
    try:
        record = bow_check(obs, candidate_options(options, model), flat)
    except (CalibrationError, np.linalg.LinAlgError):
        record = None
    if checked is not None:
        checked[model] = record
    if record is None:
        return f"not tried: {model}'s bow could not be checked"
    if "warning" in record:
        return ""
    bow = ", ".join(f"{b:+.2g}" for b in record["bow_mm"])
    return (f"not tried: a flat board fits as well (bow {bow} mm, which moves fx by {record['fx_shift_px']:+.2g} px, "
            f"within its uncertainty)")


def _wide(fits: dict[str, Calibration]) -> bool:
    """True when a fitted candidate started from the equidistant lens, or sees more than WIDE_FOV_DEG
    from corner to corner across the diagonal (one whose frame corner is past its fold says nothing: a
    poorly determined k3 or k4 folds on ordinary lenses too)."""
    if any(cal.closed_form.get("start") == EQUIDISTANT_START for cal in fits.values()):
        return True  # the boards are too bent for a pinhole's homographies: a strong distortion
    for cal in fits.values():
        diagonal = _corner_angles_deg(cal).sum()
        if np.isfinite(diagonal) and diagonal > WIDE_FOV_DEG:
            return True
    return False


def _corner_angles_deg(cal: Calibration) -> np.ndarray:
    """(2,) field_of_view.angles_deg of the top-left and the bottom-right frame corners: from the rays
    the candidate's quality maps found for them (quality.known_rays) where those are at hand, the same
    numbers (the inversion is point by point; the rays made unit as rays_from_pixels makes them)."""
    from ..lens.distortion import FISHEYE, family
    from .field_of_view import angles_deg
    from .quality import frame_corners, grid_and_corners, known_rays

    _, _, X, pixels = grid_and_corners(cal.image_size)
    known = known_rays(cal, pixels)
    if known is None:
        return angles_deg(cal, frame_corners(cal.image_size)[[0, 3]])
    rows = X.size + np.array([0, 3])
    rays, ok = known[0][rows], known[1][rows]
    if family(cal.model) != FISHEYE:  # quality.rays gives the pinhole models' rays at z = 1
        with np.errstate(invalid="ignore"):
            rays = rays / np.linalg.norm(rays, axis=-1, keepdims=True)
    theta = np.degrees(np.arccos(np.clip(rays[:, 2], -1.0, 1.0)))
    return np.where(ok & np.isfinite(theta), theta, np.nan)


def _cross_validate_all(obs: Observations, options: CalibrationOptions, fits: dict[str, Calibration],
                        views: np.ndarray, rows: dict[str, dict], progress=None) -> dict[str, np.ndarray]:
    """{model: held-out errors over every CV view} of the candidates that are not clearly worse.

    The best-fitting candidate goes first (the lowest RMS: the richest that fitted, as a rule), so the
    others are compared with a strong reference from their first folds on and the clearly worse stop
    early (`cross_validate`); their rows say so and keep the errors of the views they did.
    """
    mse: dict[str, np.ndarray] = {}
    best = None
    order = sorted(fits, key=lambda m: fits[m].rms_px)
    for k, model in enumerate(order):
        if progress is not None:
            progress(f"cross-validating {model}", 0.5 + 0.5 * k / len(order))
        errors = cross_validate(obs, candidate_options(options, model), fits[model], views,
                                None if best is None else mse[best])
        rows[model]["cv_rms_px"] = float(np.sqrt(errors.mean()))
        if len(errors) < len(views):
            rows[model]["stopped_early"] = True
            rows[model]["note"] = (f"clearly worse than {best} after {len(errors)} of {len(views)} held-out views: "
                                   "its other folds were not run")
            continue
        mse[model] = errors
        if best is None or errors.mean() < mse[best].mean():
            best = model
    return mse


def _squeezed(fits: dict[str, Calibration], options: CalibrationOptions) -> bool:
    """True when a fitted candidate's fy / fx is off 1 by more than SQUEEZE_SHOWS and five of its std (an
    anamorphic lens seen through a spherical model), and the options allow an anamorphic one."""
    if options.fix_aspect or options.free_skew or "fx" in options.fixed:
        return False
    for cal in fits.values():
        aspect = cal.fy / cal.fx
        std = np.hypot(cal.std.get("fx", 0.0) / cal.fx, cal.std.get("fy", 0.0) / cal.fy) * aspect
        if abs(aspect - 1.0) > max(SQUEEZE_SHOWS, 5.0 * std):
            return True
    return False


def calibrate_auto(obs: Observations, options: CalibrationOptions, progress=None, workers: int = 1,
                   bow: dict | None = None) -> Calibration:
    """Calibrate with every candidate model, cross-validate, and return the chosen model's calibration
    with the table in its quality object (`model_selection`) and its options saying `auto`.

    `workers`: processes for the candidates' fits (core/trust/candidate_fits.py); 1 never starts one.
    `bow`: a dict given is filled with {"record": the chosen model's bow check (stages.bow_check: the
    record, None where it could not run)} where the choice ran that very check on the returned
    calibration, so that it need not run again."""
    check_observations(obs)  # bad input is the input's fault, not a candidate's
    n = len(obs.views)
    if n < 3:  # too few views to hold any out: the simplest model that cannot mislead far
        cal = calibrate_model(obs, candidate_options(options, FEW_VIEWS_MODEL), progress)
        cal.warnings.append(f"with {n} view(s), auto cannot cross-validate: it used {FEW_VIEWS_MODEL}; "
                            "give more photos")
        return _record_choice(cal, FEW_VIEWS_MODEL)
    rng = np.random.default_rng(0)  # fixed subsamples, so the same photos always choose the same way
    everything = obs
    if n > CHOICE_VIEWS:
        keep = np.sort(rng.choice(n, CHOICE_VIEWS, replace=False))
        obs = Observations(obs.image_size, obs.board, [obs.views[i] for i in keep])
        n = CHOICE_VIEWS
    views = np.sort(rng.choice(n, CV_VIEWS, replace=False)) if n > CV_VIEWS else np.arange(n)
    fits, failures, rows, bows = {}, [], {}, {}

    def record(fitted) -> None:
        for model, cal, error in fitted:
            if cal is None:
                failures.append(error)
                rows[model] = {"model": model, "cv_rms_px": None, "rms_px": None, "chosen": False, "note": str(error)}
                continue
            fits[model] = cal
            corner = [c for c in cal.quality["corner_std_aligned_px"] if c is not None]
            rows[model] = {"model": model, "rms_px": cal.rms_px, "chosen": False,
                           "corner_std_px": max(corner) if len(corner) == 4 else None}

    # Each polynomial candidate starts from the one before it: that skips the closed form's alternation.
    flat_candidates = tuple(c for c in CANDIDATES if c not in WARP_CANDIDATES)
    record(fit_candidates(obs, options, flat_candidates, True, workers, progress, (0.0, 0.3)))
    for model in WARP_CANDIDATES:  # each from its flat model's solution, where its bow check says it matters
        if progress is not None:
            progress(f"model {model}", 0.3)
        flat = fits.get(candidate_model(model)[0])
        why = _bow_not_worth_trying(obs, options, model, flat, bows)
        if why:
            rows[model] = {"model": model, "cv_rms_px": None, "rms_px": None, "chosen": False, "note": why}
            continue
        record(fit_chain(obs, options, [model], True, flat))
    if not fits or _wide(fits):  # another family: each from its own start, not the polynomial's solution
        record(fit_candidates(obs, options, WIDE_CANDIDATES, False, workers, progress, (0.35, 0.5)))
    if fits and _squeezed(fits, options):  # another family, from its own closed form
        record(fit_candidates(obs, options, ANAMORPHIC_CANDIDATES, False, workers, progress, (0.45, 0.5)))
    if not fits:
        raise failures[0]  # the simplest model's reason: every richer one failed too
    mse = _cross_validate_all(obs, options, fits, views, rows, progress)
    table = [rows[m] for m in (*CANDIDATES, *WIDE_CANDIDATES, *ANAMORPHIC_CANDIDATES) if m in rows]
    folds = {model: folds_in_frame(fit) for model, fit in fits.items()}
    chosen = choose([row for row in table if row["model"] in mse], mse, folds)
    doubt = [row["model"] for row in table if row["model"] in rivals(chosen, mse)]  # simplest first
    for row in table:
        row["chosen"] = row["model"] == chosen
        if row["model"] in fits:
            row["folds"] = folds[row["model"]]
            row["within_noise"] = row["model"] == chosen or row["model"] in doubt
    cal = fits[chosen] if everything is obs else calibrate_model(everything, candidate_options(options, chosen))
    if bow is not None and everything is obs and chosen in bows:
        bow["record"] = bows[chosen]
    cal.quality["model_selection"] = table
    cal.quality.update(model_doubt.measure(cal, {model: fits[model] for model in doubt}))
    cal.quality["trusted"] = trusted_region.region(cal, cal.quality, options.trust_px)
    cal.quality["advice"] = advice.advise(cal)
    return _record_choice(cal, chosen)


def _record_choice(cal: Calibration, candidate: str) -> Calibration:
    """`cal` with its options saying what was asked (`auto`) and what auto used (`chosen_model`, and
    `board_warp` for a "+warp" candidate), on every path out of calibrate_auto."""
    model, warp = candidate_model(candidate)
    cal.options["model"] = AUTO
    cal.options["chosen_model"] = model
    cal.options["board_warp"] = bool(warp or cal.options.get("board_warp"))
    return cal
