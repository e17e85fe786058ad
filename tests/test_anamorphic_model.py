"""The anamorphic models (core/lens/anamorphic.py): the formula, its inverse, and every analytic derivative
against central finite differences."""
import numpy as np
import pytest

from zhang_calib.core.lens import anamorphic
from zhang_calib.core.lens.camera_model import (N_GLOBAL, SQUEEZE_ROW, StackedPoints, global_vector,
                                                project_camera_points, project_points, residuals_and_jacobians)
from zhang_calib.core.lens.distortion import FULL_ORDER, distort, full_vector
from zhang_calib.core.lens.undistort import undistort_normalised

from test_jacobians import numeric  # central finite differences, one column per parameter

RNG = np.random.default_rng(11)

#: A 2x lens in our normalised coordinates, with a lens rotation (degrees) and every coefficient set.
LENS = {"cx02": -0.06, "cy02": 0.03, "cx22": 0.012, "cy22": -0.02, "cx04": 0.006, "cy04": -0.004,
        "cx24": 0.003, "cy24": 0.002, "cx44": -0.001, "cy44": 0.0015, "rotation_deg": 0.7, "squeeze": 2.0}


def _full(model="anamorphic4", **extra):
    return full_vector(model, dict(LENS, **extra))


def _p(full):
    return np.asarray(full)[len(FULL_ORDER) - len(anamorphic.COEFFICIENTS):]


@pytest.mark.parametrize("model", ["anamorphic4", "anamorphic4-rescaled"])
def test_distort_inverts_the_model(model):
    full = _full(model, **({"rescale": 1.3} if model.endswith("rescaled") else {}))
    xy = RNG.uniform(-0.5, 0.5, (500, 2)) * [0.5, 1.0]
    xd = distort(xy, full, model)
    p, rescaled = _p(full), model.endswith("rescaled")
    x, y = anamorphic.undistort_parts(p, rescaled, xd[:, 0], xd[:, 1])
    assert np.abs(np.column_stack([x, y]) - xy).max() < 1e-13
    back, ok = undistort_normalised(xd, full, model=model)
    assert ok.all() and np.abs(back - xy).max() < 1e-13


def test_the_identity_lens_is_the_pinhole():
    full = full_vector("anamorphic4", {})
    xy = RNG.uniform(-0.4, 0.4, (50, 2))
    assert np.abs(distort(xy, full, "anamorphic4") - xy).max() < 1e-15


def test_polynomial_matches_its_polar_form():
    """LDPK's generic form: x (sum c_ij cos(i phi) r^j) over its (i, j), the same for y with the cy."""
    p = _p(_full())
    a = RNG.uniform(-0.6, 0.6, (40, 2))
    r, phi = np.hypot(a[:, 0], a[:, 1]), np.arctan2(a[:, 1], a[:, 0])
    qx, qy = np.ones(len(a)), np.ones(len(a))
    for k, (i, j) in enumerate(((0, 2), (2, 2), (0, 4), (2, 4), (4, 4))):
        h = np.cos(i * phi) * r ** j
        qx += p[2 * k] * h
        qy += p[2 * k + 1] * h
    bx, by = anamorphic.polynomial(p, a[:, 0], a[:, 1])
    np.testing.assert_allclose(bx, a[:, 0] * qx, atol=1e-15)
    np.testing.assert_allclose(by, a[:, 1] * qy, atol=1e-15)


@pytest.mark.parametrize("model", ["anamorphic4", "anamorphic4-rescaled"])
def test_distort_derivatives_match_finite_differences(model):
    full = _full(model, **({"rescale": 1.2} if model.endswith("rescaled") else {}))
    p, rescaled = _p(full), model.endswith("rescaled")
    xy = RNG.uniform(-0.3, 0.3, (30, 2))
    (xd, yd), d_xy, d_coef = anamorphic.distort_parts_derivatives(p, rescaled, xy[:, 0], xy[:, 1])

    def f_point(v):
        x, y, _ = anamorphic.distort_parts(p, rescaled, v[0], v[1])
        return np.array([x, y])
    for i in range(len(xy)):
        num = numeric(f_point, xy[i].copy(), 1e-6)
        analytic = np.array([[d_xy[0][0][i], d_xy[0][1][i]], [d_xy[1][0][i], d_xy[1][1][i]]])
        assert np.abs(analytic - num).max() < 1e-8
    for k, name in enumerate(anamorphic.COEFFICIENTS):
        if name == "rescale" and not rescaled:
            assert d_coef[k] is None
            continue
        step = 1e-6 * max(1.0, abs(p[k]))

        def f_coef(c):
            q = p.copy()
            q[k] = c[0]
            x, y, _ = anamorphic.distort_parts(q, rescaled, xy[:, 0], xy[:, 1])
            return np.column_stack([x, y])
        num = numeric(f_coef, np.array([p[k]]), step)[..., 0]
        analytic = np.column_stack(d_coef[k])
        assert np.abs(analytic - num).max() < 1e-7 * max(1.0, np.abs(num).max()), name


