"""The one rule for a view that disagrees with the others, shared by the CLI's warning and the panel.

A view is flagged above twice the median view RMS and above half a pixel, among 3 views or more.
"""
import numpy as np
import pytest

from zhang_calib.core.calibrate import calibrate, view_rms_limit
from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.synthetic import random_scene


def test_the_limit_is_twice_the_median_with_a_half_pixel_floor():
    assert view_rms_limit([0.4, 0.38, 0.42, 0.80]) == pytest.approx(0.82)
    assert view_rms_limit([0.1, 0.1, 0.12, 0.4]) == 0.5  # twice the median is only 0.22 px
    assert view_rms_limit([0.3, 2.0]) is None  # two views: no median to speak of


def test_calibrate_warns_exactly_the_views_above_the_limit():
    obs, _, _ = random_scene(8, 9, 6, np.random.default_rng(5), noise_px=0.3)
    rng = np.random.default_rng(6)
    obs.views[3].image_points += rng.normal(0.0, 1.0, obs.views[3].image_points.shape)  # about 1 px RMS
    cal = calibrate(obs, CalibrationOptions("brown"))
    limit = view_rms_limit([v.rms_px for v in cal.views])
    flagged = [v.name for v in cal.views if v.rms_px > limit]
    assert flagged == [obs.views[3].name]
    warned = [w for w in cal.warnings if "times the median" in w]
    assert len(warned) == 1 and obs.views[3].name in warned[0] and "over 2 times the median" in warned[0]
