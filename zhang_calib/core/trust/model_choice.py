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
within noise of the best.

A candidate with the board's bow free (WARP_CANDIDATES, `brown+warp`) is fitted only when the bow
check of its flat model (solve/stages.py: bow_check, one refinement with the bow free) says the bow
moves the focal length beyond its uncertainty; otherwise its row says why it was not tried. A bow
that matters little would rarely win the paired test, and fitting and cross-validating it on every
calibration made auto 1.3-1.7 times as slow on flat boards (bench/auto_cost.py).

The best model has the lowest cross-validated error. A simpler model is as good "within noise" when
its per-view excess over the best, d_v = log(mse(v) / mse_best(v)), has a mean no larger than
NOISE_SIGMAS standard errors of that mean: a paired test over the same held-out views, on the log
so that views with larger errors (blur, a steep angle) do not drown the others. The simplest model
within noise of the best is chosen, and the table is kept in the result.
"""
from __future__ import annotations

import numpy as np

from ..solve.stages import EQUIDISTANT_START, CalibrationOptions, Problem, bow_check, calibrate_model, prepare, stack
from ..lens.distortion import MODELS
from ..errors import CalibrationError
from ..solve.refine import levenberg_marquardt, make_parametrisation
from ..options import AUTO, AUTO_CANDIDATES, WARP_SUFFIX, candidate_model
from ..types import Calibration, Observations
from ..validation import check_observations

CANDIDATES = AUTO_CANDIDATES
#: Candidates with the board's bow free: fitted only when their flat model's bow check says the bow
#: matters (`_bow_not_worth_trying`).
WARP_CANDIDATES = tuple(c for c in CANDIDATES if c.endswith(WARP_SUFFIX))
#: Tried after CANDIDATES for a wide lens (module docstring), in this order.
WIDE_CANDIDATES = ("division1", "division2", "fisheye")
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
#: With fewer than three views nothing can be held out: auto uses this model.
FEW_VIEWS_MODEL = "radial2"
#: Refinement iterations of a fold, started from the full solution.
FOLD_ITERATIONS = 30


def candidate_options(options: CalibrationOptions, candidate: str) -> CalibrationOptions:
    """`options` for one candidate: its model, and only the fixed coefficients that model has; a
    "+warp" candidate frees the board's bow too (options.candidate_model)."""
    model, warp = candidate_model(candidate)
    fixed = {k: v for k, v in options.fixed.items() if k in ("fx", "fy", "skew", "cx", "cy") or k in MODELS[model]}
    values = options.to_json()
    values.update(model=model, fixed=fixed, board_warp=warp or options.board_warp)
    return CalibrationOptions.from_json(values)


def _held_out_mse(problem: Problem, cal: Calibration, train: np.ndarray, test: np.ndarray) -> np.ndarray:
    """(len(test),) mean squared error of each held-out view, predicted by the lens refitted without it."""
    from ..lens.camera_model import global_vector
    from ..lens.distortion import full_vector

    obs = problem.obs
    g = global_vector(np.asarray(cal.K, float), full_vector(cal.model, cal.distortion))
    poses = np.array([np.concatenate([v.rvec, v.tvec]) for v in cal.views])
    inlier = [v.inlier for v in cal.views]

    def subset(indices):
        views = [obs.views[i] for i in indices]
        kept = [type(v)(v.name, v.image_points[inlier[i]], v.point_ids[inlier[i]]) for v, i in zip(views, indices)]
        return stack(Observations(obs.image_size, obs.board, kept))

    train_pts = subset(train)
    param = make_parametrisation(g, problem.free_names, tie_aspect=problem.options.fix_aspect, model=cal.model)
    if problem.options.board_warp:  # the bow is a global too: refitted with the lens, held with it
        from ..solve import board_warp

        box = board_warp.extent(obs.board.object_points)
        warp0 = np.asarray(cal.quality["board_warp"]["bow_mm"]) / 1000
        fitted = board_warp.refine_with_warp(g, poses[train], warp0, train_pts, param, box,
                                             max_iterations=FOLD_ITERATIONS, relative_tolerance=1e-8)
        test_pts = subset(test)
        held = make_parametrisation(fitted.result.g, [], tie_aspect=False, model=cal.model)
        result = board_warp.refine_with_warp(fitted.result.g, poses[test], fitted.warp, test_pts, held, box,
                                             free_warp=False, max_iterations=FOLD_ITERATIONS).result
        errors2 = np.einsum("ni,ni->n", result.residuals, result.residuals)
        return np.array([errors2[test_pts.view_slice(i)].mean() for i in range(len(test))])
    lens = levenberg_marquardt(g, poses[train], train_pts, param, max_iterations=FOLD_ITERATIONS,
                               relative_tolerance=1e-8, raise_on_limit=False).g
    test_pts = subset(test)
    held = make_parametrisation(lens, [], tie_aspect=False, model=cal.model)
    result = levenberg_marquardt(lens, poses[test], test_pts, held, max_iterations=FOLD_ITERATIONS,
                                 relative_tolerance=1e-10, raise_on_limit=False)
    errors2 = np.einsum("ni,ni->n", result.residuals, result.residuals)
    return np.array([errors2[test_pts.view_slice(i)].mean() for i in range(len(test))])


