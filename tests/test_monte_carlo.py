"""Honest uncertainty: over Zhang's simulation (section 5.1), the reported standard deviations must
match the spread of the estimates, and the estimates must be unbiased.

300 trials at 0.5 px noise, 3 planes, skew free, no distortion. The sample standard deviation of 300
draws is itself uncertain by about 1/sqrt(2 * 300) = 4%, so a 20% tolerance has room for that; the
mean of 300 draws is uncertain by std / sqrt(300) = 0.06 std.
"""
import numpy as np
import pytest

from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.solve.calibrate import calibrate
from zhang_calib.core.synthetic import zhang_monte_carlo, zhang_simulation

pytestmark = pytest.mark.slow  # Monte Carlos of hundreds of calibrations

TRIALS = 300
NAMES = ("fx", "fy", "skew", "cx", "cy")


@pytest.fixture(scope="module")
def trials():
    return zhang_monte_carlo(TRIALS, 0.5, seed=2000)


def test_reported_std_matches_the_spread_within_20_percent(trials):
    estimates, reported, _ = trials
    spread = estimates.std(axis=0, ddof=1)
    mean_reported = reported.mean(axis=0)
    for name, s, r in zip(NAMES, spread, mean_reported):
        assert r == pytest.approx(s, rel=0.2), f"{name}: reported {r:.3f}, spread {s:.3f}"


def test_estimates_are_unbiased_within_their_std(trials):
    estimates, reported, truth = trials
    bias = estimates.mean(axis=0) - truth
    spread = estimates.std(axis=0, ddof=1)
    # Unbiased within the std of one estimate, as asked; and in fact within 4 standard errors of the mean.
    assert np.all(np.abs(bias) < spread), dict(zip(NAMES, bias))
    assert np.all(np.abs(bias) < 4 * spread / np.sqrt(TRIALS)), dict(zip(NAMES, bias / spread))


def test_noise_level_is_recovered(trials):
    # The residual RMS per coordinate estimates the injected 0.5 px (within the dof correction).
    rng = np.random.default_rng(1)
    obs, _, _ = zhang_simulation(0.5, rng)
    cal = calibrate(obs, CalibrationOptions(model="none", free_skew=True))
    n_obs = 2 * sum(len(v.point_ids) for v in obs.views)
    sigma = cal.rms_px / np.sqrt(2) * np.sqrt(n_obs / (n_obs - 5 - 18))
    assert sigma == pytest.approx(0.5, rel=0.1)


def test_std_of_the_brown_model_matches_its_spread():
    # The same for OpenCV's 5-coefficient model on a 10-view scene, distortion included: 200 noisy
    # copies (0.3 px) of one noise-free scene. Sample std of 200 draws: about 5% uncertain.
    from zhang_calib.core.synthetic import random_scene
    from zhang_calib.core.types import Observations, View

    names = ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3")
    scene, _, _ = random_scene(10, 9, 6, np.random.default_rng(42), noise_px=0.0)
    rng = np.random.default_rng(7)
    estimates, reported = [], []
    for _ in range(200):
        views = [View(v.name, v.image_points + rng.normal(0.0, 0.3, v.image_points.shape), v.point_ids)
                 for v in scene.views]
        cal = calibrate(Observations(scene.image_size, scene.board, views), CalibrationOptions(model="brown"))
        values = {"fx": cal.fx, "fy": cal.fy, "cx": cal.cx, "cy": cal.cy, **cal.distortion}
        estimates.append([values[n] for n in names])
        reported.append([cal.std[n] for n in names])
    ratio = np.array(reported).mean(axis=0) / np.array(estimates).std(axis=0, ddof=1)
    assert np.all(np.abs(ratio - 1.0) < 0.2), dict(zip(names, ratio.round(3)))
