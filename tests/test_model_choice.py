"""`--model auto` (core/trust/model_choice.py) on synthetic lenses whose model is known, and on real photos.

Ten seeded scenes per truth (15 views of a 9 x 6 board, 0.3 px noise). Tangential terms of 3e-3 and
2e-3 shift the frame edges by several pixels, far above the noise: auto must find them.
"""
from pathlib import Path

import numpy as np
import pytest

from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.solve.calibrate import calibrate
from zhang_calib.core.lens.distortion import full_vector
from zhang_calib.core.trust.model_choice import CANDIDATES, CLEARLY_WORSE, NOISE_SIGMAS, choose, clearly_worse, rivals
from zhang_calib.core.trust.quality import frame_corners, trusted_mask
from zhang_calib.core.synthetic import random_scene
from zhang_calib.core.lens.undistort import undistort_pixels

TRUTHS = {
    "none": np.zeros(6),
    "radial2": np.array([-0.15, 0.06, 0.0, 0.0, 0.0, 0.0]),
    "brown": np.array([-0.15, 0.06, 3e-3, -2e-3, -0.02, 0.0]),
}


@pytest.mark.parametrize("truth", list(TRUTHS))
def test_auto_picks_the_true_model_or_a_simpler_one_within_noise(truth):
    picks = []
    for seed in range(10):
        obs, _, _ = random_scene(15, 9, 6, np.random.default_rng(100 + seed), noise_px=0.3, full=TRUTHS[truth])
        cal = calibrate(obs, CalibrationOptions())
        table = {row["model"]: row for row in cal.quality["model_selection"]}
        assert sum(row["chosen"] for row in table.values()) == 1 and table[cal.model]["chosen"]
        assert cal.options["model"] == "auto" and cal.options["chosen_model"] == cal.model
        assert list(table) == list(CANDIDATES)
        picks.append(cal.model)
    assert all(CANDIDATES.index(p) <= CANDIDATES.index(truth) for p in picks), picks  # never a richer model
    assert picks.count(truth) >= 9, picks


def test_a_lens_wild_at_the_corners_has_them_untrusted():
    """Boards only in the middle of the frame: whatever auto returns, a frame corner its lens puts more
    than a pixel away from the truth is marked untrusted."""
    for seed in range(5):
        obs, K, full = random_scene(15, 9, 6, np.random.default_rng(200 + seed), noise_px=0.3,
                                    full=TRUTHS["brown"], board_fraction=0.35, spread=0.03)
        cal = calibrate(obs, CalibrationOptions())
        mask = trusted_mask(cal)
        corners = frame_corners(cal.image_size)
        truth, _ = undistort_pixels(K, full, corners)
        ours, ok = undistort_pixels(cal.K, full_vector(cal.model, cal.distortion), corners)
        off = np.where(ok, np.hypot(*(ours - truth).T), np.inf)
        for (x, y), error in zip(corners.astype(int), off):
            if error > 1.0:
                assert not mask[y, x], (seed, cal.model, error)


def test_the_sample_photos_choose_a_model_with_a_table():
    from zhang_calib.core.patterns import BoardSpec
    from zhang_calib.detect import detect_photos

    obs = detect_photos([Path(__file__).parent / "data" / "opencv-left"], BoardSpec("chessboard", 9, 6, "25mm"),
                        workers=1).observations
    cal = calibrate(obs)  # the default is auto
    table = cal.quality["model_selection"]
    # The bow check of brown says a flat board fits these photos as well, so brown+warp is not fitted.
    tried = [row for row in table if row["cv_rms_px"] is not None]
    assert [row["model"] for row in table if row not in tried] == ["brown+warp"]
    assert next(row for row in table if row not in tried)["note"].startswith("not tried: a flat board fits as well")
    best = min(row["cv_rms_px"] for row in tried)
    chosen = next(row for row in table if row["chosen"])
    assert chosen["model"] == cal.model and cal.model != "none"
    # The held-out error is a little above the fit's own RMS, as an honest prediction is.
    assert all(row["cv_rms_px"] >= 0.99 * row["rms_px"] for row in tried)
    assert chosen["cv_rms_px"] < best * 1.05
    # brown and brown4 hold out as well as radial2: their differences at the uncovered corners (tens of
    # pixels) are the model doubt, and two thirds of the frame stay trusted (docs/theory.md).
    assert {"brown", "brown4"} <= set(cal.quality["model_doubt"]["models"])
    assert 0.6 <= cal.quality["trusted"]["fraction"] <= 0.8
    assert max(cal.quality["corner_model_doubt_px"]) > 10
    assert NOISE_SIGMAS == 2.0


