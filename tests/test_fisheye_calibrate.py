"""Calibrating wide lenses: the equidistant start, parity with cv2.fisheye.calibrate where it converges,
convergence where it does not, the Monte Carlo of the reported standard deviations, and the division
models.

Synthetic scenes (core/synthetic.py: fisheye_scene) put half the boards far out in the field, where a
fisheye user's frame corners are; 0.3 px of noise per axis, so a correct fit has an RMS of about
0.3 sqrt(2) = 0.42 px. A calibration "converged" when its RMS is at most 0.5 px and fx is within 1% of
the truth: a wrong minimum misses both by far.
"""
import cv2
import numpy as np
import pytest

from zhang_calib.core.solve import fisheye_init
from zhang_calib.core.solve.stages import EQUIDISTANT_START, prepare, seed
from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.solve.calibrate import calibrate
from zhang_calib.core.lens.distortion import full_vector
from zhang_calib.core.errors import NoPinholeCameraError
from zhang_calib.core.synthetic import fisheye_focal, fisheye_scene, random_scene

NAMES = ("fx", "fy", "cx", "cy", "k1", "k2", "k3", "k4")


def opencv_fisheye(obs, check_cond=False):
    """cv2.fisheye.calibrate with CALIB_FIX_SKEW and recomputed extrinsics, tight criteria: (rms, K, D)."""
    board = obs.board.object_points
    objects = [np.column_stack([board[v.point_ids], np.zeros(len(v.point_ids))]).reshape(-1, 1, 3) for v in obs.views]
    images = [v.image_points.reshape(-1, 1, 2) for v in obs.views]
    flags = cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC | cv2.fisheye.CALIB_FIX_SKEW
    if check_cond:
        flags |= cv2.fisheye.CALIB_CHECK_COND
    criteria = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 1000, 1e-15)
    rms, K, D, _, _ = cv2.fisheye.calibrate(objects, images, obs.image_size, np.zeros((3, 3)), np.zeros(4),
                                            flags=flags, criteria=criteria)
    return rms, K, D.ravel()


def converged(rms, K, K_true):
    return rms <= 0.5 and abs(K[0, 0] / K_true[0, 0] - 1) < 0.01


def test_equidistant_start_recovers_an_equidistant_lens_exactly():
    """No noise, k = 0, the principal point at the centre: the start is the lens itself."""
    rng = np.random.default_rng(4)
    obs, K, _ = fisheye_scene(8, 9, 6, rng, fov_deg=190.0, noise_px=0.0, k=(0, 0, 0, 0))
    centre = np.array([(obs.image_size[0] - 1) / 2, (obs.image_size[1] - 1) / 2])
    pts = prepare(obs, CalibrationOptions(model="fisheye")).pts
    f_true = np.sqrt(K[0, 0] * K[1, 1])
    # The scene's K is slightly off centre and fx != fy; with them put right the misfit is 0 there.
    K_start, poses, misfit = fisheye_init.equidistant_start(pts, obs.image_size, K[:2, 2], None, K[0, 0] / K[1, 1])
    assert K_start[0, 0] == pytest.approx(K[0, 0], rel=1e-6) and misfit < 1e-4  # golden section: 0.618^30
    # With the default centre it is still within a percent: good enough to start from.
    K_start, _, _ = fisheye_init.equidistant_start(pts, obs.image_size, centre)
    assert K_start[0, 0] == pytest.approx(f_true, rel=0.01)


@pytest.mark.parametrize("fov", [150.0, 200.0])
def test_the_seed_stage_starts_a_fisheye_within_5_percent(fov):
    rng = np.random.default_rng(11)
    obs, K, _ = fisheye_scene(20, 9, 6, rng, fov_deg=fov)
    start = seed(prepare(obs, CalibrationOptions(model="fisheye")))
    assert start.closed["K"][0, 0] == pytest.approx(K[0, 0], rel=0.05)
    assert start.g[0] == pytest.approx(K[0, 0], rel=0.05)  # after the alternation with k estimated


