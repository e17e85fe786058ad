"""core/tools/cycles_fisheye.py without Blender: the polynomial fitted to a calibration, its reported pixel
errors against an independent inversion of Cycles' formula (numpy.roots on the polynomial), an exactly
representable lens reproduced exactly, and every refusal. The same formulas are measured in Blender by
tests/blender/test_fisheye_camera_model.py."""
import math

import numpy as np
import pytest

from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.solve.calibrate import calibrate
from zhang_calib.core.tools.cycles_fisheye import equidistant_intrinsics, fit_polynomial, pixels_of_rays, rays_of_pixels
from zhang_calib.core.lens.distortion import full_vector
from zhang_calib.core.errors import InputError
from zhang_calib.core.synthetic import fisheye_scene
from zhang_calib.core.lens.undistort import pixels_from_rays, rays_from_pixels
from zhang_calib.exchange.opencv_files import calibration_from_intrinsics


@pytest.fixture(scope="module")
def wide():
    obs, _, _ = fisheye_scene(15, 9, 6, np.random.default_rng(9), fov_deg=190.0, image_size=(640, 480))
    return calibrate(obs, CalibrationOptions(model="fisheye"))


def cycles_pixel_independently(settings, ray):
    """Where Cycles puts a ray, by numpy.roots of theta = -(k0 + k1 r + ... + k4 r^4): the smallest
    non-negative real root, written here without the module's Newton."""
    theta = math.atan2(math.hypot(ray[0], ray[1]), ray[2])
    k0, k1, k2, k3, k4 = settings.polynomial
    roots = np.roots([k4, k3, k2, k1, k0 + theta])
    r = min(x.real for x in roots if abs(x.imag) < 1e-12 and x.real >= -1e-12)
    m_x = settings.sensor_width / settings.resolution_x
    m_y = m_x * settings.pixel_aspect_y / settings.pixel_aspect_x
    cx = (settings.resolution_x - 1) / 2 - settings.shift_x * settings.resolution_x
    cy = (settings.resolution_y - 1) / 2 + settings.shift_y * settings.resolution_y
    rho = math.hypot(ray[0], ray[1])
    return np.array([cx + ray[0] / rho * r / m_x, cy + ray[1] / rho * r / m_y])


def test_the_camera_keeps_the_calibrations_principal_point_and_aspect(wide):
    s = fit_polynomial(wide).settings
    assert s.centre == pytest.approx((wide.cx, wide.cy), abs=1e-9)
    assert s.pixel_aspect_y / s.pixel_aspect_x == pytest.approx(wide.fx / wide.fy, rel=1e-12)
    assert s.polynomial[0] == 0.0  # the axis is exact
    assert s.fisheye_fov > math.radians(190.0)  # nothing the lens holds is rendered black
    uv = np.random.default_rng(1).uniform([0, 0], [639, 479], (200, 2))
    rays, ok = rays_of_pixels(s, uv)
    assert ok.all() and np.abs(pixels_of_rays(s, rays) - uv).max() < 1e-9


def test_reported_errors_are_an_independent_inversion_of_cycles_formula(wide):
    fit = fit_polynomial(wide)
    full = full_vector(wide.model, wide.distortion)
    rng = np.random.default_rng(2)
    pixels = rng.uniform([0, 0], [639, 479], (300, 2))
    rays, ok = rays_from_pixels(wide.K, full, pixels, wide.model)
    errors = []
    for pixel, ray in zip(pixels[ok], rays[ok]):
        errors.append(np.hypot(*(cycles_pixel_independently(fit.settings, ray) - pixel)))
    errors = np.array(errors)
    ours = np.hypot(*(pixels_of_rays(fit.settings, rays[ok]) - pixels[ok]).T)
    assert np.abs(errors - ours).max() < 1e-6
    assert errors.max() <= fit.frame_max_px + 1e-6  # the report's worst is at least as bad as any sample
    print(f"190 deg: trusted max {fit.trusted_max_px:.4f} px (RMS {fit.trusted_rms_px:.4f}), frame max "
          f"{fit.frame_max_px:.3f} px at {fit.frame_theta_deg:.1f} deg, fitted to {math.degrees(fit.theta_max):.1f} deg")
    assert fit.trusted_max_px < 0.1


def test_an_equidistant_lens_is_reproduced_exactly():
    """theta = r / (m_x f) is a polynomial of degree one: the fit must find it, and be exact."""
    K = equidistant_intrinsics(600, 600, math.radians(190.0), 0.01, -0.02)
    cal = calibration_from_intrinsics(K, (600, 600), "fisheye", {})
    fit = fit_polynomial(cal, sensor_mm=24.0)
    m_x = 24.0 / 600
    assert fit.settings.polynomial[1] == pytest.approx(-1.0 / (m_x * K[0, 0]), rel=1e-12)
    assert np.abs(fit.settings.polynomial[2:]).max() < 1e-12
    assert fit.frame_max_px < 1e-9 and fit.trusted_max_px is None  # no views: no trusted region
    assert fit.settings.shift_x == pytest.approx(0.01) and fit.settings.shift_y == pytest.approx(-0.02)


def test_equidistant_intrinsics_spread_the_field_over_each_side():
    K = equidistant_intrinsics(640, 480, math.pi)
    assert (K[0, 0], K[1, 1]) == (640 / math.pi, 480 / math.pi)
    # The frame's right edge (u = W - 0.5) is 90 degrees from the axis.
    ray = np.array([1.0, 0.0, 0.0])
    uv, ok = pixels_from_rays(K, np.zeros(6), ray, "fisheye")
    assert ok and uv[0] == pytest.approx(639.5)


def test_fitting_over_the_frame_trades_the_covered_region_for_the_edge(wide):
    trusted, frame = fit_polynomial(wide), fit_polynomial(wide, fit_over="frame")
    for label, fit in (("trusted", trusted), ("frame", frame)):
        print(f"fitted over the {label}: {fit.trusted_max_px:.3f} px worst where the board was seen, "
              f"{fit.frame_max_px:.3f} px at the frame's edge")
    assert frame.theta_max > trusted.theta_max
    assert frame.trusted_max_px >= trusted.trusted_max_px and frame.frame_max_px <= trusted.frame_max_px


def test_refusals(wide):
    brown = calibration_from_intrinsics(wide.K, (640, 480), "brown", {"k1": -0.1})
    with pytest.raises(InputError, match="made from a fisheye calibration; this one is 'brown'"):
        fit_polynomial(brown)
    skewed = calibration_from_intrinsics(wide.K + [[0, 0.5, 0], [0, 0, 0], [0, 0, 0]], (640, 480), "fisheye", {})
    with pytest.raises(InputError, match="skew, which Cycles' fisheye camera cannot show"):
        fit_polynomial(skewed)
    with pytest.raises(InputError, match=r"\(H, W\) = \(480, 640\) mask"):
        fit_polynomial(wide, region=np.ones((10, 10), bool))
    with pytest.raises(InputError, match="over 'trusted' or 'frame'"):
        fit_polynomial(wide, fit_over="everything")
    with pytest.raises(InputError, match="the sensor width must lie between 1 and 1000 mm, not 0"):
        fit_polynomial(wide, sensor_mm=0.0)
