"""Tracking and sharpness on synthetic views whose points and blur are known exactly.

Views come from detect/synthetic.py (warped at 4x, area-averaged, pixel centres aligned), so the
truth of every corner is exact; blur is added with known kernels.
"""
import cv2
import numpy as np
import pytest

from zhang_calib.core.patterns import BoardSpec
from zhang_calib.detect.sharpness import edge_spread_px
from zhang_calib.detect.synthetic import add_noise, apply_homography, pose_homography, render_view
from zhang_calib.detect.tracking import TrackingCopy, track_board
from zhang_calib.targets import render_pattern

SPEC = BoardSpec("chessboard", 9, 6, "25mm")
SIZE = (800, 600)
K = np.array([[700.0, 0.0, 399.5], [0.0, 700.0, 299.5], [0.0, 0.0, 1.0]])


def view(tvec, rvec=(0.2, -0.15, 0.1), noise=1.0, seed=0):
    """(gray, truth (54, 2)) of the board at a pose."""
    image, ppm, origin = render_pattern(SPEC, 64)
    H = pose_homography(K, np.array(rvec), np.array(tvec))
    gray = render_view(image, ppm, origin, H, SIZE)
    return add_noise(gray, noise, seed, blur_sigma=0.5), apply_homography(H, SPEC.object_points())


def test_a_tracked_board_lands_on_the_true_corners():
    before, truth_before = view([-0.1, -0.07, 0.45])
    after, truth_after = view([-0.088, -0.064, 0.44], rvec=(0.22, -0.13, 0.12), seed=1)  # 15-20 px further on
    points, why = track_board(TrackingCopy.of(before), TrackingCopy.of(after), truth_before, np.arange(54), SPEC)
    assert why == ""
    assert np.abs(points - truth_after).max() < 0.1


def test_a_board_that_slipped_by_a_square_is_not_kept():
    before, truth = view([-0.1, -0.07, 0.45])
    grid = truth.reshape(6, 9, 2)
    step = grid[:, 1] - grid[:, 0]
    shifted = (grid + step[:, None, :]).reshape(-1, 2)  # every point one corner to the right
    points, why = track_board(TrackingCopy.of(before), TrackingCopy.of(before), shifted, np.arange(54), SPEC)
    assert points is None and why in ("the tracked corners are no longer the whole board", "a point slid off its corner")


def test_a_board_leaving_the_frame_is_not_kept():
    before, truth = view([-0.1, -0.07, 0.45])
    moved = np.roll(before, 790 - int(truth[:, 0].max()), axis=1)  # its right column 10 px from the edge
    points, why = track_board(TrackingCopy.of(before), TrackingCopy.of(moved), truth, np.arange(54), SPEC)
    assert points is None


@pytest.mark.parametrize("sigma", [0.0, 1.0, 2.0])
def test_the_edge_spread_follows_a_gaussian_blur(sigma):
    gray, truth = view([-0.1, -0.07, 0.45], noise=0.5)
    sharp = edge_spread_px(gray, truth, np.arange(54), SPEC)
    assert 0.4 < sharp < 0.8  # the 0.5 px blur of the view, the pixel, the interpolation
    # The noise floor trims a Gaussian's tails: it reads 4-6 % low (sharpness.py).
    blurred = cv2.GaussianBlur(gray, (0, 0), sigma) if sigma else gray
    expected = np.hypot(sharp, sigma)
    assert edge_spread_px(blurred, truth, np.arange(54), SPEC) == pytest.approx(expected, rel=0.08)


def test_the_edge_spread_sees_a_smear_in_one_direction():
    """A horizontal smear of L px spreads the edges across it by L / sqrt(12) and leaves the others."""
    gray, truth = view([-0.1, -0.07, 0.45], rvec=(0.0, 0.0, 0.0), noise=0.5)
    sharp = edge_spread_px(gray, truth, np.arange(54), SPEC)
    length = 8
    smeared = cv2.filter2D(gray, -1, np.full((1, length), 1.0 / length), borderType=cv2.BORDER_REPLICATE)
    spread = edge_spread_px(smeared, truth, np.arange(54), SPEC)
    assert spread == pytest.approx(np.hypot(sharp, length / np.sqrt(12)), rel=0.08)


def test_circle_grids_have_no_edge_spread():
    spec = BoardSpec("acircles", 4, 11, "20mm")
    assert edge_spread_px(np.zeros((10, 10), np.uint8), np.zeros((44, 2)), np.arange(44), spec) is None


def test_a_clips_full_detection_places_corners_as_tracking_does():
    """A clip's full detection (video._search) stops at cornerSubPix, the refiner tracking uses, so
    frame choice compares frames placed alike; a photo's detection goes on to the symmetry fit."""
    from zhang_calib.detect.photo import detect_points
    from zhang_calib.detect.refine import chessboard_half_window, refine_corners, square_size_px
    from zhang_calib.detect.video import _search

    gray, truth = view([-0.1, -0.07, 0.45])
    points, ids, why = _search(gray, SPEC)
    assert why == "" and np.abs(points - truth).max() < 0.1
    half = chessboard_half_window(square_size_px(SPEC.object_points(), points, SPEC.square))
    assert np.abs(refine_corners(gray, points, half) - points).max() < 1e-3  # already cornerSubPix's fixed point
    photo, _, std = detect_points(gray, SPEC)
    assert std is not None and np.abs(photo - points).max() > 1e-3
