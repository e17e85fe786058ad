"""The lens library (core/library/): stations, the spline and its uncertainty, the refusals, the file."""
from __future__ import annotations

import math

import numpy as np
import pytest

from zhang_calib.core.errors import InputError, NotEnoughDataError
from zhang_calib.core.library import interpolate as spline
from zhang_calib.core.library.build import StationInput, build_library, check_stations
from zhang_calib.core.library.evaluate import calibration_at, lens_at, profiled
from zhang_calib.core.library.record import library_from_json, library_to_json
from zhang_calib.core.library.settings import LensSettings, parse_distance, parse_focal, parse_station
from zhang_calib.core.library.synthetic import IMAGE_SIZE, zoom_station
from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.types import Observations

FOCALS = (18.0, 30.0, 42.0, 55.0)


def station_inputs(focals=FOCALS, seed=4, n_views=12, focus=2.0):
    rng = np.random.default_rng(seed)
    inputs = []
    for f in focals:
        settings, obs = zoom_station(f, rng, focus_m=focus, n_views=n_views)
        inputs.append(StationInput(f"synthetic/{f:g}mm", settings, {"focal": "given", "focus": "given"}, obs))
    return inputs


@pytest.fixture(scope="module")
def library():
    return build_library(station_inputs(), CalibrationOptions(model="radial3"))


def test_station_arguments():
    assert parse_station("photos/@focal=35mm,focus=2m") == ("photos/", LensSettings(35.0, 2.0))
    assert parse_station("a@b/clip.mp4@focal=18,focus=inf,iris=f/4") == ("a@b/clip.mp4", LensSettings(18.0, math.inf, 4.0))
    assert parse_station("photos/") == ("photos/", LensSettings())
    assert parse_distance("150cm") == pytest.approx(1.5)
    assert parse_distance("6ft") == pytest.approx(1.8288)
    assert parse_focal("24") == 24.0
    with pytest.raises(InputError, match="settings are focal=..., focus=..., iris=..."):
        parse_station("photos@zoom=35mm")
    with pytest.raises(InputError, match="focal is given twice"):
        parse_station("photos@focal=35mm,focal=50mm")
    with pytest.raises(InputError, match="a focal length is a positive number of millimetres"):
        parse_station("photos@focal=-3mm")
    with pytest.raises(InputError, match="a focus distance is a positive length"):
        parse_station("photos@focal=35mm,focus=near")


def test_the_grid_is_refused_by_name():
    with pytest.raises(InputError, match="stations 35mm and 35mm are at the same setting"):
        spline.station_grid([LensSettings(35.0), LensSettings(35.0)], ["35mm", "35mm"])
    with pytest.raises(InputError, match="station b has no focus distance while others do"):
        spline.station_grid([LensSettings(18.0, 2.0), LensSettings(35.0)], ["a", "b"])
    with pytest.raises(InputError, match="no station at 35 mm, focus 1 m"):
        spline.station_grid([LensSettings(18.0, 2.0), LensSettings(35.0, 2.0), LensSettings(18.0, 1.0)],
                            ["a", "b", "c"])
    with pytest.raises(InputError, match="station x: no focal length"):
        spline.station_grid([LensSettings(None, 2.0)], ["x"])


def test_refusals_before_calibrating():
    inputs = station_inputs(focals=(18.0, 35.0), n_views=4)
    other = inputs[1].observations
    inputs[1].observations = Observations((640, 480), other.board, other.views)
    with pytest.raises(InputError, match=r"station 35mm@2m \(synthetic/35mm\) is 640 x 480 px, but station 18mm@2m is "
                                         r"1200 x 800 px"):
        check_stations(inputs)
    inputs = station_inputs(focals=(18.0, 35.0), n_views=4)
    inputs[1].observations.views = inputs[1].observations.views[:2]
    with pytest.raises(NotEnoughDataError, match=r"station 35mm@2m \(synthetic/35mm\) has 2 view\(s\); a station needs "
                                                 "at least 3"):
        check_stations(inputs)
    inputs = station_inputs(focals=(18.0, 35.0), n_views=4)
    inputs[0].camera, inputs[1].camera = "Canon EOS 80D", "Nikon D7500"
    with pytest.raises(InputError, match="shot on different cameras"):
        check_stations(inputs)
    with pytest.raises(InputError, match="at least two stations"):
        check_stations(inputs[:1])


def test_a_mislabelled_station_is_refused():
    inputs = station_inputs(focals=(18.0, 30.0, 55.0), n_views=6)
    inputs[1].settings = LensSettings(60.0, 2.0)  # the 30 mm photos, called 60 mm
    with pytest.raises(InputError, match="do not look like one lens on one body"):
        build_library(inputs, CalibrationOptions(model="radial2"))


