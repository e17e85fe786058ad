"""Detection on a real fisheye's photos (tests/data/gopro-fisheye: a GoPro Hero3+ Black, 15 x 9 corners).

Real photos have no truth: our corners are judged against OpenCV's best detectors by the calibration
they give, every point weighed alike, with the fisheye model (OpenCV's). bench/public_sets.py adds the
held-out error and OpenCV's own solver (docs/detection.md, "Against OpenCV's detectors on real photos").
"""
from pathlib import Path

import cv2
import numpy as np
import pytest

from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.patterns import BoardSpec
from zhang_calib.core.solve.calibrate import calibrate
from zhang_calib.core.types import Observations, View
from zhang_calib.core.views import DETECTED, NOT_DETECTED
from zhang_calib.detect import detect_photos
from zhang_calib.detect.ordering import canonical_order

GOPRO = Path(__file__).parent / "data" / "gopro-fisheye"
SPEC = BoardSpec("chessboard", 15, 9, "26mm")
NOT_FOUND = {"3D_L0486.JPG", "3D_L0496.JPG"}  # tests/data/gopro-fisheye/SOURCE.md
OPTIONS = CalibrationOptions(model="fisheye", weigh_points=False, split_half=False)


@pytest.fixture(scope="module")
def report():
    return detect_photos([GOPRO], SPEC, workers=1)


@pytest.mark.slow  # detecting the 24 photos takes 8-10 s
def test_every_photo_with_the_whole_board_is_detected(report):
    status = {p.view_name: p.status for p in report.photos}
    assert len(status) == 24
    assert {n for n, s in status.items() if s == NOT_DETECTED} == NOT_FOUND
    assert all(s == DETECTED for n, s in status.items() if n not in NOT_FOUND)
    assert all(len(v.point_ids) == 135 for v in report.observations.views)


def opencv_views(names, detector):
    views = []
    for name in names:
        gray = cv2.imread(str(GOPRO / name), cv2.IMREAD_GRAYSCALE)
        if detector == "classic":
            found, corners = cv2.findChessboardCorners(gray, SPEC.pattern_size,
                                                       flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
            assert found, name
            criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.001)
            corners = cv2.cornerSubPix(gray, corners, (5, 5), (-1, -1), criteria)
        else:
            found, corners = cv2.findChessboardCornersSB(gray, SPEC.pattern_size, flags=cv2.CALIB_CB_NORMALIZE_IMAGE
                                                         | cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY)
            assert found, name
        points = canonical_order(corners.reshape(-1, 2).astype(float), "chessboard", SPEC.cols, SPEC.rows, gray)
        views.append(View(name, points, np.arange(SPEC.point_count)))
    return views


@pytest.mark.slow
def test_our_corners_fit_the_fisheye_better_than_opencvs(report):
    """OpenCV's best paths here are the classic detector + cornerSubPix (5, 5) and SB with
    CALIB_CB_ACCURACY; ours gives a lower RMS than either (measured 0.2979 against 0.3029 and 0.3387 px)."""
    obs = report.observations
    ours = calibrate(obs, OPTIONS).rms_px
    names = [v.name for v in obs.views]
    for detector, measured in (("classic", 0.3029), ("SB", 0.3387)):
        theirs = calibrate(Observations(obs.image_size, obs.board, opencv_views(names, detector)), OPTIONS).rms_px
        assert abs(theirs - measured) < 0.002, (detector, theirs)  # OpenCV's corners as measured
        assert ours < theirs, (detector, ours, theirs)