def test_an_explicit_model_is_kept():
    obs, _, _ = random_scene(8, 9, 6, np.random.default_rng(3), noise_px=0.3)
    cal = calibrate(obs, CalibrationOptions(model="brown"))
    assert cal.model == "brown" and "model_selection" not in cal.quality and cal.options["model"] == "brown"


def test_two_views_use_the_few_views_model_and_say_so():
    """Too few views to hold any out: auto uses FEW_VIEWS_MODEL, warns, and records it as chosen, as
    every other auto calibration does (docs/formats.md), so the bow check after it can run."""
    from zhang_calib.core.trust.model_choice import FEW_VIEWS_MODEL

    obs, _, _ = random_scene(2, 9, 6, np.random.default_rng(4), noise_px=0.3)
    cal = calibrate(obs, CalibrationOptions())
    assert cal.model == FEW_VIEWS_MODEL == "radial2"
    assert cal.options["model"] == "auto" and cal.options["chosen_model"] == "radial2"
    assert cal.options["board_warp"] is False
    assert any("auto cannot cross-validate: it used radial2" in w for w in cal.warnings)


def _rows(*models):
    return [{"model": m} for m in models]


def test_the_simplest_model_within_noise_that_does_not_fold_is_chosen():
    rng = np.random.default_rng(0)
    base = rng.uniform(0.04, 0.06, 30)
    mse = {"radial2": base * rng.uniform(0.97, 1.05, 30), "radial3": base * rng.uniform(0.98, 1.02, 30), "brown": base,
           "none": base * rng.uniform(8, 10, 30)}
    rows = _rows("none", "radial2", "radial3", "brown")
    assert choose(rows, mse) == "radial2"
    assert choose(rows, mse, {"radial2": True}) == "radial3"  # radial2 folds inside the frame
    assert choose(rows, mse, {"radial2": True, "radial3": True, "brown": True}) == "radial2"  # all fold: simplest
    assert rivals("radial2", mse) == ["radial3", "brown"]  # none is far worse: not a rival


def test_a_clearly_worse_candidate_stops_after_its_first_fold():
    obs, _, _ = random_scene(15, 9, 6, np.random.default_rng(100), noise_px=0.3, full=TRUTHS["brown"])
    cal = calibrate(obs)
    table = {row["model"]: row for row in cal.quality["model_selection"]}
    assert table["none"].get("stopped_early") and "clearly worse" in table["none"]["note"]
    assert not any(table[m].get("stopped_early") for m in ("brown", "brown4"))
    assert table["none"]["cv_rms_px"] > CLEARLY_WORSE * table["brown"]["cv_rms_px"]
    assert clearly_worse(np.full(3, 4.0), np.full(3, 1.0)) and not clearly_worse(np.full(3, 1.1), np.full(3, 1.0))


def test_a_fold_refit_of_one_step_holds_out_what_a_converged_refit_does():
    """One Gauss-Newton step from the full solution against Levenberg-Marquardt run to convergence on
    the same training views: the held-out RMS agree to 1 % (brown on 15 views, 0.3 px noise)."""
    from zhang_calib.core.lens.camera_model import global_vector
    from zhang_calib.core.solve.refine import levenberg_marquardt, make_parametrisation
    from zhang_calib.core.solve.stages import prepare
    from zhang_calib.core.trust.model_choice import _Folds, _inlier_points

    obs, _, _ = random_scene(15, 9, 6, np.random.default_rng(101), noise_px=0.3, full=TRUTHS["brown"])
    options = CalibrationOptions(model="brown")
    cal = calibrate(obs, options)
    folds = _Folds(prepare(obs, options), cal)
    g = global_vector(cal.K, full_vector(cal.model, cal.distortion))
    poses = np.array([np.concatenate([v.rvec, v.tvec]) for v in cal.views])
    for fold in np.array_split(np.arange(15), 5):
        train = np.setdiff1d(np.arange(15), fold)
        param = make_parametrisation(g, folds.problem.free_names, False, "brown")
        converged = levenberg_marquardt(g, poses[train], _inlier_points(obs, cal, train), param).g
        step = folds.lens_without(fold)
        test = _inlier_points(obs, cal, fold)
        held = [levenberg_marquardt(lens, poses[fold], test, make_parametrisation(lens, [], False, "brown"))
                for lens in (converged, step)]
        rms = [np.sqrt(np.mean(np.einsum("ni,ni->n", h.residuals, h.residuals)[test.valid])) for h in held]
        assert rms[1] == pytest.approx(rms[0], rel=0.01), rms


