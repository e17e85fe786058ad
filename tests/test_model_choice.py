"""`--model auto` (core/trust/model_choice.py) on synthetic lenses whose model is known, and on real photos.

Ten seeded scenes per truth (15 views of a 9 x 6 board, 0.3 px noise). Tangential terms of 3e-3 and
2e-3 shift the frame edges by several pixels, far above the noise: auto must find them.
"""
from pathlib import Path

import numpy as np
import pytest

from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.solve.calibrate import calibrate
from zhang_calib.core.lens.distortion import full_vector
from zhang_calib.core.trust.model_choice import CANDIDATES, NOISE_SIGMAS
from zhang_calib.core.trust.quality import frame_corners, trusted_mask
from zhang_calib.core.synthetic import random_scene
from zhang_calib.core.lens.undistort import undistort_pixels

TRUTHS = {
    "none": np.zeros(6),
    "radial2": np.array([-0.15, 0.06, 0.0, 0.0, 0.0, 0.0]),
    "brown": np.array([-0.15, 0.06, 3e-3, -2e-3, -0.02, 0.0]),
}


@pytest.mark.parametrize("truth", list(TRUTHS))
def test_auto_picks_the_true_model_or_a_simpler_one_within_noise(truth):
    picks = []
    for seed in range(10):
        obs, _, _ = random_scene(15, 9, 6, np.random.default_rng(100 + seed), noise_px=0.3, full=TRUTHS[truth])
        cal = calibrate(obs, CalibrationOptions())
        table = {row["model"]: row for row in cal.quality["model_selection"]}
        assert sum(row["chosen"] for row in table.values()) == 1 and table[cal.model]["chosen"]
        assert cal.options["model"] == "auto" and cal.options["chosen_model"] == cal.model
        assert list(table) == list(CANDIDATES)
        picks.append(cal.model)
    assert all(CANDIDATES.index(p) <= CANDIDATES.index(truth) for p in picks), picks  # never a richer model
    assert picks.count(truth) >= 9, picks


def test_a_lens_wild_at_the_corners_has_them_untrusted():
    """Boards only in the middle of the frame: whatever auto returns, a frame corner its lens puts more
    than a pixel away from the truth is marked untrusted."""
    for seed in range(5):
        obs, K, full = random_scene(15, 9, 6, np.random.default_rng(200 + seed), noise_px=0.3,
                                    full=TRUTHS["brown"], board_fraction=0.35, spread=0.03)
        cal = calibrate(obs, CalibrationOptions())
        mask = trusted_mask(cal)
        corners = frame_corners(cal.image_size)
        truth, _ = undistort_pixels(K, full, corners)
        ours, ok = undistort_pixels(cal.K, full_vector(cal.model, cal.distortion), corners)
        off = np.where(ok, np.hypot(*(ours - truth).T), np.inf)
        for (x, y), error in zip(corners.astype(int), off):
            if error > 1.0:
                assert not mask[y, x], (seed, cal.model, error)


def test_the_sample_photos_choose_a_model_with_a_table():
    from zhang_calib.core.patterns import BoardSpec
    from zhang_calib.detect import detect_photos

    obs = detect_photos([Path(__file__).parent / "data" / "opencv-left"], BoardSpec("chessboard", 9, 6, "25mm"),
                        workers=1).observations
    cal = calibrate(obs)  # the default is auto
    table = cal.quality["model_selection"]
    # The bow check of brown says a flat board fits these photos as well, so brown+warp is not fitted.
    tried = [row for row in table if row["cv_rms_px"] is not None]
    assert [row["model"] for row in table if row not in tried] == ["brown+warp"]
    assert next(row for row in table if row not in tried)["note"].startswith("not tried: a flat board fits as well")
    best = min(row["cv_rms_px"] for row in tried)
    chosen = next(row for row in table if row["chosen"])
    assert chosen["model"] == cal.model and cal.model != "none"
    # The held-out error is a little above the fit's own RMS, as an honest prediction is.
    assert all(row["cv_rms_px"] >= 0.99 * row["rms_px"] for row in tried)
    assert chosen["cv_rms_px"] < best * 1.05
    assert cal.quality["trusted"]["fraction"] >= 0.90
    assert NOISE_SIGMAS == 2.0


def test_an_explicit_model_is_kept():
    obs, _, _ = random_scene(8, 9, 6, np.random.default_rng(3), noise_px=0.3)
    cal = calibrate(obs, CalibrationOptions(model="brown"))
    assert cal.model == "brown" and "model_selection" not in cal.quality and cal.options["model"] == "brown"


def test_two_views_use_the_few_views_model_and_say_so():
    """Too few views to hold any out: auto uses FEW_VIEWS_MODEL, warns, and records it as chosen, as
    every other auto calibration does (docs/formats.md), so the bow check after it can run."""
    from zhang_calib.core.trust.model_choice import FEW_VIEWS_MODEL

    obs, _, _ = random_scene(2, 9, 6, np.random.default_rng(4), noise_px=0.3)
    cal = calibrate(obs, CalibrationOptions())
    assert cal.model == FEW_VIEWS_MODEL == "radial2"
    assert cal.options["model"] == "auto" and cal.options["chosen_model"] == "radial2"
    assert cal.options["board_warp"] is False
    assert any("auto cannot cross-validate: it used radial2" in w for w in cal.warnings)
