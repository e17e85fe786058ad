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


# ---- a fisheye to every tool, through the export command ------------------------------------------

@pytest.fixture(scope="module")
def fisheye_json(tmp_path_factory):
    from zhang_calib.core.io import save_calibration

    obs, _, _ = fisheye_scene(12, 9, 6, np.random.default_rng(3), fov_deg=150.0, image_size=(640, 480))
    path = tmp_path_factory.mktemp("fisheye") / "fisheye.json"
    save_calibration(calibrate(obs, CalibrationOptions(model="fisheye")), path)
    return path


def test_a_fisheye_exports_to_nuke_as_st_maps_for_a_field_of_view(tmp_path, fisheye_json, capsys):
    import nkparser

    from zhang_calib.cli import main
    from zhang_calib.exchange.exr import read_exr

    out = tmp_path / "shot.nk"
    assert main(["export", str(fisheye_json), "-o", str(out)]) == 2  # no rectilinear image holds all of it
    assert "undistort to a chosen field of view (--fov, e.g. 120, with stmap or a Nuke export)" in capsys.readouterr().err
    assert not out.exists()
    assert main(["export", str(fisheye_json), "-o", str(out), "--fov", "120"]) == 0
    captured = capsys.readouterr()
    assert "wrote" in captured.out and "(nuke)" in captured.out
    assert "its LensDistortion node is written disabled: the ST maps are exact" in captured.err
    nodes = {n.name: n for n in nkparser.Script.from_string(out.read_text()).all_nodes()}
    assert nodes["zhang_calib_lens_distortion"].get("disable") == "true"
    undistort = read_exr(tmp_path / "shot_undistort.exr")
    w, h = (int(x) for x in nodes["zhang_calib_render_format"].get("format").strip('"').split()[:2])
    assert undistort.shape == (h, w, 4) and 0.5 < undistort[..., 3].mean() < 1.0  # the field of view is held
    assert main(["export", str(fisheye_json), "-o", str(tmp_path / "lens.txt"), "--format", "3de-radial4",
                 "--fov", "120"]) == 2
    assert "--fov sets the Nuke script's ST maps; the 3de-radial4 format has none" in capsys.readouterr().err


def test_a_fisheye_exports_to_3des_fisheye_model_and_the_pinhole_one_says_it_misses(tmp_path, fisheye_json, capsys):
    from zhang_calib.cli import main
    from zhang_calib.exchange.tde import parse_lens_file

    assert main(["export", str(fisheye_json), "-o", str(tmp_path / "fish.txt"), "--format", "3de-fisheye8"]) == 0
    assert "warning" not in capsys.readouterr().err
    lens, _ = parse_lens_file((tmp_path / "fish.txt").read_text())
    assert lens.model.label == "3DE4 Radial - Fisheye, Degree 8"
    assert main(["export", str(fisheye_json), "-o", str(tmp_path / "radial.txt"), "--format", "3de-radial4"]) == 0
    err = capsys.readouterr().err
    assert err.startswith("warning: the 3DE4 Radial - Standard, Degree 4 lens in this 3de-radial4 export is off by up to")
    assert "more than the 1 px the lens is trusted to; --format 3de-fisheye8 holds it" in err


def test_the_fidelity_tables_columns_for_a_fisheye(fisheye_json):
    from zhang_calib.exchange.fidelity import fidelity_table
    from zhang_calib.exchange.load import load_any

    rows = {r.target: r for r in fidelity_table(load_any(fisheye_json))}
    # The trusted region is where the board was: smaller than the frame, so the columns differ ...
    for name in ("3de-radial4", "3de-fisheye8", "blender-division"):
        assert rows[name].trusted.worst < rows[name].frame.worst, name
    assert rows["3de-fisheye8"].trusted.worst < 1.0 < rows["3de-radial4"].trusted.worst


def test_the_table_says_how_much_of_a_wide_fisheye_its_figures_cover():
    from zhang_calib.exchange.fidelity import fidelity_table, format_table

    obs, _, _ = fisheye_scene(12, 9, 6, np.random.default_rng(8), fov_deg=200.0, image_size=(640, 480))
    text = format_table(fidelity_table(calibrate(obs, CalibrationOptions(model="fisheye"))))
    assert "note: the figures cover the" in text and "of the frame and" in text
    assert "within 75 degrees of the axis; the rest is beyond every pinhole target" in text