def test_the_spline_passes_through_every_station(library):
    for station in library.stations:
        cal = calibration_at(library, station.settings.focal_mm)
        assert np.allclose(cal.K, station.calibration.K, rtol=0, atol=1e-6)
        for name, value in station.calibration.distortion.items():
            assert cal.distortion[name] == pytest.approx(value, abs=1e-9)
        for name, std in station.calibration.std.items():
            assert cal.std[name] == pytest.approx(std, rel=1e-4)
        assert cal.quality["interpolation"]["max_error_px"] == 0.0
        assert cal.views == [] and cal.options["library"]["on_station"]


def test_two_stations_interpolate_linearly():
    """Through two nodes PCHIP is the straight line, so half-way the weights are 1/2 and the covariance of
    independent stations is a quarter of their sum."""
    grid = spline.station_grid([LensSettings(20.0), LensSettings(40.0)], ["a", "b"])
    values = np.array([[1.0, 10.0], [3.0, 30.0]])
    assert np.allclose(spline.interpolate(grid, values, 30.0, 0.0), [2.0, 20.0])
    w = spline.weights(grid, values, 30.0, 0.0)
    assert np.allclose(w, 0.5, atol=1e-6)
    covs = np.array([np.diag([1.0, 4.0]), np.diag([9.0, 16.0])])
    assert np.allclose(spline.covariance(w, covs), np.diag([2.5, 5.0]), atol=1e-6)


def test_the_uncertainty_carried_through_matches_monte_carlo(library):
    """The linearised covariance of the interpolated lens against the spread of interpolating stations
    drawn from their own covariances (the same spline, no linearisation)."""
    setting = 36.0
    g, cov = lens_at(library, setting, 0.5)
    profile, Q, C = profiled(library)
    grid = library.grid()
    rng = np.random.default_rng(0)
    draws = []
    for _ in range(400):
        noisy = np.array([rng.multivariate_normal(q, c, check_valid="ignore") for q, c in zip(Q, C)])
        draws.append(profile.backward(spline.interpolate(grid, noisy, setting, 0.5)))
    draws = np.array(draws)
    for k in (0, 1, 3, 4, 5, 6, 9):  # fx, fy, cx, cy, k1, k2, k3
        assert np.std(draws[:, k]) == pytest.approx(np.sqrt(cov[k, k]), rel=0.15)


def test_refuses_settings_outside_the_range(library):
    with pytest.raises(InputError, match=r"focal length 70 mm is outside the library's range \(18-55 mm\)"):
        calibration_at(library, 70.0)
    with pytest.raises(InputError, match="focal length 17.9 mm is outside"):
        calibration_at(library, 17.9)
    with pytest.raises(InputError, match="stations were all shot at focus 2 m: it does not vary focus"):
        calibration_at(library, 35.0, 1.0)


def test_leave_one_out_at_inner_stations_only(library):
    ends = (library.stations[0], library.stations[-1])
    assert all(not s.leave_one_out for s in ends)
    for station in library.stations[1:-1]:
        loo = station.leave_one_out["zoom"]
        assert 0 < loo["rms_px"] <= loo["max_px"]
        assert len(loo["neighbours"]) == 2
    between = calibration_at(library, 24.0)
    assert between.quality["interpolation"]["max_error_px"] > 0
    assert "interpolated between stations 18mm@2m and 30mm@2m" in between.warnings[0]


def test_the_file_round_trips(library):
    data = library_to_json(library)
    again = library_from_json(data)
    assert [s.name for s in again.stations] == [s.name for s in library.stations]
    assert np.allclose(again.values(), library.values())
    assert library_to_json(again) == data
    with pytest.raises(InputError, match="is not a zhang_calib.lens_library/1 file"):
        library_from_json({"format": "zhang_calib.calibration/1"}, "cal.json")


def test_focus_pull_library():
    """A prime pulled from 1 m to infinity: one focal length, focus varying; breathing interpolated over
    dioptres."""
    rng = np.random.default_rng(9)
    inputs = []
    for focus in (1.0, 2.0, math.inf):
        settings, obs = zoom_station(35.0, rng, focus_m=focus if math.isfinite(focus) else 1e9, n_views=10)
        inputs.append(StationInput(f"pull/{focus}", LensSettings(35.0, focus), {"focal": "given"}, obs))
    lib = build_library(inputs, CalibrationOptions(model="radial2"))
    assert [s.name for s in lib.stations] == ["35mm@inf", "35mm@2m", "35mm@1m"]
    cal = calibration_at(lib, 35.0, 1.5)
    near, far = lib.stations[2].calibration.fx, lib.stations[1].calibration.fx
    assert min(near, far) < cal.fx < max(near, far)
    with pytest.raises(InputError, match=r"focus 0.5 m is outside the library's focus range \(1 m to inf\)"):
        calibration_at(lib, 35.0, 0.5)


