"""Each stage of core/solve/stages.py on its own, on a seeded synthetic scene (noise 0.2 px).

Tolerances come from the scene: the closed form is within a few percent of the truth, the refinement
within 4 sigma, a 40 px outlier is one point in 1400.
"""
import numpy as np
import pytest

from zhang_calib.core.solve import stages
from zhang_calib.core.solve.calibrate import calibrate
from zhang_calib.core.errors import DegenerateGeometryError, InputError, NotEnoughDataError
from zhang_calib.core.options import DEFAULT_OUTLIER_SIGMA, CalibrationOptions, parse_fixed
from zhang_calib.core.synthetic import random_scene
from zhang_calib.core.types import Observations, View


@pytest.fixture(scope="module")
def scene():
    return random_scene(12, 10, 7, np.random.default_rng(21))


def test_prepare_decides_what_is_free(scene):
    obs, _, _ = scene
    problem = stages.prepare(obs, CalibrationOptions(model="radial2", fixed={"k2": 0.0}))
    assert problem.free_names == ["fx", "fy", "cx", "cy", "k1"]
    assert not problem.principal_point_held and problem.warnings == []
    one = Observations(obs.image_size, obs.board, obs.views[:1])
    problem = stages.prepare(one, CalibrationOptions(model="none"))
    assert problem.principal_point_held and problem.free_names == ["fx", "fy"]
    assert problem.warnings == ["one view cannot fix the principal point: it was held at the image centre; add photos"]
    with pytest.raises(NotEnoughDataError, match="a free skew needs at least 3 views, and there is 1"):
        stages.prepare(one, CalibrationOptions(model="brown", free_skew=True))


def test_seed_is_close_and_refine_is_within_noise(scene):
    obs, K, full = scene
    problem = stages.prepare(obs, CalibrationOptions(model="brown"))
    start = stages.seed(problem)
    # The closed form ignores the distortion (k1 = -0.12 here), so it starts a few percent off; a
    # round of Zhang's alternation brings it closer, which the refinement below does not need.
    assert abs(start.g[0] - K[0, 0]) / K[0, 0] < 0.07 and abs(start.g[3] - K[0, 2]) < 40
    alternated = stages.seed(stages.prepare(obs, CalibrationOptions(model="brown", alternations=1)))
    assert abs(alternated.g[0] - K[0, 0]) / K[0, 0] < 0.03
    assert start.closed["K"].shape == (3, 3) and set(start.closed["distortion"]) == {"k1", "k2", "p1", "p2", "k3"}
    fit = stages.refine(problem, start)
    stats = stages.measure_uncertainty(problem, fit)
    truth = {"fx": K[0, 0], "fy": K[1, 1], "cx": K[0, 2], "cy": K[1, 2]}
    for index, name in ((0, "fx"), (1, "fy"), (3, "cx"), (4, "cy")):  # GLOBAL_NAMES order
        assert abs(fit.result.g[index] - truth[name]) < 4 * stats.std[name], name
    assert not fit.rejected.any() and np.array_equal(fit.inlier, problem.pts.valid)


def test_robust_and_outlier_passes_drop_nothing_unless_asked(scene):
    obs, _, _ = scene
    problem = stages.prepare(obs, CalibrationOptions(model="brown"))
    fit = stages.refine(problem, stages.seed(problem))
    assert stages.robust_pass(problem, fit) is fit
    checked = stages.outlier_pass(problem, fit)  # only looks: a clean scene has no wrong corner
    assert checked.result is fit.result and not checked.rejected.any() and not checked.suspects.any()
    assert checked.sigma_px == pytest.approx(0.2, rel=0.1)  # the scene's noise, per coordinate


def test_outlier_pass_drops_the_corner_that_is_40_px_off(scene):
    obs, _, _ = scene
    views = [View(v.name, v.image_points.copy(), v.point_ids) for v in obs.views]
    views[3].image_points[17] += (40.0, -25.0)
    bad = Observations(obs.image_size, obs.board, views)
    problem = stages.prepare(bad, CalibrationOptions(model="brown", robust="huber"))
    fit = stages.outlier_pass(problem, stages.robust_pass(problem, stages.refine(problem, stages.seed(problem))))
    assert np.flatnonzero(fit.rejected).tolist() == [3 * problem.pts.per_view + 17]
    cal = stages.pack(problem, fit, stages.measure_uncertainty(problem, fit), stages.seed(problem))
    assert cal.rejected == [(views[3].name, 17)]
    assert (f"1 point(s) unlike their neighbours and beyond {DEFAULT_OUTLIER_SIGMA:g} sigma were dropped as wrong "
            f"corners: {views[3].name} (1)") in cal.warnings