def test_where_every_candidate_folds_the_summary_says_so():
    """A lens whose every supported model folds back inside the frame: the fold bounds the trusted
    region and the summary says so in words."""
    from zhang_calib.core.trust import trusted_region
    from zhang_calib.core.trust.trust_lines import fold_distance_px, trust_lines

    obs, _, _ = random_scene(12, 9, 6, np.random.default_rng(3), noise_px=0.3, board_fraction=0.5, spread=0.3)
    cal = calibrate(obs, CalibrationOptions(model="radial2"))
    cal.distortion = {"k1": 0.0, "k2": -1.2}  # folds at about 0.57 focal lengths from the centre
    from zhang_calib.core.trust import quality

    names, matrix = cal.quality["covariance"]["names"], np.array(cal.quality["covariance"]["matrix"])
    from zhang_calib.core.lens.camera_model import GLOBAL_NAMES

    covariance = np.zeros((len(GLOBAL_NAMES), len(GLOBAL_NAMES)))
    index = [GLOBAL_NAMES.index(n) for n in names]
    covariance[np.ix_(index, index)] = matrix
    cal.quality = {**cal.quality, **quality.assess(cal, covariance, 1.0)}
    cal.quality["model_selection"] = [{"model": "radial2", "cv_rms_px": 0.3, "rms_px": 0.3, "chosen": True,
                                       "folds": True, "within_noise": True}]
    distance = fold_distance_px(cal)
    assert distance is not None and distance < 0.6 * np.hypot(*cal.image_size)
    lines = dict(trust_lines(cal))
    assert "folds back" in lines["lens fold"] and "every model the photos support folds" in lines["lens fold"]
    mask = trusted_region.grid_mask(cal)
    points = trusted_region.grid_points(cal.quality["projection_std_aligned_px"])
    assert not np.any(mask & (np.hypot(points[..., 0] - cal.cx, points[..., 1] - cal.cy) > distance + 32))


def test_two_cores_choose_as_one_does(monkeypatch):
    """The candidates fitted half in a worker process: the same table and choice as in one process."""
    from zhang_calib.core.trust import candidate_fits

    obs, _, _ = random_scene(12, 9, 6, np.random.default_rng(102), noise_px=0.3, full=TRUTHS["brown"])
    alone = calibrate(obs)
    monkeypatch.setattr(candidate_fits, "POOL_MIN_POINTS", 0)
    started = []
    real = candidate_fits._in_two
    monkeypatch.setattr(candidate_fits, "_in_two", lambda *a: started.append(a[2:4]) or real(*a))
    pooled = calibrate(obs, workers=2)
    assert started == [(["none", "radial2", "radial3"], ["brown", "brown4"])]
    assert pooled.model == alone.model
    for a, b in zip(alone.quality["model_selection"], pooled.quality["model_selection"]):
        assert a["model"] == b["model"] and a["chosen"] == b["chosen"]
        if a["cv_rms_px"] is None:  # brown+warp, not tried on a flat board: the same note in both
            assert b["cv_rms_px"] is None and b["note"] == a["note"]
            continue
        assert b["cv_rms_px"] == pytest.approx(a["cv_rms_px"], rel=1e-4)


def test_one_worker_starts_no_process(monkeypatch):
    """Blender's path: calibrate() without workers fits every candidate in this process."""
    import concurrent.futures

    from zhang_calib.core.trust import candidate_fits

    monkeypatch.setattr(candidate_fits, "POOL_MIN_POINTS", 0)
    monkeypatch.setattr(concurrent.futures, "ProcessPoolExecutor", lambda *a, **k: pytest.fail("a pool started"))
    obs, _, _ = random_scene(6, 9, 6, np.random.default_rng(103), noise_px=0.3)
    assert calibrate(obs).options["model"] == "auto"
