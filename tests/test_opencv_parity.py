"""OpenCV as the oracle: the same corners through cv2.calibrateCamera(flags=0) and through us.

Corners come from OpenCV's classic detector with cornerSubPix((5, 5), 30 iterations, eps 0.1), the
settings of the reference figures in tests/data/opencv-left/SOURCE.md; the board is 9 x 6 inner
corners of 1 unit.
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
