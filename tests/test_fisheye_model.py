"""The fisheye and division models: against OpenCV's cv::fisheye and Blender's (libmv's) formulas, and
every analytic derivative against central finite differences.

Tolerances: OpenCV's projectPoints and ours are the same formula in double precision, so they agree to
rounding (1e-9 px is the issue's bar; we see about 1e-12). Finite differences with a step h carry an
error of order h^2 (truncation) plus eps / h (rounding): 1e-6 relative is ample at h = 1e-6.
"""
import math

import cv2
import numpy as np
import pytest

from zhang_calib.core.lens import division, fisheye
from zhang_calib.core.lens.camera_model import (
    StackedPoints,
    project_camera_points,
    project_points,
    residuals_and_jacobians,
)
from zhang_calib.core.lens.distortion import FISHEYE_SLOTS, distort, distort_jacobians, family, full_vector
from zhang_calib.core.errors import InputError
from zhang_calib.core.tools.lens_models import lens_model
from zhang_calib.core.lens.undistort import (
    fold_radius_squared,
    pixels_from_rays,
    rays_from_pixels,
    undistort_normalised,
    undistort_pixels,
)

RNG = np.random.default_rng(12)
K4 = np.array([0.031, -0.0062, 0.0011, -0.00009])
FISHEYE_G = np.array([420.0, 423.0, 0.0, 641.3, 478.2, K4[0], K4[1], 0.0, 0.0, K4[2], K4[3]])
DIVISION_G = np.array([700.0, 702.0, 0.0, 641.3, 478.2, 0.18, -0.012, 0.0, 0.0, 0.0, 0.0])


def unit_rays(n, max_deg, rng=RNG):
    """n random unit rays up to max_deg from the optical axis (uniform in angle)."""
    theta = np.radians(rng.uniform(0.0, max_deg, n))
    phi = rng.uniform(-np.pi, np.pi, n)
    return np.column_stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)])


def numeric(f, x, h):
    """Central differences of f (array -> array) at x, stacked on the last axis."""
    cols = []
    for i in range(len(x)):
        e = np.zeros_like(x)
        e[i] = h[i] if np.ndim(h) else h
        cols.append((f(x + e) - f(x - e)) / (2 * e[i]))
    return np.stack(cols, axis=-1)


@pytest.mark.parametrize("alpha", [0.0, 0.002])
def test_fisheye_projection_is_opencvs_to_1e_9_px(alpha):
    points = unit_rays(500, 89.0) * RNG.uniform(0.2, 5.0, (500, 1))
    K = np.array([[420.0, 0.0, 641.3], [0.0, 423.0, 478.2], [0.0, 0.0, 1.0]])
    theirs, _ = cv2.fisheye.projectPoints(points.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K, K4, alpha=alpha)
    g = FISHEYE_G.copy()
    g[2] = alpha * g[0]  # OpenCV's fisheye skew is relative to fx: u = fx (x_d + alpha y_d) + cx
    ours, _, _ = project_camera_points(g, points, model="fisheye")
    assert np.abs(ours - theirs.reshape(-1, 2)).max() < 1e-9


def test_fisheye_undistortion_is_opencvs():
    """Pinhole points of fisheye pixels (rays in front of the camera) match cv2.fisheye.undistortPoints."""
    K = np.array([[420.0, 0.0, 641.3], [0.0, 423.0, 478.2], [0.0, 0.0, 1.0]])
    full = full_vector("fisheye", dict(zip(fisheye.COEFFICIENTS, K4)))
    uv, _, _ = project_camera_points(FISHEYE_G, unit_rays(300, 80.0), model="fisheye")
    theirs = cv2.fisheye.undistortPoints(uv.reshape(-1, 1, 2), K, K4,
                                         criteria=(cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-14))
    ideal, ok = undistort_pixels(K, full, uv, K_ideal=np.eye(3), model="fisheye")
    assert ok.all()
    assert np.abs(ideal - theirs.reshape(-1, 2)).max() < 1e-9


def test_fisheye_holds_rays_beyond_90_degrees():
    """Past 90 degrees the image radius keeps growing as f theta_d(theta): no fold, no jump at 90."""
    theta = np.radians(np.linspace(80.0, 110.0, 301))
    rays = np.column_stack([np.sin(theta), np.zeros_like(theta), np.cos(theta)])
    uv, _, _ = project_camera_points(FISHEYE_G, rays, model="fisheye")
    np.testing.assert_allclose(uv[:, 0] - FISHEYE_G[3], FISHEYE_G[0] * fisheye.theta_d(theta, K4), rtol=1e-12)
    assert np.all(np.diff(uv[:, 0]) > 0)
    back, ok = rays_from_pixels(np.array([[420.0, 0, 641.3], [0, 423.0, 478.2], [0, 0, 1]]),
                                full_vector("fisheye", dict(zip(fisheye.COEFFICIENTS, K4))), uv, "fisheye")
    assert ok.all() and np.abs(back - rays).max() < 1e-12


