"""Frame choice: the linearised covariance it rests on, the blur and duplicate rules, and the result
against evenly spaced frames.

The covariance is checked against the core's own standard deviations, the corner Jacobian against
finite differences, and the choice against evenly spaced frames of the same clip at the same count,
each set calibrated and its corner projection std taken from its own covariance.
"""
import re

import numpy as np
import pytest

from video_clips import SPEC, clip_report
from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.solve.calibrate import calibrate
from zhang_calib.core.lens.camera_model import GLOBAL_NAMES, split_global
from zhang_calib.core.lens.projection import project
from zhang_calib.core.synthetic import random_scene
from zhang_calib.core.views import NOT_DETECTED
from zhang_calib.detect.frame_choice import (BLUR_FLOOR_PX, BLURRED, CHOSEN, DUPLICATE, DUPLICATE_FRACTION,
                                             NOT_CHOSEN, WINDOW_FRACTION, Candidate, blur_limit, choose_frames, evenly_spaced)
from zhang_calib.detect.view_information import (Linearisation, calibration_corner_std, calibration_covariance,
                                                 corner_jacobians, frame_corners, rms, undistort_normalised)


@pytest.fixture(scope="module")
def scene():
    return random_scene(12, 9, 6, np.random.default_rng(3))[0]


@pytest.mark.parametrize("options", [CalibrationOptions(), CalibrationOptions(model="radial3", fix_aspect=True),
                                     CalibrationOptions(free_skew=True, fixed={"k3": 0.0})])
def test_the_covariance_gives_the_core_s_standard_deviations(scene, options):
    """Against the core's pixel-noise std: frame choice predicts a set's std from information that adds
    up over frames (detect/frame_choice.py), which the views' own disagreement, measured only once a
    set is fitted, does not (core/trust/view_jackknife.py; the core reports the larger of the two)."""
    cal = calibrate(scene, options)
    lin, covariance = calibration_covariance(cal, scene)
    cov_g = lin.param.columns @ covariance @ lin.param.columns.T
    noise_std = cal.quality["view_agreement"]["std_pixel_noise"]
    for i in lin.param.touched_rows:
        assert np.sqrt(cov_g[i, i]) == pytest.approx(noise_std[GLOBAL_NAMES[i]], rel=1e-8)
        assert cal.std[GLOBAL_NAMES[i]] >= noise_std[GLOBAL_NAMES[i]] * (1 - 1e-12)


def test_the_corner_jacobian_is_the_derivative_of_the_fixed_ray_s_projection(scene):
    lin = Linearisation.of_calibration(calibrate(scene))
    K, full = split_global(lin.g)
    corners = frame_corners(lin.image_size)
    y = (corners[:, 1] - K[1, 2]) / K[1, 1]
    x = (corners[:, 0] - K[0, 2]) / K[0, 0]
    rays = undistort_normalised(np.column_stack([x, y]), full)
    assert np.abs(project(K, full, np.zeros(3), np.array([0.0, 0.0, 1.0]), rays) - corners).max() < 1e-6

    def corners_at(c):
        K, full = split_global(lin.param.globals(c))
        return project(K, full, np.zeros(3), np.array([0.0, 0.0, 1.0]), rays)

    c0 = lin.param.free_values(lin.g)
    J = corner_jacobians(lin)
    for k in range(len(c0)):
        step = 1e-6 * max(abs(c0[k]), 1e-3)
        plus, minus = c0.copy(), c0.copy()
        plus[k] += step
        minus[k] -= step
        numeric = (corners_at(plus) - corners_at(minus)) / (2 * step)
        assert np.allclose(J[:, :, k], numeric, rtol=1e-5, atol=1e-6 * np.abs(numeric).max()), lin.param.names[k]


def test_the_blur_limit_follows_the_clip_s_sharpest_frames():
    assert blur_limit([None, None]) is None
    assert blur_limit([0.3] * 20 + [2.0] * 80) == BLUR_FLOOR_PX  # very sharp footage: the floor
    assert blur_limit([0.8] * 20 + [1.5] * 80) == pytest.approx(2.0 * 0.8)  # twice the 10th percentile


def test_evenly_spaced():
    assert evenly_spaced(3, 10) == [0, 4, 9] or evenly_spaced(3, 10) == [0, 5, 9]
    assert evenly_spaced(20, 5) == [0, 1, 2, 3, 4]
    assert evenly_spaced(1, 9) == [4]


