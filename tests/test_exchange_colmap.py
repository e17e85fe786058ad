"""COLMAP's text model, checked by COLMAP itself: pycolmap reads our folder and projects the board through
its own camera model and image poses; the pixels match ours plus COLMAP's half-pixel shift to 1e-6 px.

pycolmap is a test-only dependency (Makefile PINS), never shipped in the extension.
"""
import numpy as np
import pycolmap
import pytest

from test_exchange_fidelity import BROWN, K, SIZE, lens
from zhang_calib.core.lens.distortion import full_vector
from zhang_calib.core.errors import InputError
from zhang_calib.core.lens.projection import project
from zhang_calib.core.rotation import rodrigues_to_matrix
from zhang_calib.core.types import Board, ViewResult
from zhang_calib.exchange.colmap import read_colmap, write_colmap
from zhang_calib.exchange.load import load_any

BOARD = np.mgrid[0:9, 0:6].T.reshape(-1, 2) * 0.025


def with_views(cal):
    cal.board = Board(BOARD)
    poses = [((0.1, -0.2, 0.05), (-0.1, -0.06, 0.45)), ((-0.3, 0.25, 0.1), (-0.05, -0.08, 0.5)),
             ((0.2, 0.3, -0.1), (-0.12, -0.02, 0.4))]
    cal.views = [ViewResult(f"v{i}.jpg", np.array(r, float), np.array(t, float), 0.1, np.arange(54),
                            np.zeros((54, 2)), np.ones(54, bool)) for i, (r, t) in enumerate(poses)]
    return cal


@pytest.mark.parametrize("model,distortion,colmap_model", [
    ("brown", BROWN, "FULL_OPENCV"),
    ("brown", dict(BROWN, k3=0.0), "OPENCV"),
    ("radial2", {"k1": -0.2, "k2": 0.03}, "OPENCV"),
])
def test_pycolmap_projects_the_board_where_we_do_plus_half_a_pixel(tmp_path, model, distortion, colmap_model):
    cal = with_views(lens(model, distortion))
    write_colmap(cal, tmp_path / "sparse")
    rec = pycolmap.Reconstruction(str(tmp_path / "sparse"))
    camera = rec.cameras[1]
    assert camera.model.name == colmap_model and (camera.width, camera.height) == SIZE
    full = full_vector(cal.model, cal.distortion)
    X = np.column_stack([BOARD, np.zeros(len(BOARD))])
    for image in rec.images.values():
        view = next(v for v in cal.views if v.name == image.name)
        ours = project(cal.K, full, view.rvec, view.tvec, BOARD)
        # COLMAP's own pose and projection: world (the board) -> camera -> image.
        X_cam = np.array([image.cam_from_world() * x for x in X])
        theirs = np.array(camera.img_from_cam(X_cam))
        assert np.abs(theirs - (ours + 0.5)).max() < 1e-6
        # The 0.5 px question, explicitly: without the shift COLMAP is half a pixel off on both axes.
        assert np.allclose(theirs - ours, 0.5, atol=1e-6)
        R = rodrigues_to_matrix(view.rvec)
        assert np.abs(image.cam_from_world().rotation.matrix() - R).max() < 1e-12


def test_simple_radial_principal_point_is_shifted_by_half_a_pixel(tmp_path):
    square = K.copy()
    square[1, 1] = square[0, 0]
    cal = lens("radial2", {"k1": -0.2, "k2": 0.0}, square)
    write_colmap(cal, tmp_path / "m")
    camera = pycolmap.Reconstruction(str(tmp_path / "m")).cameras[1]
    assert camera.model.name == "SIMPLE_RADIAL"
    assert camera.params.tolist() == [square[0, 0], square[0, 2] + 0.5, square[1, 2] + 0.5, -0.2]


def test_round_trip_is_exact(tmp_path):
    for model, distortion in (("brown", BROWN), ("radial2", {"k1": -0.2, "k2": 0.03}), ("none", {})):
        cal = with_views(lens(model, distortion))
        write_colmap(cal, tmp_path / model)
        back = load_any(tmp_path / model)
        assert back.model == model and back.distortion == cal.distortion
        assert np.array_equal(back.K, cal.K)
        assert [v.name for v in back.views] == [v.name for v in cal.views]
        for a, b in zip(back.views, cal.views):
            assert np.abs(rodrigues_to_matrix(a.rvec) - rodrigues_to_matrix(b.rvec)).max() < 1e-14
            assert np.array_equal(a.tvec, b.tvec)
        assert load_any(tmp_path / model / "cameras.txt").K.tolist() == cal.K.tolist()


def test_refusals(tmp_path):
    skewed = lens()
    skewed.K = skewed.K.copy()
    skewed.K[0, 1] = 0.5
    with pytest.raises(InputError, match="skew, which COLMAP's camera models cannot hold"):
        write_colmap(skewed, tmp_path / "s")
    (tmp_path / "afile").write_text("x")
    with pytest.raises(InputError, match="is a file"):
        write_colmap(lens(), tmp_path / "afile")
    # A new folder is made with its missing parents; a parent that is a file is named.
    assert {p.name for p in write_colmap(lens(), tmp_path / "missing" / "deeper")} == {"cameras.txt", "images.txt",
                                                                                     "points3D.txt"}
    with pytest.raises(InputError, match=r"cannot write the COLMAP folder .*afile/deeper: .*afile is not a folder"):
        write_colmap(lens(), tmp_path / "afile" / "deeper" / "sparse")
    spaced = with_views(lens())
    spaced.views[0].name = "my photo.jpg"
    with pytest.raises(InputError, match="has a space"):
        write_colmap(spaced, tmp_path / "sp")

    def camera(line):
        folder = tmp_path / f"c{abs(hash(line))}"
        folder.mkdir()
        (folder / "cameras.txt").write_text("# a camera\n" + line + "\n")
        return folder

    with pytest.raises(InputError, match="FOV model, which our lens"):  # OPENCV_FISHEYE is our fisheye now
        read_colmap(camera("1 FOV 640 480 500 500 320 240 0.1"))
    with pytest.raises(InputError, match="rational terms k4-k6 are not zero"):
        read_colmap(camera("1 FULL_OPENCV 640 480 500 500 320 240 0 0 0 0 0 0.1 0 0"))
    with pytest.raises(InputError, match="has 8 parameters, not 3"):
        read_colmap(camera("1 OPENCV 640 480 500 500 320"))
    with pytest.raises(InputError, match="not a number"):
        read_colmap(camera("1 PINHOLE 640 480 500 500 320 abc"))
    with pytest.raises(InputError, match="holds no camera"):
        read_colmap(camera("# nothing"))
