"""Honest outliers (core/trust/outliers.py): wrong corners found and dropped, good points kept, a model
misfit told apart from wrong corners, and both RMS figures reported."""
from pathlib import Path

import numpy as np
import pytest

from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.solve.calibrate import calibrate
from zhang_calib.core.trust.outliers import norm_threshold, robust_sigma
from zhang_calib.core.synthetic import random_scene


def test_the_threshold_is_the_chi_square_of_k_sigma():
    # 3 sigma two-sided is p = 0.0027; chi-square(2) isf of that is -2 ln p = 11.83.
    assert norm_threshold(3.0) == pytest.approx(-2 * np.log(0.0026998), rel=1e-4)
    rng = np.random.default_rng(1)
    residuals = rng.normal(0, 0.3, (5000, 2))
    residuals[:100] += 40.0  # 2 % of wild points barely move a MAD
    assert robust_sigma(residuals) == pytest.approx(0.3, rel=0.05)


@pytest.mark.parametrize("seed", [31, 32, 33])
def test_two_percent_of_wrong_corners_are_found_and_the_good_points_kept(seed):
    rng = np.random.default_rng(seed)
    obs, _, _ = random_scene(20, 9, 6, rng, noise_px=0.3)
    slots = [(v, p) for v in range(len(obs.views)) for p in range(54)]
    chosen = rng.choice(len(slots), int(0.02 * len(slots)), replace=False)
    bad = set()
    for index in chosen:
        v, p = slots[index]
        angle = rng.uniform(0, 2 * np.pi)
        obs.views[v].image_points[p] += rng.uniform(5, 30) * np.array([np.cos(angle), np.sin(angle)])
        bad.add((obs.views[v].name, p))
    cal = calibrate(obs, CalibrationOptions(model="brown", robust="huber"))
    dropped = set(cal.rejected)
    assert len(dropped & bad) >= 0.98 * len(bad), (len(dropped & bad), len(bad))
    assert len(dropped - bad) <= 0.005 * (len(slots) - len(bad)), sorted(dropped - bad)
    assert cal.rms_px == pytest.approx(0.3 * np.sqrt(2), rel=0.1)  # the kept points: noise only
    assert cal.rms_px_all > 3 * cal.rms_px  # every point, the wrong corners too


def test_the_clean_sample_photos_lose_almost_nothing():
    from zhang_calib.core.patterns import BoardSpec
    from zhang_calib.detect import detect_photos

    obs = detect_photos([Path(__file__).parent / "data" / "opencv-left"], BoardSpec("chessboard", 9, 6, "25mm"),
                        workers=1).observations
    for options in (CalibrationOptions(model="brown", robust="huber"), CalibrationOptions(model="brown", outlier_sigma=3.0)):
        cal = calibrate(obs, options)
        assert len(cal.rejected) <= 0.005 * 12 * 54, (options, cal.rejected)


def test_a_model_misfit_is_called_systematic_and_kept():
    """A strongly distorted lens calibrated without distortion: the residuals beyond the threshold come
    in smooth patches, not alone, so nothing is dropped and the warning says why and where."""
    obs, _, _ = random_scene(12, 9, 6, np.random.default_rng(5), noise_px=0.2,
                             full=np.array([-0.3, 0.1, 0.0, 0.0, 0.0, 0.0]))
    cal = calibrate(obs, CalibrationOptions(model="none", robust="huber"))
    assert len(cal.rejected) <= 0.01 * 12 * 54
    outliers = cal.quality["outliers"]
    # Measured: 11 points beyond 4 sigma kept as systematic, 5 board-corner points dropped.
    assert sum(map(len, outliers["systematic"].values())) >= max(5, 2 * len(cal.rejected))
    (warning,) = [w for w in cal.warnings if "systematic" in w]
    assert "move together with their neighbours" in warning and "they were kept" in warning
    assert any(name in warning for name in outliers["systematic"])
