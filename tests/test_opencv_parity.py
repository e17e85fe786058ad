"""OpenCV as the oracle: the same corners through cv2.calibrateCamera(flags=0) and through us.

Corners come from OpenCV's classic detector with cornerSubPix((5, 5), 30 iterations, eps 0.1), the
settings of the reference figures in tests/data/opencv-left/SOURCE.md; the board is 9 x 6 inner
corners of 1 unit. These corners carry no precision, so every point weighs alike, as in OpenCV.

Our own detection's corners carry each one's precision (point_std_px), which calibrateCamera has no
use for: with weigh_points=False (`--unweighted`) they too give calibrateCamera's answer; the default
weighs them, and its answer differs from calibrateCamera's by a small part of its own uncertainty.
"""
from pathlib import Path

import cv2
import numpy as np
import pytest

from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.solve.calibrate import calibrate
from zhang_calib.core.types import Board, Observations, View

PHOTOS = sorted((Path(__file__).parent / "data" / "opencv-left").glob("left*.jpg"))
CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.1)


@pytest.fixture(scope="module")
def corners():
    board = np.zeros((54, 3), np.float32)
    board[:, :2] = np.mgrid[0:9, 0:6].T.reshape(-1, 2)
    found = []
    for path in PHOTOS:
        gray = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        ok, c = cv2.findChessboardCorners(gray, (9, 6))
        assert ok, path.name
        found.append(cv2.cornerSubPix(gray, c, (5, 5), (-1, -1), CRITERIA))
    return board, found


@pytest.fixture(scope="module")
def both(corners):
    board, found = corners
    rms, K, dist, _, _ = cv2.calibrateCamera([board] * len(found), found, (640, 480), None, None, flags=0)
    views = [View(p.name, c.reshape(-1, 2).astype(float), np.arange(54)) for p, c in zip(PHOTOS, found)]
    ours = calibrate(Observations((640, 480), Board(board[:, :2].astype(float)), views), CalibrationOptions("brown"))
    return ours, (rms, K, dist.ravel())


def test_intrinsics_equal_opencv(both):
    ours, (_, K, _) = both
    assert ours.fx == pytest.approx(K[0, 0], abs=0.01)
    assert ours.fy == pytest.approx(K[1, 1], abs=0.01)
    assert ours.cx == pytest.approx(K[0, 2], abs=0.01)
    assert ours.cy == pytest.approx(K[1, 2], abs=0.01)
    assert ours.skew == 0.0


def test_coefficients_equal_opencv_in_opencv_order(both):
    ours, (_, _, dist) = both
    assert list(ours.distortion) == ["k1", "k2", "p1", "p2", "k3"]
    assert np.array(list(ours.distortion.values())) == pytest.approx(dist[:5], abs=1e-4)


def test_rms_equals_opencv(both):
    ours, (rms, _, _) = both
    assert ours.rms_px == pytest.approx(rms, abs=1e-5)


def test_against_the_published_reference_figures(both):
    # tests/data/opencv-left/SOURCE.md, measured with OpenCV 4.11.
    ours, _ = both
    assert ours.rms_px == pytest.approx(0.19803, abs=1e-5)
    assert (ours.fx, ours.fy, ours.cx, ours.cy) == pytest.approx((532.784, 532.907, 342.363, 234.479), abs=1e-3)
    assert ours.distortion["k1"] == pytest.approx(-0.28306, abs=1e-5)
    assert ours.distortion["k3"] == pytest.approx(0.13863, abs=1e-5)


def test_per_view_rms_combine_to_the_total(both):
    ours, _ = both
    per_view = np.array([v.rms_px for v in ours.views])
    assert np.sqrt(np.mean(per_view ** 2)) == pytest.approx(ours.rms_px, rel=1e-12)  # same points per view


@pytest.fixture(scope="module")
def detected():
    """Our detection of the same photos (corners with point_std_px), and calibrateCamera on its corners."""
    from zhang_calib.core.patterns import BoardSpec
    from zhang_calib.detect import detect_photos

    obs = detect_photos([PHOTOS[0].parent], BoardSpec("chessboard", 9, 6, "25mm"), workers=1).observations
    assert all(v.point_std_px is not None for v in obs.views)
    board = np.column_stack([obs.board.object_points, np.zeros(len(obs.board.object_points))]).astype(np.float32)
    corners = [v.image_points.astype(np.float32).reshape(-1, 1, 2) for v in obs.views]
    rms, K, dist, _, _ = cv2.calibrateCamera([board] * len(corners), corners, obs.image_size, None, None, flags=0)
    return obs, (rms, K, dist.ravel())


def test_our_corners_unweighted_equal_opencv_on_them(detected):
    obs, (rms, K, dist) = detected
    ours = calibrate(obs, CalibrationOptions("brown", weigh_points=False))
    assert "corner_noise" in ours.quality and not ours.quality["corner_noise"]["weighted"]
    assert ours.rms_px == pytest.approx(rms, abs=1e-5)
    assert (ours.fx, ours.fy, ours.cx, ours.cy) == pytest.approx((K[0, 0], K[1, 1], K[0, 2], K[1, 2]), abs=0.01)
    assert np.array(list(ours.distortion.values())) == pytest.approx(dist[:5], abs=1e-4)


def test_our_corners_weighted_stay_within_their_uncertainty_of_opencv(detected):
    """The default weighs each corner by its precision: not calibrateCamera's answer, but within a
    standard deviation of it in every intrinsic (docs/accuracy.md has the figures), and its RMS (every
    point alike) at most 1% above the least-squares one, which is the least any solution can have."""
    obs, (rms, K, dist) = detected
    ours = calibrate(obs, CalibrationOptions("brown"))
    assert ours.quality["corner_noise"]["weighted"]
    for name, theirs in zip(("fx", "fy", "cx", "cy"), (K[0, 0], K[1, 1], K[0, 2], K[1, 2])):
        assert abs(getattr(ours, name) - theirs) < ours.std[name], (name, getattr(ours, name), theirs)
    assert rms <= ours.rms_px < 1.01 * rms
