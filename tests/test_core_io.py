"""Observations and result files: round trips, and clear messages for bad files."""
import json

import numpy as np
import pytest

from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.solve.calibrate import calibrate
from zhang_calib.core.errors import InputError
from zhang_calib.core.io import (
    CALIBRATION_FORMAT,
    OBSERVATIONS_FORMAT,
    load_calibration,
    load_observations,
    observations_from_json,
    save_calibration,
    save_observations,
)
from zhang_calib.core.synthetic import random_scene


@pytest.fixture(scope="module")
def scene():
    obs, _, _ = random_scene(4, 9, 6, np.random.default_rng(5))
    return obs, calibrate(obs, CalibrationOptions(model="brown", free_skew=True))


def test_observations_round_trip(tmp_path, scene):
    obs, _ = scene
    save_observations(obs, tmp_path / "obs.json")
    data = json.loads((tmp_path / "obs.json").read_text())
    assert data["format"] == OBSERVATIONS_FORMAT and data["image_size"] == [1280, 960]
    back = load_observations(tmp_path / "obs.json")
    assert np.array_equal(back.board.object_points, obs.board.object_points)
    for a, b in zip(back.views, obs.views):
        assert a.name == b.name and np.array_equal(a.image_points, b.image_points)
        assert np.array_equal(a.point_ids, b.point_ids)


def test_calibration_round_trip_keeps_every_number(tmp_path, scene):
    """Every number as it was, but the residuals: to 6 decimals of a pixel (RESIDUAL_DECIMALS)."""
    _, cal = scene
    save_calibration(cal, tmp_path / "r.json")
    data = json.loads((tmp_path / "r.json").read_text())
    assert data["format"] == CALIBRATION_FORMAT
    assert set(data) >= {"image_size", "model", "K", "distortion", "board", "rms_px", "std", "views", "closed_form", "theta_deg"}
    assert set(data["std"]) == {"fx", "fy", "skew", "cx", "cy", "k1", "k2", "p1", "p2", "k3"}
    back = load_calibration(tmp_path / "r.json")
    assert np.array_equal(back.K, cal.K) and back.distortion == cal.distortion and back.std == cal.std
    assert back.rms_px == cal.rms_px and back.theta_deg == cal.theta_deg
    for a, b in zip(back.views, cal.views):
        assert np.array_equal(a.rvec, b.rvec) and np.array_equal(a.tvec, b.tvec) and a.rms_px == b.rms_px
        assert np.array_equal(a.pose_std, b.pose_std) and a.residuals.shape == b.residuals.shape
        assert np.all(np.abs(a.residuals - b.residuals) <= 5e-7 + 1e-12) and np.any(a.residuals != 0)
    assert np.array_equal(back.closed_form["K"], cal.closed_form["K"])


def test_views_without_point_ids_take_the_whole_board():
    data = {"format": OBSERVATIONS_FORMAT, "image_size": [4, 4], "board": {"object_points": [[0, 0], [1, 0], [0, 1]]},
            "views": [{"name": "a", "image_points": [[0, 0], [1, 0], [0, 1]]}]}
    assert list(observations_from_json(data).views[0].point_ids) == [0, 1, 2]
    data["views"][0]["image_points"].pop()
    with pytest.raises(InputError, match="has 2 points and no point_ids, but the board has 3"):
        observations_from_json(data)


def test_wrong_format_and_missing_file(tmp_path):
    path = tmp_path / "x.json"
    path.write_text(json.dumps({"format": "something/else"}))
    with pytest.raises(InputError, match="is not a zhang_calib.observations/1 file"):
        load_observations(path)
    with pytest.raises(InputError, match="cannot read"):
        load_calibration(tmp_path / "missing.json")


def test_saving_never_leaves_half_a_file(tmp_path, scene):
    _, cal = scene
    target = tmp_path / "r.json"
    target.write_text("previous result")
    cal.K = cal.K.copy()
    cal.K[0, 0] = float("nan")  # not representable in strict JSON: the save must fail and keep the old file
    with pytest.raises(ValueError):
        save_calibration(cal, target)
    assert target.read_text() == "previous result"


def test_every_view_read_at_once_is_each_view_read_alone_and_the_first_problem_is_named(scene):
    from zhang_calib.core import io
    from zhang_calib.core.io import observations_to_json

    obs, _ = scene
    data = json.loads(json.dumps(observations_to_json(obs)))
    data["views"][1]["image_points"][2] = [3, 4.5]  # whole numbers read as numbers too
    del data["views"][2]["point_ids"]
    read = observations_from_json(data)
    for raw, view in zip(data["views"], read.views):
        alone = io._numbers(raw["image_points"], "o", "p", 2)
        assert view.image_points.dtype == alone.dtype and np.array_equal(view.image_points, alone)
        ids = io._whole_numbers(raw["point_ids"], "o", "i") if "point_ids" in raw else np.arange(len(alone))
        assert view.point_ids.dtype == ids.dtype and np.array_equal(view.point_ids, ids)
    # A later view's bad points do not hide an earlier view's bad ids: views are judged in order.
    data["views"][0]["point_ids"][0] = 0.5
    data["views"][1]["image_points"][0][0] = "x"
    with pytest.raises(InputError, match=r"view 'view0000' point_ids must hold whole numbers only, not 0.5"):
        observations_from_json(data)
    data["views"][0]["point_ids"][0] = 0
    with pytest.raises(InputError, match=r"view 'view0001' image_points must hold numbers only, not 'x'"):
        observations_from_json(data)
    data["views"][1]["image_points"][0][0] = 2 ** 70  # beyond numpy's integers: still read as a number
    assert observations_from_json(data).views[1].image_points[0, 0] == 2.0 ** 70
