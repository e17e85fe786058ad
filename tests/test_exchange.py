"""zhang_calib.exchange: OpenCV FileStorage files, our JSON, the summary, EXR, and the two commands.

The round trip is held to exact equality: FileStorage writes doubles with 17 significant digits,
which is enough to come back bit for bit.
"""
import json

import cv2
import numpy as np
import pytest

from zhang_calib.cli import COMMANDS, main
from zhang_calib.core.errors import InputError
from zhang_calib.core.io import load_calibration, save_calibration
from zhang_calib.core.tools.stmap import build_stmap
from zhang_calib.core.types import Board, Calibration, ViewResult
from zhang_calib.exchange.exr import read_exr, write_exr
from zhang_calib.exchange.formats import save
from zhang_calib.exchange.load import load_any
from zhang_calib.exchange.opencv_files import read_opencv, write_opencv
from zhang_calib.exchange.summary import summary_text

# Awkward values on purpose: nothing here survives a round trip unless every digit is kept.
K = np.array([[532.80116173200263, 0.0, 342.45831555157844], [0.0, 532.93364137019522, 233.88539161289084],
              [0.0, 0.0, 1.0]])
DIST = {"k1": -0.28088316507603227, "k2": 0.025173746734738193, "p1": 0.0012166860120002914,
        "p2": -0.00013534760592213596, "k3": 0.16359658493680003}


def full_calibration(model="brown", distortion=DIST):
    view = ViewResult("left01.jpg", np.array([0.1, -0.2, 0.3]), np.array([-0.05, 0.02, 0.4]), 0.17,
                      np.arange(3), np.full((3, 2), 0.1), np.ones(3, bool))
    return Calibration(image_size=(640, 480), model=model, K=K, distortion=dict(distortion),
                       board=Board(np.array([[0, 0], [0.025, 0], [0, 0.025]])), rms_px=0.19272453488189217,
                       std={"fx": 0.52, "k1": 0.0021}, views=[view], closed_form={"K": K, "distortion": {}},
                       iterations=7, termination="converged")


def assert_same_intrinsics(a, b):
    assert a.image_size == b.image_size and a.model == b.model
    assert np.array_equal(a.K, b.K)
    assert a.distortion == b.distortion
    assert a.rms_px == b.rms_px


@pytest.mark.parametrize("suffix", [".yaml", ".json", ".xml"])
def test_round_trip_ours_opencv_filestorage_ours(tmp_path, suffix):
    ours = tmp_path / "cal.json"
    save_calibration(full_calibration(), ours)
    cal = load_calibration(ours)
    out = tmp_path / f"opencv{suffix}"
    write_opencv(cal, out)

    # OpenCV reads it back itself, with the names its calibration sample uses.
    fs = cv2.FileStorage(str(out), cv2.FILE_STORAGE_READ)
    assert np.array_equal(fs.getNode("camera_matrix").mat(), K)
    assert np.array_equal(fs.getNode("distortion_coefficients").mat().ravel(),
                          [DIST[n] for n in ("k1", "k2", "p1", "p2", "k3")])
    assert (fs.getNode("image_width").real(), fs.getNode("image_height").real()) == (640, 480)
    fs.release()

    back = read_opencv(out)
    assert_same_intrinsics(back, cal)
    again = tmp_path / "again.json"
    save(back, again)
    assert_same_intrinsics(load_any(again), cal)


def test_radial2_model_survives_via_our_key(tmp_path):
    cal = full_calibration("radial2", {"k1": -0.1, "k2": 0.01})
    write_opencv(cal, tmp_path / "r2.yml")
    assert read_opencv(tmp_path / "r2.yml").model == "radial2"


def write_foreign(path, coeffs, **extra):
    """A file as another tool (OpenCV's calibration sample) writes it, with no zhang_calib keys."""
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", 1920)
    fs.write("image_height", 1080)
    fs.write("camera_matrix", np.array([[1500.0, 0, 959.5], [0, 1500.0, 539.5], [0, 0, 1]]))
    if coeffs is not None:
        fs.write("distortion_coefficients", np.asarray(coeffs, float).reshape(1, -1))
    for key, value in extra.items():
        fs.write(key, value)
    fs.release()


@pytest.mark.parametrize("coeffs,expected_k3", [([-0.1, 0.02, 0.001, 0.002], 0.0),
                                                ([-0.1, 0.02, 0.001, 0.002, 0.05], 0.05),
                                                ([-0.1, 0.02, 0.001, 0.002, 0.05, 0, 0, 0], 0.05),
                                                (None, 0.0)])
def test_imports_opencv_pinhole_files(tmp_path, coeffs, expected_k3):
    write_foreign(tmp_path / "c.yaml", coeffs, distortion_model="plumb_bob")
    cal = load_any(tmp_path / "c.yaml")
    assert cal.model == "brown" and cal.image_size == (1920, 1080) and cal.fx == 1500.0
    assert cal.distortion["k3"] == expected_k3
    assert cal.distortion["p2"] == (0.002 if coeffs else 0.0)


@pytest.mark.parametrize("coeffs,extra,message", [
    ([-0.1, 0.02, 0, 0, 0.05, 0.3, 0, 0], {}, "rational distortion terms \\(k4\\)"),
    ([-0.1, 0.02, 0, 0, 0, 0, 0, 0, 0.001, 0, 0, 0], {}, "thin-prism"),
    ([-0.1, 0.02, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0.01, 0], {}, "tilted-sensor"),
    ([0.1, 0.01, 0.001, 0.0001], {"distortion_model": "fisheye"}, "'fisheye' camera model"),
    ([0.1, 0.01, 0.001, 0.0001], {"distortion_model": "equidistant"}, "'equidistant' camera model"),
    ([0.1, 0.01, 0.001, 0.0001], {"xi": 1.2}, "omnidirectional"),
    ([0.1, 0.01, 0.001], {}, "3 distortion coefficients"),
])
def test_refuses_models_we_cannot_represent(tmp_path, coeffs, extra, message):
    write_foreign(tmp_path / "c.yaml", coeffs, **extra)
    with pytest.raises(InputError, match=message):
        load_any(tmp_path / "c.yaml")


