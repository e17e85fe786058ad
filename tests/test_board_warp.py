"""The board's bow (core/solve/board_warp.py): recovered from synthetic bowed boards, the focal length
bias it causes removed, and a flat calibration that warns when the bow matters.

The synthetic views are projected by OpenCV's projectPoints (an independent projection) from board
points lifted by the bow: z = c_x (1 - u^2) + c_y (1 - v^2) over a 300 x 200 mm board.
"""
import cv2
import numpy as np
import pytest

from zhang_calib.core.errors import InputError
from zhang_calib.core.io import observations_from_json, observations_to_json
from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.solve.calibrate import calibrate
from zhang_calib.core.types import Board, Observations, View

K = np.array([[1400.0, 0, 959.5], [0, 1400.0, 539.5], [0, 0, 1]])
DIST = np.array([-0.1, 0.05, 0, 0, 0.0])


def bowed_scene(bow_mm, seed=0, views=15, noise_px=0.1):
    rng = np.random.default_rng(seed)
    xs, ys = np.meshgrid(np.arange(13) * 0.025, np.arange(9) * 0.025)
    board = np.column_stack([xs.ravel(), ys.ravel()])
    low, high = board.min(axis=0), board.max(axis=0)
    uv = 2 * (board - low) / (high - low) - 1
    z = bow_mm[0] / 1000 * (1 - uv[:, 0] ** 2) + bow_mm[1] / 1000 * (1 - uv[:, 1] ** 2)
    lifted = np.column_stack([board, z])
    out = []
    while len(out) < views:
        R = cv2.Rodrigues(rng.normal(size=3) * 0.45)[0]
        t = np.array([rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), rng.uniform(0.5, 0.9)]) - R @ np.r_[board.mean(axis=0), 0]
        uv_px = cv2.projectPoints(lifted, cv2.Rodrigues(R)[0], t, K, DIST)[0].reshape(-1, 2)
        if uv_px.min() < 5 or uv_px[:, 0].max() > 1915 or uv_px[:, 1].max() > 1075:
            continue
        out.append(View(f"v{len(out)}", uv_px + rng.normal(0, noise_px, uv_px.shape), np.arange(len(board))))
    return Observations((1920, 1080), Board(board), out)


@pytest.mark.parametrize("bow", [(0.1, 0.0), (0.5, -0.3), (2.0, 1.0)])
def test_bow_recovered_and_focal_bias_removed(bow):
    obs = bowed_scene(bow)
    flat = calibrate(obs, CalibrationOptions(model="brown"))
    warped = calibrate(obs, CalibrationOptions(model="brown", board_warp=True))
    record = warped.quality["board_warp"]
    assert record["modelled"] and np.all(np.abs(np.array(record["bow_mm"]) - bow) < 0.05), record
    assert np.all(np.array(record["std_mm"]) < 0.02)
    assert abs(warped.fx - 1400.0) < 3 * warped.std["fx"] < abs(flat.fx - 1400.0)  # the bias is gone
    # the flat calibration says so, in the user's words
    warning = flat.quality["board_warp"]["warning"]
    assert "the board seems bowed by about" in warning and "--board-warp" in warning
    assert warning in flat.warnings


def test_flat_board_no_bow_warning():
    cal = calibrate(bowed_scene((0.0, 0.0), seed=2), CalibrationOptions(model="brown"))
    assert "warning" not in cal.quality["board_warp"]
    assert not any("bowed" in w for w in cal.warnings)
    assert np.all(np.abs(cal.quality["board_warp"]["bow_mm"]) < 0.05)


@pytest.mark.parametrize("bow", [(0.0, 0.0), (0.01, -0.005)])
def test_the_checks_one_step_reports_what_the_refit_would(bow, monkeypatch):
    """A bow within noise is estimated by one Gauss-Newton step from the flat fit: the refit to convergence
    (forced by BOW_STEP_SHARE = 0) finds the same bow, std and fx shift to a hundredth of their std."""
    from zhang_calib.core.solve import stages

    obs = bowed_scene(bow, seed=2)
    options = CalibrationOptions(model="brown", split_half=False)
    flat = calibrate(obs, options)
    step = stages.bow_check(obs, options, flat)
    monkeypatch.setattr(stages, "BOW_STEP_SHARE", 0.0)
    refit = stages.bow_check(obs, options, flat)
    std = np.array(refit["std_mm"])
    assert np.all(np.abs(np.array(refit["bow_mm"])) < 1.5 * std)  # the case the step stands for
    assert np.all(np.abs(np.subtract(step["bow_mm"], refit["bow_mm"])) < 0.01 * std)
    assert np.allclose(step["std_mm"], std, rtol=0.01)
    assert abs(step["fx_shift_px"] - refit["fx_shift_px"]) < 0.01 * flat.std["fx"]
    assert "warning" not in step and "warning" not in refit


@pytest.mark.slow
def test_auto_frees_the_bow_only_for_a_bowed_board():
    flat = calibrate(bowed_scene((0.0, 0.0), seed=3), CalibrationOptions())
    bowed = calibrate(bowed_scene((0.5, -0.3), seed=3), CalibrationOptions())
    assert not flat.options["board_warp"]
    skipped = next(r for r in flat.quality["model_selection"] if r["model"] == "brown+warp")
    assert skipped["cv_rms_px"] is None and skipped["note"].startswith("not tried: a flat board fits as well")
    from zhang_calib.exchange.summary import summary_text

    line = next(x for x in summary_text(flat).splitlines() if x.strip().startswith("brown+warp"))
    assert line.split()[1:3] == ["not", "tried:"]  # the summary tells a skip from a failure
    assert bowed.options["board_warp"] and bowed.options["chosen_model"] == "brown" == bowed.model
    assert [r["model"] for r in bowed.quality["model_selection"] if r["chosen"]] == ["brown+warp"]
    assert abs(bowed.fx - 1400.0) < 3 * bowed.std["fx"]