@pytest.mark.parametrize("fov, seed_value", [(120.0, 1), (150.0, 2), (180.0, 3)])
def test_fisheye_model_gives_opencvs_answer(fov, seed_value):
    """Where OpenCV converges (every ray in front of the camera), the same minimum: K within 0.01 px,
    coefficients within 1e-4."""
    rng = np.random.default_rng(seed_value)
    obs, K, _ = fisheye_scene(20, 9, 6, rng, fov_deg=fov, edge_share=0.3)
    cal = calibrate(obs, CalibrationOptions(model="fisheye"))
    rms, K_cv, D_cv = opencv_fisheye(obs)
    ours = np.array([cal.distortion[n] for n in ("k1", "k2", "k3", "k4")])
    print(f"{fov:.0f} deg: |dK| {np.abs(K_cv - cal.K).max():.2e} px, |dk| {np.abs(D_cv - ours).max():.2e}, "
          f"RMS {cal.rms_px:.5f} / {rms:.5f} px")
    assert np.abs(K_cv - cal.K).max() < 0.01
    assert np.abs(D_cv - ours).max() < 1e-4
    assert cal.rms_px == pytest.approx(rms, abs=1e-6)


def test_converges_where_opencv_fails():
    """200 degree lenses with boards out to the frame corners, past 90 degrees from the axis: OpenCV's
    start goes through pinhole points and homographies, ours through rays."""
    trials = 10
    ours = opencv_plain = opencv_cond = 0
    for i in range(trials):
        rng = np.random.default_rng(1000 + i)
        obs, K, _ = fisheye_scene(20, 9, 6, rng, fov_deg=200.0)
        cal = calibrate(obs, CalibrationOptions(model="fisheye"))
        ours += converged(cal.rms_px, cal.K, K)
        for check_cond in (False, True):
            try:
                rms, K_cv, _ = opencv_fisheye(obs, check_cond)
                success = converged(rms, K_cv, K)
            except cv2.error:
                success = False
            if check_cond:
                opencv_cond += success
            else:
                opencv_plain += success
    print(f"200 deg, {trials} sets of 20 views: ours {ours}/{trials}, cv2.fisheye.calibrate {opencv_plain}/{trials}, "
          f"with CALIB_CHECK_COND {opencv_cond}/{trials}")
    assert ours == trials
    assert opencv_cond < trials and opencv_plain < trials


@pytest.mark.slow
@pytest.mark.parametrize("fov", [120.0, 180.0, 200.0])
def test_monte_carlo_parameters_within_3_sigma(fov):
    """15-40 views, 0.3 px noise: every parameter within 3 reported sigma of the truth in at least 95%
    of the seeds, and the reported sigma near the real spread: the z-scores' std within 0.5-1.5, three
    standard errors of a std from 20 samples (16% each)."""
    seeds, within, z = 20, 0, []
    for i in range(seeds):
        rng = np.random.default_rng(500 + i)
        obs, K, k = fisheye_scene(int(rng.integers(15, 41)), 9, 6, rng, fov_deg=fov)
        cal = calibrate(obs, CalibrationOptions(model="fisheye"))
        truth = dict(fx=K[0, 0], fy=K[1, 1], cx=K[0, 2], cy=K[1, 2], **dict(zip(("k1", "k2", "k3", "k4"), k)))
        estimate = dict(fx=cal.fx, fy=cal.fy, cx=cal.cx, cy=cal.cy, **cal.distortion)
        scores = [(estimate[n] - truth[n]) / cal.std[n] for n in NAMES]
        z.append(scores)
        within += max(abs(s) for s in scores) < 3.0
    spread = np.array(z).std(axis=0)
    print(f"{fov:.0f} deg: {within}/{seeds} seeds within 3 sigma; z std {dict(zip(NAMES, spread.round(2)))}")
    assert within >= 0.95 * seeds
    assert np.all((spread > 0.5) & (spread < 1.5))


