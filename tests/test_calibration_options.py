"""Options on seeded synthetic scenes, with tolerances from the injected noise (0.2 px)."""
import numpy as np
import pytest

from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.solve.calibrate import calibrate
from zhang_calib.core.lens.distortion import FULL_ORDER, MODELS
from zhang_calib.core.synthetic import random_scene

K_SQUARE = np.array([[1000.0, 0.0, 647.3], [0.0, 1000.0, 475.9], [0.0, 0.0, 1.0]])


def within_std(cal, truth: dict, sigmas=4.0):
    for name, value in truth.items():
        got = {"fx": cal.fx, "fy": cal.fy, "cx": cal.cx, "cy": cal.cy}.get(name, cal.distortion.get(name))
        assert abs(got - value) < sigmas * cal.std[name], f"{name}: {got} vs {value} (std {cal.std[name]})"


@pytest.mark.parametrize("model", ["radial2", "radial3", "brown", "brown4"])
def test_each_model_recovers_its_truth(model):
    full = np.zeros(6)
    true = {"k1": -0.15, "k2": 0.06, "p1": 5e-4, "p2": -4e-4, "k3": -0.01, "k4": 0.004}
    for name in MODELS[model]:
        full[FULL_ORDER.index(name)] = true[name]
    obs, K, _ = random_scene(15, 11, 8, np.random.default_rng(11), full=full)
    cal = calibrate(obs, CalibrationOptions(model=model))
    assert list(cal.distortion) == list(MODELS[model])
    within_std(cal, {"fx": K[0, 0], "fy": K[1, 1], "cx": K[0, 2], "cy": K[1, 2]})
    within_std(cal, {n: true[n] for n in MODELS[model]})
    assert cal.rms_px == pytest.approx(0.2 * np.sqrt(2), rel=0.1)


def test_fix_aspect_gives_fx_equal_fy():
    obs, K, _ = random_scene(10, 9, 6, np.random.default_rng(12), K=K_SQUARE)
    cal = calibrate(obs, CalibrationOptions(fix_aspect=True))
    assert cal.fx == cal.fy
    assert cal.std["fx"] == cal.std["fy"]
    assert abs(cal.fx - 1000.0) < 4 * cal.std["fx"]


def test_fix_principal_point_holds_the_image_centre():
    obs, _, _ = random_scene(10, 9, 6, np.random.default_rng(13))
    cal = calibrate(obs, CalibrationOptions(fix_principal_point=True))
    assert (cal.cx, cal.cy) == ((1280 - 1) / 2, (960 - 1) / 2)
    assert "cx" not in cal.std and "cy" not in cal.std


def test_fix_a_named_coefficient():
    obs, _, full = random_scene(10, 9, 6, np.random.default_rng(14))
    cal = calibrate(obs, CalibrationOptions(model="brown", fixed={"k3": full[4], "p1": 0.0}))
    assert cal.distortion["k3"] == full[4] and cal.distortion["p1"] == 0.0
    assert "k3" not in cal.std and "p1" not in cal.std and "k1" in cal.std


def test_fix_an_intrinsic_at_a_value():
    obs, K, _ = random_scene(10, 9, 6, np.random.default_rng(15))
    cal = calibrate(obs, CalibrationOptions(fixed={"fx": 1001.0}))
    assert cal.fx == 1001.0 and "fx" not in cal.std


def test_skew_is_zero_unless_freed():
    obs, _, _ = random_scene(6, 9, 6, np.random.default_rng(16))
    assert calibrate(obs).skew == 0.0
    free = calibrate(obs, CalibrationOptions(free_skew=True))
    assert abs(free.skew) < 4 * free.std["skew"] and free.theta_deg == pytest.approx(90.0, abs=0.1)


@pytest.mark.parametrize("n_views", [1, 2])
def test_one_and_two_views_calibrate(n_views):
    # One view cannot fix the principal point, which is then held at the image centre: put it there.
    K = np.array([[1000.0, 0.0, 639.5], [0.0, 1000.0, 479.5], [0.0, 0.0, 1.0]])
    obs, K, _ = random_scene(n_views, 11, 8, np.random.default_rng(17), K=K, full=np.zeros(6))
    cal = calibrate(obs, CalibrationOptions(model="none"))
    assert abs(cal.fx - 1000.0) < 4 * cal.std["fx"] and abs(cal.fy - 1000.0) < 4 * cal.std["fy"]
    assert any("view" in w for w in cal.warnings)


@pytest.mark.parametrize("loss", ["huber", "cauchy"])
def test_outliers_are_rejected_and_reported_by_view_and_point_id(loss):
    obs, K, full = random_scene(12, 9, 6, np.random.default_rng(18))
    bad = [(2, 7), (5, 30), (9, 0)]
    for view, point in bad:
        obs.views[view].image_points[point] += [6.0, -4.0]
    plain = calibrate(obs)
    robust = calibrate(obs, CalibrationOptions(robust=loss, outlier_sigma=4.0))
    assert sorted(robust.rejected) == sorted((obs.views[v].name, p) for v, p in bad)
    assert robust.rms_px == pytest.approx(0.2 * np.sqrt(2), rel=0.15)
    assert abs(robust.fx - K[0, 0]) < abs(plain.fx - K[0, 0]) or abs(robust.fx - K[0, 0]) < 2 * robust.std["fx"]
    view = robust.views[2]
    assert not view.inlier[list(view.point_ids).index(7)]
    assert np.linalg.norm(view.residuals[list(view.point_ids).index(7)]) > 5.0
    assert any(w.startswith("3 point(s) unlike their neighbours and beyond 4 sigma were dropped as wrong corners")
               for w in robust.warnings), robust.warnings
    assert robust.quality["outliers"]["dropped"] == 3 and robust.rms_px_all > robust.rms_px
    # Without rejection the same corners are only named, with the option that drops them.
    assert any(" point(s) look like wrong corners" in w and w.endswith("calibrate with --robust to drop them")
               for w in plain.warnings), plain.warnings
    suspected = {(name, pid) for name, ids in plain.quality["outliers"]["suspected"].items() for pid in ids}
    assert plain.rejected == [] and {(obs.views[v].name, p) for v, p in bad} <= suspected


def test_partial_views_with_point_ids():
    obs, K, _ = random_scene(8, 11, 8, np.random.default_rng(19))
    rng = np.random.default_rng(20)
    for v in obs.views:
        keep = np.sort(rng.choice(len(v.point_ids), size=rng.integers(20, 60), replace=False))
        v.image_points, v.point_ids = v.image_points[keep], v.point_ids[keep]
    cal = calibrate(obs)
    within_std(cal, {"fx": K[0, 0], "fy": K[1, 1], "cx": K[0, 2], "cy": K[1, 2]})
    assert [len(v.residuals) for v in cal.views] == [len(v.point_ids) for v in obs.views]


def test_pose_std_is_reported_per_view():
    obs, _, _ = random_scene(6, 9, 6, np.random.default_rng(21))
    cal = calibrate(obs)
    for v in cal.views:
        assert v.pose_std.shape == (6,) and np.all(v.pose_std > 0)
        assert np.all(v.pose_std[:3] < np.radians(1.0)) and np.all(v.pose_std[3:] < 0.01)
