"""Wide lenses through the exchange layer: the fidelity engine never calls a fisheye's or a division
lens's coefficients another model's; Blender's DIVISION holds our division models and COLMAP's
OPENCV_FISHEYE our fisheye exactly (checked by pycolmap); the OpenCV pinhole file refuses them."""
from dataclasses import replace

import numpy as np
import pycolmap
import pytest

from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.solve.calibrate import calibrate
from zhang_calib.core.lens.distortion import full_vector
from zhang_calib.core.errors import InputError
from zhang_calib.core.lens.projection import project
from zhang_calib.core.synthetic import fisheye_scene, random_scene
from zhang_calib.exchange.colmap import read_colmap, write_colmap
from zhang_calib.exchange.fidelity import EXACT, best_clip_model, convert
from zhang_calib.exchange.opencv_files import write_opencv


@pytest.fixture(scope="module")
def fisheye_cal():
    obs, _, _ = fisheye_scene(12, 9, 6, np.random.default_rng(3), fov_deg=150.0)
    return calibrate(obs, CalibrationOptions(model="fisheye"))


@pytest.fixture(scope="module")
def division_cal():
    full = full_vector("division2", {"k1": 0.25, "k2": -0.02})
    obs, _, _ = random_scene(12, 9, 6, np.random.default_rng(5), noise_px=0.3, full=full, model="division2")
    return calibrate(obs, CalibrationOptions(model="division2"))


def test_division_lens_is_blenders_division_exactly(division_cal):
    choice = best_clip_model(division_cal)
    assert choice.model == "DIVISION" and choice.conversion.badge == EXACT
    assert choice.settings.coefficients == {"division_k1": division_cal.distortion["k1"],
                                            "division_k2": division_cal.distortion["k2"]}


def test_no_pinhole_target_claims_a_fisheye_exactly(fisheye_cal):
    """A fisheye with k4 = 0 has zeros where the polynomial model keeps p1, p2 and k4: the old rule
    'exact when the other slots are zero' would have copied its k1 k2 k3 into POLYNOMIAL."""
    cal = fisheye_cal
    no_k4 = replace(cal, distortion=dict(cal.distortion, k4=0.0))
    for name in ("blender-polynomial", "blender-brown", "opencv", "blender-division"):
        conversion = convert(no_k4, name)
        assert not conversion.exact and conversion.badge != EXACT, name


def test_fisheye_to_colmap_is_opencv_fisheye_as_pycolmap_projects_it(tmp_path, fisheye_cal):
    cal = fisheye_cal
    write_colmap(cal, tmp_path / "sparse")
    rec = pycolmap.Reconstruction(str(tmp_path / "sparse"))
    camera = rec.cameras[1]
    assert camera.model.name == "OPENCV_FISHEYE"
    full = full_vector(cal.model, cal.distortion)
    board = cal.board.object_points
    X = np.column_stack([board, np.zeros(len(board))])
    for image in rec.images.values():
        view = next(v for v in cal.views if v.name == image.name)
        ours = project(cal.K, full, view.rvec, view.tvec, board, model="fisheye")
        X_cam = np.array([image.cam_from_world() * x for x in X])
        theirs = np.array(camera.img_from_cam(X_cam))
        assert np.abs(theirs - (ours + 0.5)).max() < 1e-6  # COLMAP's pixel centres are at +0.5
    back = read_colmap(tmp_path / "sparse")
    assert back.model == "fisheye" and back.distortion == pytest.approx(cal.distortion, abs=0)


def test_opencv_pinhole_file_refuses_wide_lenses(tmp_path, fisheye_cal, division_cal):
    for cal in (fisheye_cal, division_cal):
        with pytest.raises(InputError, match="OpenCV's calibration file holds the pinhole model"):
            write_opencv(cal, tmp_path / "cal.yaml")


def test_the_clip_choice_says_what_no_clip_model_reaches():
    obs, _, _ = fisheye_scene(12, 9, 6, np.random.default_rng(8), fov_deg=200.0)
    choice = best_clip_model(calibrate(obs, CalibrationOptions(model="fisheye")))
    assert "of the frame sees more than 75 degrees from the axis, which no clip model is fitted to" in choice.summary