def cross_validate(obs: Observations, options: CalibrationOptions, cal: Calibration, views: np.ndarray) -> np.ndarray:
    """(len(views),) each view's held-out mean squared error (px^2) for the model of `cal`."""
    problem = prepare(obs, options)
    folds = np.array_split(views, min(CV_FOLDS, len(views)))
    mse = np.empty(len(views))
    start = 0
    for fold in folds:
        train = np.setdiff1d(np.arange(len(obs.views)), fold)
        mse[start:start + len(fold)] = _held_out_mse(problem, cal, train, fold)
        start += len(fold)
    return mse


def choose(table: list[dict], mse: dict[str, np.ndarray]) -> str:
    """The simplest model whose held-out error is within noise of the best's (module docstring)."""
    best = min(mse, key=lambda m: mse[m].mean())
    for row in table:  # simplest first
        model = row["model"]
        d = np.log(mse[model]) - np.log(mse[best])
        se = d.std(ddof=1) / np.sqrt(len(d)) if len(d) > 1 else 0.0
        if d.mean() <= NOISE_SIGMAS * se:
            return model
    return best


def _bow_not_worth_trying(obs: Observations, options: CalibrationOptions, candidate: str,
                          flat: Calibration | None) -> str:
    """Why a "+warp" candidate is skipped ("" to fit it): it is fitted only where its flat model's bow
    check (solve/stages.py: bow_check) says the bow moves fx beyond its uncertainty. Otherwise the bow
    changes nothing that matters, and fitting and cross-validating it would only make auto slower."""
    model = candidate_model(candidate)[0]
    if options.board_warp:
        return ""  # the user asked for the bow: every candidate frees it anyway
    if flat is None:
        return f"not tried: {model} did not fit, so its bow could not be checked"
    try:
        record = bow_check(obs, candidate_options(options, model), flat)
    except (CalibrationError, np.linalg.LinAlgError):
        record = None
    if record is None:
        return f"not tried: {model}'s bow could not be checked"
    if "warning" in record:
        return ""
    bow = ", ".join(f"{b:+.2g}" for b in record["bow_mm"])
    return (f"not tried: a flat board fits as well (bow {bow} mm, which moves fx by {record['fx_shift_px']:+.2g} px, "
            f"within its uncertainty)")


def _wide(fits: dict[str, Calibration]) -> bool:
    """True when a fitted candidate started from the equidistant lens, or sees more than WIDE_FOV_DEG
    across the diagonal (one whose frame corner is past its fold says nothing: a poorly determined k3
    or k4 folds on ordinary lenses too)."""
    from ..tools.overscan import frame_field_of_view

    if any(cal.closed_form.get("start") == EQUIDISTANT_START for cal in fits.values()):
        return True  # the boards are too bent for a pinhole's homographies: a strong distortion
    seen = [frame_field_of_view(cal, per_edge=64)["diagonal"] for cal in fits.values()]
    return any(np.isfinite(d) and d > WIDE_FOV_DEG for d in seen)


def calibrate_auto(obs: Observations, options: CalibrationOptions, progress=None) -> Calibration:
    """Calibrate with every candidate model, cross-validate, and return the chosen model's calibration
    with the table in its quality object (`model_selection`) and its options saying `auto`."""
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
    fits, mse, table, failures = {}, {}, [], []

    def fit_candidate(model: str, start) -> Calibration | None:
        try:
            cal = calibrate_model(obs, candidate_options(options, model), start=start)
        except CalibrationError as error:  # e.g. too few points for brown4's extra unknowns
            failures.append(error)
            table.append({"model": model, "cv_rms_px": None, "rms_px": None, "chosen": False, "note": str(error)})
            return None
        fits[model] = cal
        mse[model] = cross_validate(obs, candidate_options(options, model), cal, views)
        corner = [c for c in cal.quality["corner_std_aligned_px"] if c is not None]
        table.append({"model": model, "cv_rms_px": float(np.sqrt(mse[model].mean())), "rms_px": cal.rms_px,
                      "corner_std_px": max(corner) if len(corner) == 4 else None, "chosen": False})
        return cal

    previous = None
    for k, model in enumerate(CANDIDATES):
        if progress is not None:
            progress(f"model {model}", k / len(CANDIDATES))
        if model in WARP_CANDIDATES:
            flat = fits.get(candidate_model(model)[0])
            why = _bow_not_worth_trying(obs, options, model, flat)
            if why:
                table.append({"model": model, "cv_rms_px": None, "rms_px": None, "chosen": False, "note": why})
                continue
            previous = flat or previous
        # Each candidate holds the one before it: starting from its solution skips the closed form.
        previous = fit_candidate(model, previous) or previous
    if not fits or _wide(fits):
        for model in WIDE_CANDIDATES:  # another family: its own start, not the polynomial's solution
            if progress is not None:
                progress(f"model {model}", 1.0)
            fit_candidate(model, None)
    if not fits:
        raise failures[0]  # the simplest model's reason: every richer one failed too
    chosen = choose([row for row in table if row["model"] in fits], mse)
    for row in table:
        row["chosen"] = row["model"] == chosen
    cal = fits[chosen] if everything is obs else calibrate_model(everything, candidate_options(options, chosen))
    cal.quality["model_selection"] = table
    return _record_choice(cal, chosen)


def _record_choice(cal: Calibration, candidate: str) -> Calibration:
    """`cal` with its options saying what was asked (`auto`) and what auto used (`chosen_model`, and
    `board_warp` for a "+warp" candidate), on every path out of calibrate_auto."""
    model, warp = candidate_model(candidate)
    cal.options["model"] = AUTO
    cal.options["chosen_model"] = model
    cal.options["board_warp"] = bool(warp or cal.options.get("board_warp"))
    return cal
