"""core/lens/undistort.py: the Newton inverse against OpenCV's iterative undistortion and closed forms.

Tolerances: inside the valid region Newton converges to |distort(xy) - xd| <= 1e-12 (normalised), so
1e-10 leaves room for OpenCV's own stopping rule; at f = 1000 px that is 1e-7 px.
"""
import math

import cv2
import numpy as np
import pytest

from zhang_calib.core.lens.distortion import distort, full_vector
from zhang_calib.core.lens.undistort import (
    distort_pixels,
    fold_radius_squared,
    undistort_normalised,
    undistort_pixels,
    valid_ideal,
)

# A real lens: OpenCV's left01..left13 sample camera (cv2.calibrateCamera on tests/data/opencv-left).
BROWN = full_vector("brown", {"k1": -0.2811, "k2": 0.0732, "p1": 0.00113, "p2": -0.000185, "k3": 0.0152})
K = np.array([[532.8, 0.0, 342.5], [0.0, 532.9, 233.9], [0.0, 0.0, 1.0]])


def cv2_undistort(xd, full):
    """OpenCV's own iterative inverse, run to its tightest criteria."""
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-15)
    pts = xd.reshape(-1, 1, 2).astype(np.float64)
    return cv2.undistortPointsIter(pts, np.eye(3), full[:5], None, None, criteria).reshape(-1, 2)


def test_inverse_matches_opencv_over_the_frame():
    rng = np.random.default_rng(1)
    # The whole 640x480 frame of the sample camera, in normalised coordinates, plus margin.
    xd = rng.uniform([-0.7, -0.5], [0.7, 0.5], size=(5000, 2))
    xy, ok = undistort_normalised(xd, BROWN)
    assert ok.all()
    assert np.abs(distort(xy, BROWN) - xd).max() < 1e-12
    assert np.abs(xy - cv2_undistort(xd, BROWN)).max() < 1e-10


def test_pixels_round_trip_with_skew_and_another_ideal_camera():
    K_skew = K.copy()
    K_skew[0, 1] = 0.7
    K_ideal = K_skew.copy()
    K_ideal[:2, 2] += (40.0, 30.0)  # an overscanned render camera
    uv = np.stack(np.meshgrid(np.linspace(0, 639, 33), np.linspace(0, 479, 25)), axis=-1)
    ideal, ok = undistort_pixels(K_skew, BROWN, uv, K_ideal=K_ideal)
    back, ok_back = distort_pixels(K_skew, BROWN, ideal, K_ideal=K_ideal)
    assert ok.all() and ok_back.all()
    assert np.abs(back - uv).max() < 1e-8


def test_fold_radius_closed_forms():
    # 1 + 3 k1 r^2 = 0  ->  r^2 = -1 / (3 k1)
    assert fold_radius_squared(full_vector("radial2", {"k1": -0.5})) == pytest.approx(2.0 / 3.0, rel=1e-12)
    # 1 + 7 k3 r^6 = 0  ->  r^2 = (1 / (7 |k3|))^(1/3)
    assert fold_radius_squared(full_vector("radial3", {"k3": -2.0})) == pytest.approx((1 / 14) ** (1 / 3), rel=1e-9)
    assert fold_radius_squared(full_vector("none", {})) == math.inf
    assert fold_radius_squared(BROWN) == math.inf  # 1 - 0.84 s + 0.37 s^2 + 0.1 s^3 has no positive root
    assert fold_radius_squared(full_vector("radial2", {"k1": 0.3, "k2": 0.1})) == math.inf  # pincushion


def test_beyond_the_fold_is_invalid_not_garbage():
    # r_d = r - 0.5 r^3 rises to its maximum at r = sqrt(2/3) and falls after: past r_d max there is
    # no preimage, and below it the right preimage is the smaller root of the cubic.
    full = full_vector("radial2", {"k1": -0.5})
    r_fold = math.sqrt(2.0 / 3.0)
    rd_max = r_fold * (1 - 0.5 * r_fold**2)
    rd = np.concatenate([np.linspace(0.0, 0.999 * rd_max, 200), np.linspace(1.001 * rd_max, 1.5, 50)])
    angle = np.linspace(0, 2 * np.pi, len(rd))
    xd = np.column_stack([rd * np.cos(angle), rd * np.sin(angle)])
    xy, ok = undistort_normalised(xd, full)
    assert ok[:200].all() and not ok[200:].any()
    expected_r = [min(r.real for r in np.roots([-0.5, 0, 1, -v]) if abs(r.imag) < 1e-9 and r.real >= 0)
                  for v in rd[:200]]
    assert np.abs(np.hypot(xy[:200, 0], xy[:200, 1]) - expected_r).max() < 1e-9
    # The forward side agrees: ideal points past the fold radius are invalid too.
    assert valid_ideal(np.array([[0.99 * r_fold, 0.0], [1.01 * r_fold, 0.0]]), full).tolist() == [True, False]


def test_tangential_fold_is_caught_by_the_jacobian():
    # A large p1 folds the plane (det J < 0) with no radial fold at all.
    full = full_vector("brown", {"p1": 0.5})
    assert fold_radius_squared(full) == math.inf
    xy = np.array([[0.0, 0.0], [0.0, -0.9]])
    # det J at (0, y) = (1 + 2 p1 y)(1 + 6 p1 y): negative for -1/(2 p1) < y < -1/(6 p1), here -1 < y < -1/3.
    assert valid_ideal(xy, full).tolist() == [True, False]


def test_non_finite_input_is_not_ok():
    xy, ok = undistort_normalised(np.array([[np.nan, 0.0], [0.1, 0.1]]), BROWN)
    assert ok.tolist() == [False, True]
