"""The lens grid on rendered photos (tests/data/lens-grid-render, SOURCE.md): `calibrate --grid` through the
CLI on a Cycles render of the default chart through a known Brown lens, against that lens."""
import json
from pathlib import Path

import numpy as np

from zhang_calib.cli import main
from zhang_calib.core.io import load_calibration, load_observations
from zhang_calib.core.lens.distortion import full_vector
from zhang_calib.core.synthetic import aligned_error

DATA = Path(__file__).parent / "data" / "lens-grid-render"
TRUTH = json.loads((DATA / "truth.json").read_text())
K_TRUE = np.array(TRUTH["K"])
FULL_TRUE = full_vector(TRUTH["model"], TRUTH["distortion"])


def _calibrate(tmp_path, photos, *flags):
    out, obs = tmp_path / "lens.json", tmp_path / "obs.json"
    assert main(["calibrate", *[str(DATA / p) for p in photos], "--board", str(DATA / "chart.json"), "--grid",
                 "--model", "brown", *flags, "-o", str(out), "--observations-out", str(obs), "--no-cache"]) == 0
    cal = load_calibration(out)
    error = aligned_error(cal.K, full_vector(cal.model, cal.distortion), cal.model, K_TRUE, FULL_TRUE, "brown",
                          tuple(TRUTH["image_size"]))
    return cal, error, load_observations(obs)


def _detection_error(obs):
    """(M,) px: each detected corner from where the true lens puts it."""
    out = []
    for view in obs.views:
        true = np.array([TRUTH["photos"][Path(view.name).name]["corners_px"][i] for i in view.point_ids], float)
        out.append(np.linalg.norm(view.image_points - true, axis=1))
    return np.concatenate(out)


def test_one_rendered_shot_with_the_focal_length_given(tmp_path):
    cal, error, obs = _calibrate(tmp_path, ["grid.jpg"], "--focal-mm", "30", "--sensor-mm", "36")
    detected = _detection_error(obs)
    assert len(detected) > 700 and np.sqrt(np.mean(detected ** 2)) < 0.1  # the grid to the frame's edges
    assert np.sqrt(np.nanmean(error ** 2)) < 0.1 and np.nanmax(error) < 0.4
    # The principal point, which one shot pins only through where the distortion is centred: within 1 px,
    # and within 3 of its own stated standard deviations.
    off = np.abs(cal.K[:2, 2] - K_TRUE[:2, 2])
    assert off.max() < 1.0 and np.all(off < 3 * np.array([cal.std["cx"], cal.std["cy"]]))


def test_with_the_tilted_render_the_focal_length_is_measured(tmp_path):
    cal, error, _ = _calibrate(tmp_path, ["grid.jpg", "tilted.jpg"])
    assert cal.quality["grid"]["focal_measured"]
    assert abs(cal.fy / K_TRUE[1, 1] - 1) < 0.002 and abs(cal.fy - K_TRUE[1, 1]) < 3 * cal.std["fy"]
    assert np.sqrt(np.nanmean(error ** 2)) < 0.2 and np.nanmax(error) < 0.8
