"""Bad input gets a CalibrationError with a sentence, never a numpy traceback."""
import json

import numpy as np
import pytest

from zhang_calib.cli import main
from zhang_calib.core.solve import refine
from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.solve.calibrate import calibrate
from zhang_calib.core.solve.stages import stack
from zhang_calib.core.lens.camera_model import global_vector
from zhang_calib.core.errors import (
    CalibrationError,
    ConvergenceError,
    DegenerateGeometryError,
    InputError,
    NotEnoughDataError,
)
from zhang_calib.core.io import observations_to_json
from zhang_calib.core.lens.projection import project
from zhang_calib.core.synthetic import random_scene, zhang_simulation
from zhang_calib.core.types import Observations, View


@pytest.fixture
def obs():
    return random_scene(4, 9, 6, np.random.default_rng(3))[0]


def test_every_error_is_a_calibration_error():
    for cls in (InputError, NotEnoughDataError, DegenerateGeometryError, ConvergenceError):
        assert issubclass(cls, CalibrationError)


def test_free_skew_needs_three_views(obs):
    obs.views = obs.views[:2]
    with pytest.raises(NotEnoughDataError, match="free skew needs at least 3 views"):
        calibrate(obs, CalibrationOptions(free_skew=True))


def test_no_views(obs):
    obs.views = []
    with pytest.raises(NotEnoughDataError, match="no views"):
        calibrate(obs)


def test_too_few_points_in_a_view(obs):
    v = obs.views[1]
    obs.views[1] = View(v.name, v.image_points[:3], v.point_ids[:3])
    with pytest.raises(NotEnoughDataError, match="'view0001' has 3 points; at least 4"):
        calibrate(obs)


def test_collinear_points_in_a_view(obs):
    v = obs.views[2]
    row = np.arange(9)  # the first row of the 9 x 6 board: one line
    obs.views[2] = View(v.name, v.image_points[row], row)
    with pytest.raises(NotEnoughDataError, match="lie on one line"):
        calibrate(obs)


def test_nan_points(obs):
    obs.views[0].image_points[5, 1] = np.nan
    with pytest.raises(InputError, match="NaN or infinite"):
        calibrate(obs)


def test_infinite_board_points(obs):
    obs.board.object_points[0, 0] = np.inf
    with pytest.raises(InputError, match="NaN or infinite"):
        calibrate(obs)


def test_mismatched_point_counts(obs):
    obs.views[0].point_ids = obs.views[0].point_ids[:-1]
    with pytest.raises(InputError, match="54 image points but 53 point ids"):
        calibrate(obs)


def test_point_id_beyond_the_board(obs):
    obs.views[0].point_ids[0] = 99
    with pytest.raises(InputError, match="point id 99"):
        calibrate(obs)


def test_pure_translation_is_degenerate():
    obs, K, poses = zhang_simulation(0.0, np.random.default_rng(0))
    rvec, tvec = poses[0]
    board = obs.board.object_points
    shifted = [
        View(f"shift{i}", project(K, np.zeros(6), rvec, tvec + [0.02 * i, -0.01 * i, 0.05 * i], board), np.arange(len(board)))
        for i in range(3)
    ]
    # The shifted boards run past the 512 px frame's right edge: a larger frame holds them.
    with pytest.raises(DegenerateGeometryError, match="parallel to each other or the camera only translated"):
        calibrate(Observations((600, 600), obs.board, shifted), CalibrationOptions(model="none"))


def test_unknown_model_and_bad_fixed_names(obs):
    with pytest.raises(InputError, match="unknown distortion model 'omnidirectional'"):
        calibrate(obs, CalibrationOptions(model="omnidirectional"))
    with pytest.raises(InputError, match="cannot fix k3: model 'radial2'"):
        calibrate(obs, CalibrationOptions(model="radial2", fixed={"k3": 0.0}))
    with pytest.raises(InputError, match="both free"):
        calibrate(obs, CalibrationOptions(free_skew=True, fixed={"skew": 0.0}))


def test_non_convergence_is_reported():
    obs, K, full = random_scene(5, 9, 6, np.random.default_rng(4))
    pts = stack(obs)
    param = refine.make_parametrisation(global_vector(K * 1.3, full), ["fx", "fy", "cx", "cy"], False)
    poses = np.tile([0.0, 0.0, 0.0, 0.0, 0.0, 0.5], (5, 1))
    with pytest.raises(ConvergenceError, match="did not converge in 2 iterations"):
        refine.levenberg_marquardt(global_vector(K * 1.3, full), poses, pts, param, max_iterations=2)


def test_cli_prints_the_sentence_and_exits_non_zero(tmp_path, capsys, obs):
    obs.views = obs.views[:2]
    path = tmp_path / "obs.json"
    path.write_text(json.dumps(observations_to_json(obs)))
    code = main(["calibrate", str(path), "--free-skew", "-o", str(tmp_path / "r.json")])
    assert code == 2
    assert "error: a free skew needs at least 3 views" in capsys.readouterr().err
    assert not (tmp_path / "r.json").exists()


def test_cli_reports_an_unreadable_observations_file(tmp_path, capsys):
    path = tmp_path / "obs.json"
    path.write_text("{not json")
    assert main(["calibrate", str(path), "-o", str(tmp_path / "r.json")]) == 2
    assert "is not valid JSON" in capsys.readouterr().err


def test_collinearity_of_many_views_at_once_agrees_with_one_at_a_time():
    """collinear_each (every view in one pass) against collinear (the scatter's eigenvalues by
    eigvalsh): spread sets, sets on a line up to a tilt far below and far above the tolerance, one
    spot, one point and none."""
    from zhang_calib.core.validation import collinear, collinear_each

    rng = np.random.default_rng(5)
    line = np.column_stack([np.linspace(0, 300, 20), np.linspace(10, 160, 20)])
    normal = np.array([-150.0, 300.0]) / np.hypot(150.0, 300.0)
    sets = [rng.uniform(0, 1000, size=(n, 2)) for n in (4, 9, 54)]
    sets += [line + offset * normal * rng.standard_normal((20, 1)) for offset in (0.0, 1e-9, 1e-3, 1.0)]
    sets += [np.full((6, 2), 7.5), np.array([[3.0, 4.0]]), np.empty((0, 2))]
    expected = [bool(collinear(s)) if len(s) else True for s in sets]
    assert collinear_each(sets).tolist() == expected
    assert expected[:3] == [False] * 3 and expected[3:5] == [True, True] and expected[5:7] == [False, False]