@pytest.fixture(scope="module")
def report():
    return clip_report()


def _candidates(report):
    return [Candidate(r.name, r.points, r.ids, r.spread, r.window) for r in report.frames if r.points is not None]


def test_every_frame_left_out_says_why(report):
    points = {r.name: r.points for r in report.frames if r.points is not None}
    limit = report.choice.blur_limit_px
    duplicate_px = DUPLICATE_FRACTION * np.hypot(640, 480)
    spread = {r.name: r.spread for r in report.frames if r.points is not None}
    window = {r.name: r.window for r in report.frames if r.points is not None}
    counts = {s: 0 for s in (CHOSEN, BLURRED, DUPLICATE, NOT_CHOSEN)}
    for p in report.photos:
        if p.status == NOT_DETECTED:
            continue
        counts[p.status] += 1
        if p.status == BLURRED:
            assert "blurred: its edges spread over" in p.reason
            assert spread[p.view_name] > min(limit, WINDOW_FRACTION * window[p.view_name])  # the clip's, or the frame's own
        elif p.status == DUPLICATE:
            other = p.reason.split("near duplicate of ")[1].split(" ")[0]
            assert report.photos[[q.view_name for q in report.photos].index(other)].status == CHOSEN
            apart = np.sqrt(np.mean(np.sum((points[p.view_name] - points[other]) ** 2, axis=1)))
            assert apart < duplicate_px
        elif p.status == NOT_CHOSEN:
            said = re.search(r"not chosen: it would (lower|raise) the corner projection std by (only )?(-?[\d.]+) %",
                             p.reason)
            assert said and float(said.group(3)) >= 0 and (said.group(1) == "lower") == bool(said.group(2)), p.reason
    assert all(counts.values()), counts
    assert report.choice.stopped


def _even_calibration(report, names):
    obs = report.observations_of(names)
    return rms(calibration_corner_std(calibrate(obs), obs))


def test_chosen_frames_beat_evenly_spaced_ones_at_the_same_count(report):
    """Every set at the scan's corners (observations_of), as frame choice compared and predicted them;
    the chosen frames as calibrated, placed by the symmetry fit, do better still."""
    names = [v.name for v in report.observations.views]
    chosen = report.observations_of(names)
    chosen_std = _even_calibration(report, names)
    count = len(chosen.views)
    assert 8 <= count <= 60
    # The naive ways: every k-th frame that shows the board, or every k-th of those that are not blurred.
    with_board = [p.view_name for p in report.photos if p.status != NOT_DETECTED]
    sharp = [p.view_name for p in report.photos if p.status in (CHOSEN, DUPLICATE, NOT_CHOSEN)]
    for pool in (with_board, sharp):
        even = _even_calibration(report, [pool[i] for i in evenly_spaced(count, len(pool))])
        assert chosen_std < 0.9 * even, (chosen_std, even)
    # The choice predicted its own std from the first estimate; the calibration agrees.
    assert report.choice.corner_std_px == pytest.approx(chosen_std, rel=0.3)
    placed = report.observations
    assert rms(calibration_corner_std(calibrate(placed), placed)) < 0.5 * chosen_std


def test_fewer_chosen_frames_still_beat_as_many_evenly_spaced(report):
    candidates = _candidates(report)
    choice = choose_frames(candidates, SPEC.board(), (640, 480), max_frames=8)
    assert len(choice.chosen) == 8 and choice.stopped == "--max-frames 8 were chosen"
    names = [candidates[i].name for i in sorted(choice.chosen)]
    chosen = _even_calibration(report, names)
    sharp = [candidates[i].name for i, (status, _) in enumerate(choice.verdicts) if status != BLURRED]
    assert chosen < 0.9 * _even_calibration(report, [sharp[i] for i in evenly_spaced(8, len(sharp))])


def test_a_degenerate_clip_falls_back_to_evenly_spaced_frames(report):
    one = next(r for r in report.frames if r.points is not None)
    same = [Candidate(f"still#{k}", one.points, one.ids, 0.6, 3) for k in range(30)]
    choice = choose_frames(same, SPEC.board(), (640, 480), max_frames=5)
    assert [s for s, _ in choice.verdicts].count(CHOSEN) == 5
    assert choice.warnings and choice.warnings[0].startswith(
        "frames were spread evenly instead of chosen: the first estimate failed (")