BROWN_G = np.array([800.0, 810.0, 0.5, 320.0, 240.0, -0.2, 0.05, 1e-3, -2e-3, 0.01, 0.002])
DIVISION1_G = DIVISION_G * np.r_[np.ones(6), 0.0, np.zeros(4)]  # k2 = 0


@pytest.mark.parametrize("model, g, max_deg", [("fisheye", FISHEYE_G, 105.0), ("division2", DIVISION_G, 50.0),
                                               ("division1", DIVISION1_G, 50.0), ("brown", BROWN_G, 40.0)])
def test_project_camera_points_derivatives(model, g, max_deg):
    points = unit_rays(60, max_deg) * RNG.uniform(0.5, 3.0, (60, 1))
    points[0] = [0.0, 0.0, 2.0]  # exactly on the axis: the derivatives' limits
    points[1] = [1e-11, -2e-11, 1.5]
    uv, d_g, d_point = project_camera_points(g, points, model=model)
    step = 1e-6 * np.maximum(1.0, np.abs(g))
    num_g = numeric(lambda x: project_camera_points(x, points, model=model)[0], g, step)
    np.testing.assert_allclose(d_g, num_g, rtol=1e-6, atol=1e-5)
    num_p = np.stack([numeric(lambda p: project_camera_points(g, p[None], model=model)[0][0], p, 1e-6)
                      for p in points])
    np.testing.assert_allclose(d_point, num_p, rtol=1e-5, atol=1e-4)


def scene(model, g, max_deg, n_views=3, m=15):
    """Random boards whose points lie within max_deg of the axis (poses and points in front or beside)."""
    board = [RNG.uniform(-0.05, 0.05, (m - i, 2)) for i in range(n_views)]
    pts = StackedPoints.from_views(board, [RNG.uniform(0, 1280, (m - i, 2)) for i in range(n_views)])
    direction = unit_rays(n_views, max_deg)
    poses = np.column_stack([RNG.normal(0, 0.4, (n_views, 3)), 0.3 * direction])
    return pts, poses


@pytest.mark.parametrize("model, g, max_deg", [("fisheye", FISHEYE_G, 100.0), ("division2", DIVISION_G, 45.0)])
def test_residual_jacobians_of_every_model(model, g, max_deg):
    pts, poses = scene(model, g, max_deg)
    _, Jg, Jp = residuals_and_jacobians(g, poses, pts, model=model)
    n, m = pts.n_views, pts.per_view
    analytic = np.transpose(Jg, (0, 3, 2, 1)).reshape(n * m, 2, len(g))
    step = 1e-6 * np.maximum(1.0, np.abs(g))
    num = numeric(lambda x: project_points(x, poses, pts, model), g, step)
    np.testing.assert_allclose(analytic, num, rtol=1e-6, atol=1e-5)
    for i in range(n):
        def f(p):
            q = poses.copy()
            q[i] = p
            return project_points(g, q, pts, model)[i * m:(i + 1) * m]
        np.testing.assert_allclose(np.transpose(Jp[i], (2, 1, 0)), numeric(f, poses[i].copy(), 1e-7),
                                   rtol=1e-5, atol=1e-4)


def test_unused_slots_have_no_derivative():
    """The fisheye does not use p1 and p2; the division models use only k1 and k2."""
    points = unit_rays(20, 60.0)
    _, d_g, _ = project_camera_points(FISHEYE_G, points, model="fisheye")
    assert not d_g[:, :, [7, 8]].any()
    _, d_g, _ = project_camera_points(DIVISION_G, points, model="division2")
    assert not d_g[:, :, [7, 8, 9, 10]].any()


def test_division_is_blenders_formula():
    """Our division model against core/tools/lens_models.py's libmv DIVISION, written separately."""
    xy = RNG.uniform(-0.8, 0.8, (200, 2))
    full = np.array([0.18, -0.012, 0, 0, 0, 0])
    theirs = lens_model("blender-division").closed_form(xy, (0.18, -0.012))
    assert np.abs(distort(xy, full, "division2") - theirs).max() < 1e-15
    # And written out once more by hand: x_d = x / (1 + k1 r^2 + k2 r^4), r the ideal radius.
    r2 = (xy ** 2).sum(1, keepdims=True)
    assert np.abs(distort(xy, full, "division2") - xy / (1 + 0.18 * r2 - 0.012 * r2 ** 2)).max() < 1e-15


