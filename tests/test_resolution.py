"""core/lens/resolution.py: a calibration carried to a proxy or a cropped video mode projects the same rays
to the same places in the new image, checked by projecting through OpenCV."""
import cv2
import numpy as np
import pytest

from zhang_calib.core.errors import InputError
from zhang_calib.core.lens.resolution import calibration_for_resolution
from zhang_calib.exchange.opencv_files import calibration_from_intrinsics

K = np.array([[4800.0, 0.0, 3010.0], [0.0, 4803.0, 1985.0], [0.0, 0.0, 1.0]])
DIST = {"k1": -0.11, "k2": 0.05, "p1": 0.0004, "p2": -0.0002, "k3": 0.01}
STILLS = calibration_from_intrinsics(K, (6000, 4000), "brown", DIST)
D = np.array([DIST[n] for n in ("k1", "k2", "p1", "p2", "k3")])
RAYS = np.random.default_rng(2).uniform([-0.55, -0.38, 1.0], [0.55, 0.38, 1.0], (200, 3))


def project(cal):
    return cv2.projectPoints(RAYS, np.zeros(3), np.zeros(3), cal.K, D)[0].reshape(-1, 2)


def test_half_size_proxy_puts_every_ray_at_the_scaled_pixel():
    proxy = calibration_for_resolution(STILLS, (3000, 2000))
    # The pixel grid halves: a point at pixel edge e lands at e / 2, i.e. u' = (u + 0.5) / 2 - 0.5.
    np.testing.assert_allclose(project(proxy), (project(STILLS) + 0.5) / 2 - 0.5, atol=1e-9)
    assert proxy.image_size == (3000, 2000) and proxy.distortion == STILLS.distortion


def test_a_crop_then_scale_matches_cutting_the_image():
    # A 16:9 video mode reading the middle 6000x3375 rows, delivered at 1920x1080.
    video = calibration_for_resolution(STILLS, (1920, 1080), crop=(0, 312.5, 6000, 3375))
    s = 1920 / 6000
    expected = np.column_stack([(project(STILLS)[:, 0] + 0.5) * s - 0.5,
                                (project(STILLS)[:, 1] - 312.5 + 0.5) * s - 0.5])
    np.testing.assert_allclose(project(video), expected, atol=1e-9)


def test_one_pixel_rounding_is_accepted():
    assert calibration_for_resolution(STILLS, (1999, 1333)).image_size == (1999, 1333)


def test_different_shape_is_refused_with_the_reason():
    with pytest.raises(InputError, match=r"1920x1080 \(16:9\) but the calibration is 6000x4000 \(3:2\).*crop"):
        calibration_for_resolution(STILLS, (1920, 1080))
    with pytest.raises(InputError, match="inside the calibrated 6000x4000 frame"):
        calibration_for_resolution(STILLS, (1920, 1080), crop=(100, 0, 6000, 3375))
    with pytest.raises(InputError, match="same shape"):
        calibration_for_resolution(STILLS, (1920, 1080), crop=(0, 0, 6000, 4000))