def test_parameter_keys_over_focal_length(library):
    """The per-parameter keys a curve-keyed lens file takes: every station's own values, and between
    them keys close enough that the straight line between neighbours projects within 0.01 px of the spline."""
    from zhang_calib.core.lens.camera_model import project_camera_points
    from zhang_calib.core.library.evaluate import LibrarySpline
    from zhang_calib.core.library.keys import parameter_keys

    keys = parameter_keys(library)
    assert set(keys) == {"fx", "fy", "cx", "cy", "k1", "k2", "k3"}
    focals = np.array([z for z, _, _ in keys["fx"]])
    assert np.all(np.diff(focals) > 0) and all(f in focals for f in FOCALS)
    for station in library.stations:
        i = int(np.flatnonzero(focals == station.settings.focal_mm)[0])
        assert keys["k1"][i][2] == pytest.approx(station.calibration.distortion["k1"], abs=1e-12)
        assert keys["fx"][i][1] == 2.0
    spline = LibrarySpline(library)
    names = ["fx", "fy", "skew", "cx", "cy", "k1", "k2", "p1", "p2", "k3", "k4"]
    u, v = np.meshgrid(np.linspace(0, IMAGE_SIZE[0] - 1, 9), np.linspace(0, IMAGE_SIZE[1] - 1, 7))
    for z in np.linspace(18.3, 54.7, 23):
        g_keys = np.array([np.interp(z, focals, [v for _, _, v in keys[n]]) if n in keys else 0.0 for n in names])
        ours = spline.parameters(z, 0.5)
        rays = np.column_stack([(u.ravel() - ours[3]) / ours[0], (v.ravel() - ours[4]) / ours[1], np.ones(u.size)])
        assert np.abs(project_camera_points(g_keys, rays, model="radial3")[0]
                      - project_camera_points(ours, rays, model="radial3")[0]).max() < 0.01


def test_an_anamorphic_library_keeps_fx_at_fy_over_the_squeeze():
    """Every parameter has its own spline, but an anamorphic lens's fx is no parameter: between stations
    it is the interpolated fy over the interpolated squeeze, as at every station."""
    from zhang_calib.core.lens.distortion import FULL_ORDER
    from zhang_calib.core.synthetic import random_scene

    rng = np.random.default_rng(12)
    inputs = []
    for f, squeeze in ((18.0, 1.45), (30.0, 1.5), (42.0, 1.6)):
        fy = f / 24.0 * IMAGE_SIZE[0]
        K = np.array([[fy / squeeze, 0.0, IMAGE_SIZE[0] / 2 + 3.0], [0.0, fy, IMAGE_SIZE[1] / 2 - 2.0], [0.0, 0.0, 1.0]])
        full = np.zeros(len(FULL_ORDER))
        for slot, value in (("cx02", -0.01 * 18.0 / f), ("cy02", -0.02 * 18.0 / f), ("squeeze", squeeze)):
            full[FULL_ORDER.index(slot)] = value
        obs, _, _ = random_scene(12, 9, 6, rng, noise_px=0.3, image_size=IMAGE_SIZE, K=K, full=full,
                                 model="anamorphic4", board_fraction=0.7, spread=0.3)
        inputs.append(StationInput(f"synthetic/{f:g}mm", LensSettings(f, 2.0), {"focal": "given", "focus": "given"}, obs))
    library = build_library(inputs, CalibrationOptions(model="anamorphic4"))
    cal = calibration_at(library, 24.0)
    assert cal.model == "anamorphic4"
    assert cal.fy / cal.fx == pytest.approx(cal.distortion["squeeze"], rel=1e-12)
    assert 1.45 < cal.distortion["squeeze"] < 1.5
    # fx's std, as a calibration of its own states it: through fy's and the squeeze's, to first order.
    fy, s = cal.fy, cal.distortion["squeeze"]
    assert cal.std["fx"] ** 2 >= (cal.std["fy"] / s) ** 2 + (fy * cal.std["squeeze"] / s ** 2) ** 2 - \
        2 * cal.std["fy"] * cal.std["squeeze"] * fy / s ** 3 - 1e-12
    assert 0 < cal.std["fx"] < cal.std["fy"] / s + fy * cal.std["squeeze"] / s ** 2 + 1e-12
    station = library.stations[1].calibration
    on_node = calibration_at(library, 30.0)
    assert np.allclose(on_node.K, station.K, rtol=1e-9) and on_node.distortion == pytest.approx(station.distortion)
