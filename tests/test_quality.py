"""Where the lens is known (core/trust/quality.py): the predicted projection uncertainty against the spread
of repeated calibrations, the trusted region on real and synthetic boards, coverage.

The Monte Carlo: 15 noise-free views of a 9 x 6 board, 0.3 px of fresh noise per trial, 100 trials;
a std estimated from 100 samples is good to about 7 % (1 / sqrt(2 * 100)), so the issue's 25 % leaves
room for the linearisation, not for a wrong formula (a missing pose marginalisation is off by 2x).
"""
from pathlib import Path

import numpy as np
import pytest

from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.solve.calibrate import calibrate
from zhang_calib.core.io import calibration_from_json, calibration_to_json
from zhang_calib.core.trust.quality import TRUST_THRESHOLD_PX, grid, trusted_mask
from zhang_calib.core.synthetic import projection_monte_carlo, random_scene

LEFT = Path(__file__).parent / "data" / "opencv-left"

SCENES = {
    # Boards across the frame (their corners' hull covers about half of it) ...
    "across the frame": dict(board_fraction=0.5, spread=0.3),
    # ... and boards that stay in the middle: the frame corners are a long extrapolation.
    "in the centre": dict(board_fraction=0.35, spread=0.03),
}


@pytest.fixture(scope="module", params=list(SCENES))
def monte_carlo(request):
    obs, K, full = random_scene(15, 9, 6, np.random.default_rng(4), noise_px=0.0, **SCENES[request.param])
    return request.param, projection_monte_carlo(obs, K, full, "brown", trials=100, noise_px=0.3, seed=1)


@pytest.mark.parametrize("variant", ["fixed", "aligned"])
def test_predicted_projection_std_matches_the_monte_carlo(monte_carlo, variant):
    name, result = monte_carlo
    predicted, measured = result[variant]
    ratio = predicted / measured
    covered = result["covered"]
    # Inside the board's coverage and outside it, the frame corners included, in every cell.
    assert covered.any() and (~covered).any()
    assert np.all((ratio > 0.75) & (ratio < 1.25)), (name, variant, ratio.min(), ratio.max())


def test_the_aligned_variant_leaves_the_principal_points_own_uncertainty_out(monte_carlo):
    _, result = monte_carlo
    fixed, _ = result["fixed"]
    aligned, _ = result["aligned"]
    covered = result["covered"]
    # Inside the coverage a small rotation absorbs most of what a fixed ray carries.
    assert np.median(aligned[covered]) < 0.5 * np.median(fixed[covered])


@pytest.fixture(scope="module")
def sample_observations():
    from zhang_calib.core.patterns import BoardSpec
    from zhang_calib.detect import detect_photos

    return detect_photos([LEFT], BoardSpec("chessboard", 9, 6, "25mm"), workers=1).observations


def test_the_sample_frame_is_trusted_where_the_board_was_and_a_little_beyond(sample_observations):
    """OpenCV's 12 sample photos with radial2: their corners' hull covers about 43 % of the frame. At
    the 1 px threshold all of it is trusted, and the frame a square and a half beyond it; the rest
    (the left edge and corners, where no corner was seen) is not, whatever the std says: about three
    quarters of the frame (docs/theory.md)."""
    from zhang_calib.core.lens.observed_hull import observed_hull_mask

    cal = calibrate(sample_observations, CalibrationOptions(model="radial2"))
    quality = cal.quality
    assert quality["trusted"]["threshold_px"] == TRUST_THRESHOLD_PX
    assert 0.70 <= quality["trusted"]["fraction"] <= 0.80, quality["trusted"]["untrusted_by"]
    mask = trusted_mask(cal)
    hull = observed_hull_mask(cal)
    assert mask.shape == (480, 640) and abs(mask.mean() - quality["trusted"]["fraction"]) < 0.005
    assert mask[hull].mean() > 0.99 and mask.sum() > 1.5 * hull.sum()
    assert quality["trusted"]["untrusted_by"]["no_data"] > 0.2 > quality["trusted"]["untrusted_by"]["std"]
    assert 0.5 < quality["coverage"]["covered_fraction"] < 0.7
    assert quality["coverage"]["cells"] == [10, 10]
    low, median, high = quality["coverage"]["tilt_deg"]
    assert 10 < low < median < high < 50


def test_the_corners_of_a_frame_the_boards_never_reached_are_not_trusted():
    obs, _, _ = random_scene(15, 9, 6, np.random.default_rng(4), noise_px=0.3, **SCENES["in the centre"])
    cal = calibrate(obs, CalibrationOptions(model="brown"))
    mask = trusted_mask(cal)
    w, h = cal.image_size
    for x, y in ((0, 0), (w - 1, 0), (0, h - 1), (w - 1, h - 1)):
        assert not mask[y, x]
    assert mask[h // 2, w // 2]  # the middle, where every board was
    # Each corner's std is large, or unknown: the fitted lens folds back before it (no ray reaches it).
    assert all(std is None or std > TRUST_THRESHOLD_PX for std in cal.quality["corner_std_aligned_px"])
    assert cal.quality["coverage"]["radius_fraction"] < 0.5


def test_the_quality_object_is_saved_and_read_back(sample_observations):
    cal = calibrate(sample_observations, CalibrationOptions(model="radial2"))
    data = calibration_to_json(cal)
    layout = data["quality"]["projection_std_aligned_px"]
    (x0, y0), step, xs, ys = grid(cal.image_size)
    assert layout["step_px"] == step == 16 and layout["origin"] == [x0, y0]
    assert len(layout["values"]) == len(ys) and len(layout["values"][0]) == len(xs)
    again = calibration_from_json(data)
    assert again.quality == data["quality"] and again.rms_px_all == cal.rms_px_all
    # A file written before the quality object existed still reads, without one.
    del data["quality"], data["rms_px_all"]
    old = calibration_from_json(data)
    assert old.quality is None and old.rms_px_all is None and trusted_mask(old) is None
