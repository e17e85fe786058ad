"""Analytic derivatives against central finite differences."""
import numpy as np
import pytest

from zhang_calib.core.lens.camera_model import StackedPoints, project_points, residuals_and_jacobians
from zhang_calib.core.lens.distortion import distort
from zhang_calib.core.rotation import (cross_matrices, matrices_to_rodrigues, matrix_to_rodrigues, rodrigues_batch,
                                      rodrigues_to_matrix)

RNG = np.random.default_rng(7)


def scene(n_views=3, m=20):
    board = [RNG.uniform(-0.1, 0.1, (m - i, 2)) for i in range(n_views)]  # unequal counts: padding too
    image = [RNG.uniform(0, 640, (m - i, 2)) for i in range(n_views)]
    pts = StackedPoints.from_views(board, image)
    poses = np.column_stack([RNG.normal(0, 0.4, (n_views, 3)), RNG.normal(0, 0.05, (n_views, 2)), RNG.uniform(0.4, 0.8, n_views)])
    g = np.array([800.0, 790.0, 0.7, 320.0, 240.0, -0.2, 0.05, 1e-3, -2e-3, 0.02, -0.01])
    return g, poses, pts


def numeric(f, x, h):
    cols = []
    for i in range(len(x)):
        e = np.zeros_like(x)
        e[i] = h
        cols.append((f(x + e) - f(x - e)) / (2 * h))
    return np.stack(cols, axis=-1)


def test_global_jacobian_matches_finite_differences():
    g, poses, pts = scene()
    _, Jg, _ = residuals_and_jacobians(g, poses, pts)
    n, m = pts.n_views, pts.per_view
    analytic = np.transpose(Jg, (0, 3, 2, 1)).reshape(n * m, 2, len(g))
    scale = np.maximum(np.abs(g), 1e-2)
    num = numeric(lambda x: project_points(x * scale, poses, pts), g / scale, 1e-6) / scale
    assert np.abs(analytic - num).max() < 1e-5 * np.abs(num).max()


def test_pose_jacobian_matches_finite_differences():
    g, poses, pts = scene()
    _, _, Jp = residuals_and_jacobians(g, poses, pts)
    n, m = pts.n_views, pts.per_view
    for i in range(n):
        def f(p):
            q = poses.copy()
            q[i] = p
            return project_points(g, q, pts)[i * m:(i + 1) * m]
        num = numeric(f, poses[i].copy(), 1e-7)
        analytic = np.transpose(Jp[i], (2, 1, 0))
        assert np.abs(analytic - num).max() < 1e-5 * np.abs(num).max()


def test_jacobian_subset_rows_are_the_same_rows():
    g, poses, pts = scene()
    _, full, _ = residuals_and_jacobians(g, poses, pts)
    _, part, _ = residuals_and_jacobians(g, poses, pts, rows=[0, 3, 9])
    assert np.array_equal(part, full[:, [0, 3, 9]])


@pytest.mark.parametrize("rvec", [[0.0, 0.0, 0.0], [1e-10, 0.0, 0.0], [0.3, -0.2, 0.1], [0.0, 3.1, 0.0]])
def test_rotation_jacobian(rvec):
    """rodrigues_batch's Gallego-Yezzi factor: d(R X)/d(rvec) = -R [X]x M, for every X."""
    rvec = np.array(rvec)
    X = RNG.normal(size=(5, 3))
    R, M = rodrigues_batch(rvec[None])
    np.testing.assert_allclose(R[0], rodrigues_to_matrix(rvec), atol=1e-12)
    d = -np.einsum("ab,nbc,cd->nad", R[0], cross_matrices(X), M[0])
    num = numeric(lambda v: X @ rodrigues_to_matrix(v).T, rvec, 1e-7)
    assert np.abs(d - num).max() < 1e-6