def _scene(model, n_views=3, m=20):
    board = [RNG.uniform(-0.1, 0.1, (m - i, 2)) for i in range(n_views)]
    image = [RNG.uniform(0, 640, (m - i, 2)) for i in range(n_views)]
    pts = StackedPoints.from_views(board, image)
    poses = np.column_stack([RNG.normal(0, 0.3, (n_views, 3)), RNG.normal(0, 0.03, (n_views, 2)),
                             RNG.uniform(0.5, 0.8, n_views)])
    full = _full(model, **({"rescale": 1.1} if model.endswith("rescaled") else {}))
    K = np.array([[800.0 / full[FULL_ORDER.index("squeeze")], 0.0, 320.0], [0.0, 800.0, 240.0], [0, 0, 1]])
    return global_vector(K, full), poses, pts


@pytest.mark.parametrize("model", ["anamorphic4", "anamorphic4-rescaled"])
def test_global_jacobian_matches_finite_differences(model):
    g, poses, pts = _scene(model)
    _, Jg, _ = residuals_and_jacobians(g, poses, pts, model=model)
    n, m = pts.n_views, pts.per_view
    analytic = np.transpose(Jg, (0, 3, 2, 1)).reshape(n * m, 2, N_GLOBAL)
    scale = np.maximum(np.abs(g), 1e-2)
    num = numeric(lambda x: project_points(x * scale, poses, pts, model), g / scale, 1e-6) / scale
    assert np.abs(analytic - num).max() < 1e-5 * np.abs(num).max()
    # fx is fy / squeeze: its own slot moves nothing, and the squeeze moves u through fx too.
    assert np.all(analytic[:, :, 0] == 0.0) and np.abs(analytic[:, 0, SQUEEZE_ROW]).max() > 0


@pytest.mark.parametrize("model", ["anamorphic4", "anamorphic4-rescaled"])
def test_pose_jacobian_matches_finite_differences(model):
    g, poses, pts = _scene(model)
    _, _, Jp = residuals_and_jacobians(g, poses, pts, model=model)
    m = pts.per_view
    for i in range(pts.n_views):
        def f(pose):
            q = poses.copy()
            q[i] = pose
            return project_points(g, q, pts, model)[i * m:(i + 1) * m]
        num = numeric(f, poses[i].copy(), 1e-7)
        assert np.abs(np.transpose(Jp[i], (2, 1, 0)) - num).max() < 1e-5 * np.abs(num).max()


def test_camera_point_derivatives_match_finite_differences():
    g, _, _ = _scene("anamorphic4")
    points = np.column_stack([RNG.uniform(-0.3, 0.3, (25, 2)), np.ones(25)])
    uv, d_g, d_point = project_camera_points(g, points, "anamorphic4")
    scale = np.maximum(np.abs(g), 1e-2)
    num = numeric(lambda x: project_camera_points(x * scale, points, "anamorphic4")[0], g / scale, 1e-6) / scale
    assert np.abs(d_g - num).max() < 1e-5 * np.abs(num).max()
    num_p = np.stack([numeric(lambda q: project_camera_points(g, q[None], "anamorphic4")[0][0], points[i], 1e-7)
                      for i in range(len(points))])
    assert np.abs(d_point - num_p).max() < 1e-5 * np.abs(num_p).max()


def test_points_past_the_fold_have_no_image():
    """A strong degree-2 term folds A: those ideal points have no distorted image, and say so."""
    full = full_vector("anamorphic4", {"cx02": -0.9, "cy02": -0.9, "squeeze": 1.5})
    xy = np.array([[0.05, 0.0], [1.5, 0.0], [0.0, 3.0]])
    p = _p(full)
    xd, yd, ok = anamorphic.distort_parts(p, False, xy[:, 0], xy[:, 1])
    assert ok.tolist() == [True, False, False] and np.isnan(xd[1:]).all()
