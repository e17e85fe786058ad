"""Calibrating anamorphic lenses made by 3DE's own code (tests/anamorphic_scene.py: views of a board
through LDPK's tde4_ldp_anamorphic_deg_4_rotate_squeeze_xy), with boards and with a lens grid."""
import numpy as np
import pytest

from anamorphic_scene import ldpk_scene, map_error
from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.solve.calibrate import calibrate

def _stated(cal, key="projection_std_px"):
    return np.array([x for row in cal.quality[key]["values"] for x in row if x is not None])


def test_noise_free_views_give_ldpk_lens_exactly():
    obs, K = ldpk_scene(1.5, 10, np.random.default_rng(5), noise_px=0.0)
    cal = calibrate(obs, CalibrationOptions(model="anamorphic4"))
    assert abs(cal.distortion["squeeze"] / 1.5 - 1) < 1e-9 and np.abs(cal.K - K).max() < 1e-6
    assert cal.distortion["rotation_deg"] == pytest.approx(0.2, abs=1e-9)
    assert np.nanmax(map_error(cal, K)) < 1e-6


@pytest.mark.slow
@pytest.mark.parametrize("squeeze", [1.33, 2.0])
def test_noisy_views_squeeze_within_a_tenth_of_a_percent(squeeze):
    obs, K = ldpk_scene(squeeze, 20, np.random.default_rng(int(100 * squeeze)), noise_px=0.3)
    cal = calibrate(obs, CalibrationOptions(model="auto"))
    assert cal.options["chosen_model"] == "anamorphic4"
    assert abs(cal.fy / cal.fx / squeeze - 1) < 1e-3 and cal.distortion["squeeze"] == pytest.approx(cal.fy / cal.fx)
    row = {r["model"]: r for r in cal.quality["model_selection"]}
    assert row["brown"]["cv_rms_px"] > row["anamorphic4"]["cv_rms_px"]
    # Where the map misses the truth, the trust map says it might: the fixed-ray error within its stated std.
    assert np.nanpercentile(map_error(cal, K), 95) < 2.5 * np.percentile(_stated(cal), 95)