@pytest.mark.parametrize("angle", [0.0, 1e-9, 0.5, 2.0, np.pi - 1e-6, np.pi])
def test_rodrigues_round_trip(angle):
    axis = np.array([0.36, -0.48, 0.8])
    R = rodrigues_to_matrix(axis * angle)
    assert np.abs(rodrigues_to_matrix(matrix_to_rodrigues(R)) - R).max() < 1e-9


def test_matrices_to_rodrigues_is_each_matrix_to_rodrigues():
    """The batch against one at a time, to the bit: every angle, the ones near 0 and pi among them."""
    rng = np.random.default_rng(4)
    axes = rng.normal(size=(400, 3))
    axes /= np.linalg.norm(axes, axis=1)[:, None]
    angles = np.concatenate([[0.0, 1e-9, 1e-8, np.pi - 1e-6, np.pi - 1e-4, np.pi], rng.random(394) * np.pi])
    R = np.array([rodrigues_to_matrix(a * t) for a, t in zip(axes, angles)])
    assert np.array_equal(matrices_to_rodrigues(R), np.array([matrix_to_rodrigues(r) for r in R]))


@pytest.mark.parametrize(
    "full",
    [[0.1, -0.2, 0.0, 0.0, 0.0, 0.0], [0.1, 0.0, 0.0, 0.0, 0.3, 0.0], [0.0] * 6, [-0.1, 0.05, 1e-3, -2e-3, 0.01, 0.003]],
    ids=["radial2", "k3-without-k2", "none", "brown4"],
)
def test_distortion_derivatives_for_every_shortcut(full):
    # The derivatives skip zero terms (trailing radial coefficients, tangential p1 = p2 = 0): check each path.
    from zhang_calib.core.lens.distortion import distort, distort_jacobians

    full = np.array(full)
    xy = RNG.normal(size=(40, 2)) * 0.4
    _, d_xy, d_coef = distort_jacobians(xy, full)
    assert np.abs(numeric(lambda p: distort(p.reshape(-1, 2), full).reshape(-1), xy.reshape(-1), 1e-7)
                  .reshape(40, 2, 40, 2)[np.arange(40), :, np.arange(40), :] - d_xy).max() < 1e-7
    assert np.abs(numeric(lambda c: distort(xy, c), full, 1e-7) - d_coef).max() < 1e-7


def test_project_camera_points_derivatives_match_finite_differences():
    """The projection of camera-frame points the uncertainty maps use: d uv / d g and d uv / d point."""
    from zhang_calib.core.lens.camera_model import project_camera_points
    from zhang_calib.core.lens.projection import pixels_from_normalised

    g = np.array([800.0, 810.0, 0.5, 320.0, 240.0, -0.2, 0.05, 1e-3, -2e-3, 0.01, 0.002])
    points = np.random.default_rng(5).normal(size=(20, 3)) * [0.3, 0.3, 0.1] + [0.0, 0.0, 1.0]

    def pixels(g, p):
        K = np.array([[g[0], g[2], g[3]], [0.0, g[1], g[4]], [0.0, 0.0, 1.0]])
        return pixels_from_normalised(K, distort(p[:, :2] / p[:, 2:], g[5:]))

    uv, d_g, d_point = project_camera_points(g, points)
    np.testing.assert_allclose(uv, pixels(g, points), atol=1e-9)
    for i in range(11):
        step = np.zeros(11)
        step[i] = 1e-6 * max(1.0, abs(g[i]))
        numeric = (pixels(g + step, points) - pixels(g - step, points)) / (2 * step[i])
        np.testing.assert_allclose(d_g[:, :, i], numeric, rtol=1e-6, atol=1e-5)
    for i in range(3):
        step = np.zeros(3)
        step[i] = 1e-7
        numeric = (pixels(g, points + step) - pixels(g, points - step)) / 2e-7
        np.testing.assert_allclose(d_point[:, :, i], numeric, rtol=1e-6, atol=1e-3)