def test_fisheye_options_hold_what_they_say():
    rng = np.random.default_rng(21)
    obs, K, _ = fisheye_scene(15, 9, 6, rng, fov_deg=180.0)
    W, H = obs.image_size
    held = calibrate(obs, CalibrationOptions(model="fisheye", fix_principal_point=True, fix_aspect=True,
                                             fixed={"k4": 0.0}))
    assert (held.cx, held.cy) == ((W - 1) / 2, (H - 1) / 2) and held.fx == held.fy
    assert held.distortion["k4"] == 0.0 and "k4" not in held.std
    fixed = calibrate(obs, CalibrationOptions(model="fisheye", fixed={"fx": K[0, 0], "fy": K[1, 1]}))
    assert (fixed.fx, fixed.fy) == (K[0, 0], K[1, 1]) and fixed.rms_px < 0.5


def test_fisheye_focal_of_a_field_of_view():
    # An equidistant 180 degree diagonal lens puts the frame corner at pi/2 radians from the axis.
    assert fisheye_focal(180.0, (1280, 960)) == pytest.approx(800.0 / (np.pi / 2))


@pytest.mark.parametrize("model, truth", [("division1", {"k1": 0.22}), ("division2", {"k1": 0.25, "k2": -0.02})])
def test_division_models_recover_their_lens(model, truth):
    seeds, within = 10, 0
    for i in range(seeds):
        rng = np.random.default_rng(40 + i)
        obs, K, _ = random_scene(15, 9, 6, rng, noise_px=0.3, full=full_vector(model, truth), model=model)
        cal = calibrate(obs, CalibrationOptions(model=model))
        scores = [(cal.distortion[n] - v) / cal.std[n] for n, v in truth.items()]
        scores += [(cal.fx - K[0, 0]) / cal.std["fx"], (cal.cx - K[0, 2]) / cal.std["cx"]]
        within += max(abs(s) for s in scores) < 3.0
        assert cal.rms_px < 0.5
    assert within >= 9


def test_a_strong_division_lens_starts_from_the_equidistant_lens_and_auto_chooses_it():
    """Boards bent this far (division k1 = 0.5 at fx = 420 px) give Zhang's closed form no pinhole camera:
    the distortion models then start from the equidistant lens and recover the truth, and auto, told so,
    tries the division models, where every polynomial's held-out error is over twice the noise's."""
    K = np.array([[420.0, 0.0, 647.3], [0.0, 421.0, 475.9], [0.0, 0.0, 1.0]])
    obs, _, _ = random_scene(20, 9, 6, np.random.default_rng(70), noise_px=0.3, K=K, spread=0.3,
                             full=full_vector("division1", {"k1": 0.5}), model="division1")
    with pytest.raises(NoPinholeCameraError, match="negative focal length squared"):
        calibrate(obs, CalibrationOptions(model="none"))  # no distortion: nothing to start from the rays
    cal = calibrate(obs, CalibrationOptions(model="division1"))
    assert cal.closed_form["start"] == EQUIDISTANT_START
    assert abs(cal.distortion["k1"] - 0.5) < 3 * cal.std["k1"] and abs(cal.fx - 420.0) < 3 * cal.std["fx"]
    auto = calibrate(obs, CalibrationOptions(model="auto"))
    table = {row["model"]: row for row in auto.quality["model_selection"]}
    assert auto.model == "division1" and table["division1"]["chosen"]
    assert table["division1"]["cv_rms_px"] < 0.5 and min(table[m]["cv_rms_px"] for m in ("radial3", "brown")) > 0.8


@pytest.mark.parametrize("fov, expected", [(180.0, "fisheye"), (200.0, "fisheye")])
def test_auto_tries_the_fisheye_for_a_wide_lens_and_chooses_it(fov, expected):
    """Past 100 degrees auto fits the fisheye after its polynomial candidates; on these lenses the
    polynomials' held-out errors are pixels (the fisheye's is the noise's 0.42 px), so it wins."""
    obs, _, _ = fisheye_scene(20, 9, 6, np.random.default_rng(5), fov_deg=fov)
    cal = calibrate(obs, CalibrationOptions(model="auto"))
    table = {row["model"]: row for row in cal.quality["model_selection"]}
    assert cal.model == expected and table["fisheye"]["chosen"]
    assert table["fisheye"]["cv_rms_px"] < 0.5 < min(table[m]["cv_rms_px"] for m in ("radial2", "brown"))
    assert cal.quality["trusted"]["fraction"] > 0.5  # the quality figures exist for the fisheye too