def test_the_stages_are_what_calibrate_runs(scene):
    obs, _, _ = scene
    options = CalibrationOptions(model="radial3")
    problem = stages.prepare(obs, options)
    start = stages.seed(problem)
    fit = stages.outlier_pass(problem, stages.robust_pass(problem, stages.refine(problem, start)))
    packed = stages.pack(problem, fit, stages.measure_uncertainty(problem, fit), start)
    whole = calibrate(obs, options)
    np.testing.assert_array_equal(packed.K, whole.K)
    assert packed.distortion == whole.distortion and packed.rms_px == whole.rms_px
    assert packed.options == options.to_json() == whole.options


def test_robust_implies_rejection_at_the_default_threshold_in_one_place():
    assert CalibrationOptions().rejection_sigma is None
    assert CalibrationOptions(robust="cauchy").rejection_sigma == DEFAULT_OUTLIER_SIGMA
    assert CalibrationOptions(robust="huber", outlier_sigma=3.0).rejection_sigma == 3.0
    assert CalibrationOptions(outlier_sigma=5.0).rejection_sigma == 5.0


@pytest.mark.parametrize("fixed, message", [
    ({"fx": -500.0}, r"a focal length is a positive number of pixels: cannot fix fx=-500"),
    ({"fy": 0.0}, r"a focal length is a positive number of pixels: cannot fix fy=0"),
    ({"k1": float("nan")}, r"the value fixed for k1 must be a finite number, not nan"),
    ({"k1": "0.1"}, r"the value fixed for k1 must be a finite number, not '0.1'"),
])
def test_impossible_fixed_values_are_refused(fixed, message):
    with pytest.raises(InputError, match=message):
        CalibrationOptions(fixed=fixed).check()


def test_parse_fixed():
    assert parse_fixed("k3=0, p1=0; fx = 1000") == {"k3": 0.0, "p1": 0.0, "fx": 1000.0}
    assert parse_fixed(["k3=0"]) == {"k3": 0.0}
    with pytest.raises(InputError, match=r"k1 is fixed twice \(k1=0 and k1=0.5\); give it once"):
        parse_fixed(["k1=0", "k1=0.5"])
    with pytest.raises(InputError, match=r"fix parameters as NAME=VALUE, e.g. k3=0; got 'k3'"):
        parse_fixed("k3")
    with pytest.raises(InputError, match=r"got '=3'"):
        parse_fixed("=3")


def test_one_view_records_the_principal_point_as_held(scene):
    obs, _, _ = scene
    one = Observations(obs.image_size, obs.board, obs.views[:1])
    cal = calibrate(one, CalibrationOptions(model="none"))
    W, H = obs.image_size
    assert cal.options["fix_principal_point"] is True
    assert (cal.K[0, 2], cal.K[1, 2]) == ((W - 1) / 2.0, (H - 1) / 2.0)
    # Solved again from what it records, it solves the same problem.
    again = calibrate(one, CalibrationOptions.from_json(cal.options))
    np.testing.assert_allclose(again.K, cal.K, rtol=1e-9)


@pytest.mark.parametrize("model", ["brown", "fisheye", "auto"])
def test_one_view_repeated_is_refused_whatever_the_model(scene, model):
    # Twenty copies of one view say what one view says: no focal length with a free principal point.
    # The fisheye's own start skips the closed form that catches it for pinhole models; unchecked,
    # --model auto fell back to it and fitted fx = 93 px at 0.28 px RMS to a frame of a clip shot at 467 px.
    obs, _, _ = scene
    view = obs.views[0]
    same = Observations(obs.image_size, obs.board, [View(f"copy{k}", view.image_points, view.point_ids)
                                                    for k in range(20)])
    with pytest.raises(DegenerateGeometryError, match="the views do not constrain the intrinsics: the boards look parallel"):
        calibrate(same, CalibrationOptions(model=model))
