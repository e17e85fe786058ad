"""The jackknife over views (core/trust/view_jackknife.py): its linearised steps against real refits,
its expectation under independent noise against a Monte Carlo of that noise, its chi-square quantile
against scipy's, and the larger of the two covariances where, and only where, the views disagree."""
import numpy as np
import pytest
from scipy.stats import chi2, norm

from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.solve import stages
from zhang_calib.core.solve.calibrate import calibrate
from zhang_calib.core.solve.refine import levenberg_marquardt
from zhang_calib.core.synthetic import correlated_scene, random_scene
from zhang_calib.core.trust import view_jackknife
from zhang_calib.core.types import Observations, View


def fit(obs, model="brown"):
    problem = stages.prepare(obs, CalibrationOptions(model=model))
    result = stages.robust_pass(problem, stages.refine(problem, stages.seed(problem)))
    return problem, result, stages.measure_uncertainty(problem, result)


def test_the_linearised_steps_match_refits_without_each_view():
    # 12 views of OpenCV's model: each view left out in turn and the lens refitted from the full
    # solution. One Gauss-Newton step is exact for a linear problem; here the refit's jackknife
    # variance of every parameter is within 10% of the linearised one.
    obs, _, _ = random_scene(12, 9, 6, np.random.default_rng(3), noise_px=0.3)
    problem, f, stats = fit(obs)
    refits = []
    for i in range(len(obs.views)):
        keep = [j for j in range(len(obs.views)) if j != i]
        part = stages.prepare(Observations(obs.image_size, obs.board, [obs.views[j] for j in keep]),
                              CalibrationOptions(model="brown"))
        refit = levenberg_marquardt(f.result.g, f.result.poses[keep], part.pts, f.param)
        refits.append(f.param.free_values(refit.g) - f.param.free_values(f.result.g))
    refits = np.array(refits)
    n = len(refits)
    refit_variance = (n - 1) / n * np.sum(refits ** 2, axis=0)
    linearised = np.diag(stats.views.jackknife)
    assert np.allclose(linearised, refit_variance, rtol=0.1), dict(zip(stats.views.names,
                                                                       (linearised / refit_variance).round(3)))


def test_the_expectation_under_independent_noise_matches_a_monte_carlo():
    # One geometry, 150 draws of independent noise: the jackknife's variance averages to E_0 on every
    # parameter (150 draws of a variance with ~10 degrees of freedom: about 4% uncertain), and few
    # parameters are widened (the two 1% tests: the one over all parameters widens about half of them
    # when it fires).
    scene, _, _ = random_scene(12, 9, 6, np.random.default_rng(8), noise_px=0.0)
    rng = np.random.default_rng(9)
    jackknives, expected, widened = [], [], []
    for _ in range(150):
        views = [View(v.name, v.image_points + rng.normal(0, 0.3, v.image_points.shape), v.point_ids)
                 for v in scene.views]
        _, _, stats = fit(Observations(scene.image_size, scene.board, views))
        jackknives.append(np.diag(stats.views.jackknife))
        expected.append(np.diag(stats.views.expected))
        widened.append(stats.views.widened)
    ratio = np.mean(jackknives, axis=0) / np.mean(expected, axis=0)
    assert np.all(np.abs(ratio - 1) < 0.15), dict(zip(stats.views.names, ratio.round(3)))
    assert np.mean(widened) < 0.05


@pytest.mark.parametrize("nu", [2, 5, 11, 29, 100])
@pytest.mark.parametrize("alpha", [0.01, 0.01 / 11])
def test_the_quantiles_match_scipys(nu, alpha):
    assert view_jackknife.normal_quantile(alpha) == pytest.approx(norm.isf(alpha), abs=1e-9)
    assert view_jackknife.chi2_ratio_quantile(nu, alpha) == pytest.approx(chi2.isf(alpha, nu) / nu, rel=0.03)


def test_clean_views_keep_the_pixel_noise_std():
    obs, _, _ = random_scene(20, 9, 6, np.random.default_rng(5), noise_px=0.2)
    cal = calibrate(obs, CalibrationOptions(model="brown", split_half=False))
    block = cal.quality["view_agreement"]
    assert block["reported"] == "pixel noise" and block["widened"] == [] and block["views"] == 20
    assert cal.std == pytest.approx(block["std_pixel_noise"])
    assert not any("disagree" in w for w in cal.warnings)


def test_views_that_share_an_error_widen_the_std_and_say_why():
    obs, _, _ = correlated_scene(20, 9, 6, np.random.default_rng(5), "moved board", 0.0005)
    cal = calibrate(obs, CalibrationOptions(model="brown", split_half=False))
    block = cal.quality["view_agreement"]
    assert block["reported"] == "views" and {"fx", "fy", "cx", "cy"} <= set(block["widened"])
    for name in block["widened"]:
        assert cal.std[name] == pytest.approx(block["std_views"][name])
        assert cal.std[name] > block["std_pixel_noise"][name]
    # The covariance every figure reads is the wider one: its diagonal is the reported std.
    names = cal.quality["covariance"]["names"]
    diagonal = np.sqrt(np.diag(cal.quality["covariance"]["matrix"]))
    assert diagonal == pytest.approx([cal.std[n] for n in names])
    warning = next(w for w in cal.warnings if w.startswith("the photos disagree with each other"))
    assert "a board that is not flat" in warning and "times" in warning


def test_too_few_views_keep_the_pixel_noise_std_and_say_so():
    obs, _, _ = random_scene(5, 9, 6, np.random.default_rng(5), noise_px=0.2)
    cal = calibrate(obs, CalibrationOptions(model="radial2"))
    block = cal.quality["view_agreement"]
    assert block["views"] == 0 and block["note"] == "5 views are too few to compare (at least 6)"
    assert cal.std == pytest.approx(block["std_pixel_noise"])