def test_weights_from_point_std_used_and_reported():
    """Per-point precision: a view's points known 4x worse count 16x less, and the report compares
    the detected precision with the residuals."""
    obs = bowed_scene((0.0, 0.0), seed=4, noise_px=0.0)
    rng = np.random.default_rng(1)
    views = []
    for i, v in enumerate(obs.views):
        std = np.full(len(v.point_ids), 0.4 if i % 3 == 0 else 0.1)
        views.append(View(v.name, v.image_points + rng.normal(size=v.image_points.shape) * std[:, None], v.point_ids, std))
    noisy = Observations(obs.image_size, obs.board, views)
    weighted = calibrate(noisy, CalibrationOptions(model="brown"))
    plain = calibrate(noisy, CalibrationOptions(model="brown", weigh_points=False))
    noise = weighted.quality["corner_noise"]
    assert noise["weighted"] and 0.7 < noise["ratio"] < 1.3, noise
    assert noise["unexplained_px"] < 0.05
    assert not plain.quality["corner_noise"]["weighted"]  # reported, not used
    assert plain.quality["corner_noise"]["estimated_px"] == pytest.approx(noise["estimated_px"])
    assert weighted.std["fx"] < 0.85 * plain.std["fx"]


def test_point_std_in_the_observations_file():
    obs = bowed_scene((0.0, 0.0), views=3)
    obs.views[0].point_std_px = np.full(len(obs.views[0].point_ids), 0.02)
    data = observations_to_json(obs)
    back = observations_from_json(data)
    assert np.allclose(back.views[0].point_std_px, 0.02) and back.views[1].point_std_px is None
    data["views"][0]["point_std_px"] = [0.02] * 3
    with pytest.raises(InputError, match="point_std_px must hold one positive number per image point"):
        observations_from_json(data)
    data["views"][0]["point_std_px"] = [-0.02] * len(obs.views[0].point_ids)
    with pytest.raises(InputError, match="point_std_px must hold one positive number per image point"):
        observations_from_json(data)


@pytest.mark.parametrize("tie_aspect", [False, True])
def test_the_bow_rows_grown_from_a_flat_stack_are_the_lifted_boards(tie_aspect):
    # board_warp.lifted_stack adds the bow's rows to a flat refinement's weighted stack; the reference is
    # the lifted board's own stack (camera_model.jacobian_stack with the bow at 0 and its basis).
    from zhang_calib.core.lens.camera_model import global_vector
    from zhang_calib.core.lens.distortion import full_vector
    from zhang_calib.core.solve import board_warp, refine, stages
    from zhang_calib.core.synthetic import random_scene

    obs, _, _ = random_scene(10, 9, 6, np.random.default_rng(4), noise_px=0.2)
    options = CalibrationOptions(model="brown")
    options.split_half = False
    cal = calibrate(obs, options)
    problem = stages.prepare(obs, options)
    g = global_vector(np.asarray(cal.K, float), full_vector(cal.model, cal.distortion))
    poses = np.array([np.concatenate([v.rvec, v.tvec]) for v in cal.views])
    param = refine.make_parametrisation(g, problem.free_names, tie_aspect=tie_aspect)
    sqrt_w = np.sqrt(problem.pts.valid * np.random.default_rng(5).uniform(0.5, 2.0, len(problem.pts.valid)))
    box = board_warp.extent(obs.board.object_points)
    flat, _ = refine._weighted_stack(g, poses, problem.pts, param, sqrt_w)
    grown = board_warp.lifted_stack(flat, poses, problem.pts, box, len(param.names))
    lifted, _ = refine._weighted_stack(g, poses, problem.pts, param, sqrt_w, lift=np.zeros(len(sqrt_w)),
                                       lift_basis=board_warp.basis(problem.pts.board, box))
    scale = np.abs(lifted).max(axis=(0, 2))
    assert grown.shape == lifted.shape
    assert np.all(np.abs(grown - lifted).max(axis=(0, 2)) <= 1e-13 * scale)


def test_the_bow_check_from_the_refinements_stack_is_the_bow_check_measured_afresh():
    from zhang_calib.core.solve import stages
    from zhang_calib.core.synthetic import random_scene

    obs, _, _ = random_scene(16, 9, 6, np.random.default_rng(6), noise_px=0.2)
    options = CalibrationOptions(model="brown")
    options.split_half = False
    solved = []
    cal = stages.calibrate_model(obs, options, solved=solved)
    assert stages._flat_stack(solved[0], stages.prepare(obs, options).pts, solved[0].linearised[1], solved[0].g,
                              solved[0].poses, solved[0].linearised[2] ** 2) is not None
    reused, afresh = stages.bow_check(obs, options, cal, solved[0]), stages.bow_check(obs, options, cal)
    assert reused["bow_mm"] == pytest.approx(afresh["bow_mm"], rel=1e-9, abs=1e-12)
    assert reused["std_mm"] == pytest.approx(afresh["std_mm"], rel=1e-9)
    assert reused["fx_shift_px"] == pytest.approx(afresh["fx_shift_px"], rel=1e-9, abs=1e-12)
