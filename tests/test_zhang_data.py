"""Zhang's own data and published result (TPAMI 2000, section 6.2; MSR-TR-98-71)."""
import numpy as np
import pytest

from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.solve.calibrate import calibrate
from zhang_calib.core.rotation import rodrigues_to_matrix

from zhang_data import observations, published


@pytest.fixture(scope="module")
def result():
    return calibrate(observations(), CalibrationOptions(model="radial2", free_skew=True))


def test_intrinsics_match_zhangs_published_values(result):
    K, (k1, k2), _ = published()
    assert result.fx == pytest.approx(K[0, 0], abs=0.01)
    assert result.fy == pytest.approx(K[1, 1], abs=0.01)
    assert result.cx == pytest.approx(K[0, 2], abs=0.01)
    assert result.cy == pytest.approx(K[1, 2], abs=0.01)
    assert result.skew == pytest.approx(K[0, 1], abs=0.001)
    assert result.distortion["k1"] == pytest.approx(k1, abs=1e-4)
    assert result.distortion["k2"] == pytest.approx(k2, abs=1e-3)


def test_rms_per_coordinate_is_zhangs(result):
    # shared/data/zhang1998/SOURCE.md: RMS per coordinate 0.2379 px at Zhang's optimum.
    assert result.rms_px / np.sqrt(2) == pytest.approx(0.2379, abs=1e-4)


def test_poses_match_the_published_extrinsics(result):
    _, _, poses = published()
    for view, (R, t) in zip(result.views, poses):
        # Zhang prints R to 6 digits and t in inches to 5-6 digits.
        assert np.abs(rodrigues_to_matrix(view.rvec) - R).max() < 2e-5
        assert np.abs(view.tvec - t).max() < 2e-5 * 0.0254 * 100


def test_standard_deviations_match_an_independent_solver(result):
    # SOURCE.md: std at the optimum from a plain least-squares solver.
    expected = {"fx": 1.41, "fy": 1.39, "skew": 0.078, "cx": 0.71, "cy": 0.66, "k1": 0.0041, "k2": 0.025}
    for name, value in expected.items():
        assert result.std[name] == pytest.approx(value, rel=0.03), name


def test_closed_form_is_reported_and_refinement_changes_it(result):
    K0 = result.closed_form["K"]
    # The closed form ignores distortion, so it lands tens of pixels from the ML focal length...
    assert 800 < K0[0, 0] < 900 and 800 < K0[1, 1] < 900
    assert abs(K0[0, 0] - result.fx) > 1.0
    assert set(result.closed_form["distortion"]) == {"k1", "k2"}


def test_theta_is_reported_with_free_skew(result):
    # gamma = alpha cot(theta): 0.2045 px of skew on alpha = 832.5 is 0.014 degrees off square.
    assert result.theta_deg == pytest.approx(np.degrees(np.arctan2(result.fx, result.skew)))
    assert result.theta_deg == pytest.approx(89.986, abs=0.001)