def test_distort_jacobians_of_the_pinhole_plane():
    """distort_jacobians (used by the undistortion's Newton) for the division and fisheye models."""
    xy = RNG.uniform(-0.7, 0.7, (30, 2))
    for model, full in (("division2", np.array([0.18, -0.012, 0, 0, 0, 0])),
                        ("fisheye", full_vector("fisheye", dict(zip(fisheye.COEFFICIENTS, K4))))):
        _, d_xy, d_coef = distort_jacobians(xy, full, model)
        num = np.stack([numeric(lambda p: distort(p[None], full, model)[0], p, 1e-7) for p in xy])
        np.testing.assert_allclose(d_xy, num, rtol=1e-6, atol=1e-8)
        np.testing.assert_allclose(d_coef, numeric(lambda c: distort(xy, c, model), full, 1e-7), rtol=1e-6,
                                   atol=1e-8)


def test_rays_and_pixels_round_trip_for_every_model():
    K = np.array([[420.0, 0, 641.3], [0, 423.0, 478.2], [0, 0, 1]])
    cases = {"fisheye": (full_vector("fisheye", dict(zip(fisheye.COEFFICIENTS, K4))), 100.0),
             "division2": (np.array([0.18, -0.012, 0, 0, 0, 0]), 55.0),
             "brown": (full_vector("brown", {"k1": -0.2, "k2": 0.05}), 45.0)}
    for model, (full, max_deg) in cases.items():
        rays = unit_rays(200, max_deg)
        uv, ok = pixels_from_rays(K, full, rays, model)
        back, ok_back = rays_from_pixels(K, full, uv, model)
        assert ok.all() and ok_back.all(), model
        assert np.abs(back - rays).max() < 1e-10, model


def test_fisheye_pinhole_points_exist_only_in_front():
    """A pixel whose ray is at or past 90 degrees has no ideal (pinhole) point."""
    full = full_vector("fisheye", dict(zip(fisheye.COEFFICIENTS, K4)))
    theta = np.radians([30.0, 89.0, 90.5, 100.0])
    xd = np.column_stack([fisheye.theta_d(theta, K4), np.zeros(4)])
    xy, ok = undistort_normalised(xd, full, model="fisheye")
    assert ok.tolist() == [True, True, False, False]
    np.testing.assert_allclose(xy[:2, 0], np.tan(theta[:2]), rtol=1e-12)


def test_where_the_models_stop_being_lenses():
    # theta_d = theta (1 - 0.1 theta^2) stops growing where 1 - 0.3 theta^2 = 0.
    assert fisheye.max_theta([-0.1, 0, 0, 0]) == pytest.approx(math.sqrt(1 / 0.3), rel=1e-12)
    assert fisheye.max_theta([0.0, 0, 0, 0]) == math.pi
    # As a pinhole radius: tan^2 of the limit while that is under 90 degrees (here 60.4), else inf.
    assert fold_radius_squared(full_vector("fisheye", {"k1": -0.3}), "fisheye") == pytest.approx(
        math.tan(math.sqrt(1 / 0.9)) ** 2, rel=1e-9)
    assert fold_radius_squared(full_vector("fisheye", {"k1": -0.1}), "fisheye") == math.inf
    # division: r / (1 + k1 r^2) peaks at r^2 = 1 / k1.
    assert division.fold_radius_squared(0.25, 0.0) == pytest.approx(4.0, rel=1e-12)
    assert fold_radius_squared(np.array([0.25, 0, 0, 0, 0, 0]), "division1") == pytest.approx(4.0, rel=1e-12)
    # pincushion (k1 < 0): 1 + k1 r^2 reaches 0 at r^2 = 1 / |k1|, before any fold.
    assert division.fold_radius_squared(-0.5, 0.0) == pytest.approx(2.0, rel=1e-12)
    # beyond its max_theta, a fisheye pixel has no ray.
    beyond = np.array([[fisheye.theta_d(np.array(3.0), [0.0] * 4) * 420.0 + 641.3, 478.2]])
    K = np.array([[420.0, 0, 641.3], [0, 423.0, 478.2], [0, 0, 1]])
    _, ok = rays_from_pixels(K, full_vector("fisheye", {"k1": -0.1}), beyond, "fisheye")
    assert not ok.any()


def test_the_models_map_into_the_full_vector():
    assert family("fisheye") == "fisheye" and family("division1") == "division" and family("brown4") == "polynomial"
    full = full_vector("fisheye", {"k1": 1.0, "k2": 2.0, "k3": 3.0, "k4": 4.0})
    assert full[list(FISHEYE_SLOTS)].tolist() == [1.0, 2.0, 3.0, 4.0] and full[2] == full[3] == 0.0
    with pytest.raises(InputError, match="model 'fisheye' has no coefficient"):
        full_vector("fisheye", {"p1": 0.1})
    with pytest.raises(InputError, match="unknown distortion model 'omni'"):
        family("omni")