def test_refuses_broken_files(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        load_any(tmp_path / "missing.yaml")
    (tmp_path / "obs.json").write_text(json.dumps({"format": "zhang_calib.observations/1"}))
    with pytest.raises(InputError, match="not a calibration"):
        load_any(tmp_path / "obs.json")
    fs = cv2.FileStorage(str(tmp_path / "nosize.yaml"), cv2.FILE_STORAGE_WRITE)
    fs.write("camera_matrix", np.eye(3))
    fs.release()
    with pytest.raises(InputError, match="needs image_width and image_height"):
        load_any(tmp_path / "nosize.yaml")
    with pytest.raises(InputError, match="cannot tell"):
        load_any(tmp_path / "cal.txt")
    (tmp_path / "junk.yaml").write_text("%YAML:1.0\n---\ncamera_matrix: [1, 2\n")
    with pytest.raises(InputError, match="not an OpenCV FileStorage file"):
        load_any(tmp_path / "junk.yaml")


def test_refuses_an_r8_term_opencv_cannot_hold_and_keeps_the_old_file(tmp_path):
    target = tmp_path / "c.yaml"
    target.write_text("old")
    cal = full_calibration("brown4", {**DIST, "k4": 0.01})
    with pytest.raises(InputError, match="r\\^8 term"):
        write_opencv(cal, target)
    assert target.read_text() == "old"
    write_opencv(full_calibration("brown4", {**DIST, "k4": 0.0}), target)  # k4 = 0 is representable
    assert read_opencv(target).model == "brown4"


def test_summary_names_the_numbers():
    text = summary_text(full_calibration())
    assert "fx              532.8012 px +/- 0.52" in text
    assert "k1              -0.28088317 +/- 0.0021" in text
    assert "left01.jpg" in text and "overscan needed 1." in text


def test_exr_round_trip_and_refusals(tmp_path):
    image = np.random.default_rng(0).random((5, 7, 4)).astype(np.float32)
    write_exr(tmp_path / "a.exr", image)
    assert np.array_equal(read_exr(tmp_path / "a.exr"), image)
    with pytest.raises(InputError, match="ending in .exr"):
        write_exr(tmp_path / "a.png", image)
    with pytest.raises(InputError, match="no such file"):
        read_exr(tmp_path / "b.exr")


def test_cli_stmap_and_export(tmp_path, capsys, monkeypatch):
    # The real main(), with only this commands registered, so another command's import
    # problem does not hide (or cause) a failure here.
    monkeypatch.setattr("zhang_calib.cli.COMMANDS", {k: v for k, v in COMMANDS.items() if k in ("stmap", "export")})
    ours = tmp_path / "cal.json"
    save_calibration(full_calibration(), ours)
    assert main(["stmap", str(ours), "--direction", "redistort", "--overscan", "auto",
                 "-o", str(tmp_path / "map.exr")]) == 0
    written = read_exr(tmp_path / "map.exr")
    expected = build_stmap(full_calibration(), "redistort", "auto").rgba()
    assert np.array_equal(written, expected) and written.shape == (480, 640, 4)
    assert "render at 742x556" in capsys.readouterr().out

    assert main(["export", str(ours), "-o", str(tmp_path / "cv.json"), "--format", "opencv-json"]) == 0
    assert_same_intrinsics(load_any(tmp_path / "cv.json"), load_calibration(ours))
    assert main(["export", str(tmp_path / "cv.json"), "-o", str(tmp_path / "s.txt"), "--format", "text"]) == 0
    assert "zhang_calib calibration summary" in (tmp_path / "s.txt").read_text()

    assert main(["stmap", str(ours), "--direction", "redistort", "--overscan", "0.5", "-o",
                 str(tmp_path / "bad.exr")]) == 2
    assert "overscan must be at least 1" in capsys.readouterr().err
    assert not (tmp_path / "bad.exr").exists()


def test_opencv_json_is_strict_json_and_commented_json_still_loads(tmp_path):
    write_opencv(full_calibration(), tmp_path / "a.json")
    assert json.loads((tmp_path / "a.json").read_text())["image_width"] == 640
    fs = cv2.FileStorage(str(tmp_path / "b.json"), cv2.FILE_STORAGE_WRITE)
    fs.writeComment("another tool")
    for key, value in (("image_width", 640), ("image_height", 480), ("camera_matrix", K)):
        fs.write(key, value)
    fs.release()
    assert "//" in (tmp_path / "b.json").read_text()
    assert np.array_equal(load_any(tmp_path / "b.json").K, K)


def test_an_imported_calibration_without_rms_or_board_saves_as_ours(tmp_path):
    write_foreign(tmp_path / "c.yaml", [-0.1, 0.02, 0.001, 0.002, 0.05])
    cal = load_any(tmp_path / "c.yaml")
    assert np.isnan(cal.rms_px) and len(cal.board.object_points) == 0
    save(cal, tmp_path / "ours.json")
    back = load_any(tmp_path / "ours.json")
    assert np.isnan(back.rms_px) and np.array_equal(back.K, cal.K) and back.distortion == cal.distortion
