"""BoardSpec, lengths, board.json and the shared pattern options (core/patterns.py, cli/pattern_options.py)."""
import argparse
import json

import numpy as np
import pytest

from zhang_calib.cli.pattern_options import add_pattern_arguments, spec_from_args
from zhang_calib.core.errors import InputError
from zhang_calib.core.patterns import BoardSpec, load_board_json, parse_length, save_board_json


@pytest.mark.parametrize("text, metres", [("25mm", 0.025), ("2.5cm", 0.025), ("0.025m", 0.025),
                                          (" 25 mm ", 0.025), ("1in", 0.0254), (0.03, 0.03), ("1e-2m", 0.01)])
def test_parse_length(text, metres):
    assert parse_length(text) == pytest.approx(metres, rel=1e-12)


@pytest.mark.parametrize("text, message", [
    ("25 furlongs", r"cannot read the length '25 furlongs'; write it with a unit, like 25mm"),
    ("mm", r"cannot read the length 'mm'"),
    ("", r"cannot read the length ''"),
    ("abc", r"cannot read the length 'abc'"),
    ("-3mm", r"the length '-3mm' must be positive"),
    ("0mm", r"the length '0mm' must be positive"),
    ("25", r"the length '25' has no unit: say 25mm, 2.5cm, 0.025m or 1in"),
    ("0.025", r"the length '0.025' has no unit"),
    ("1e-12m", r"the length '1e-12m' is 0 mm; a printed pattern's squares are 0.1 mm to 10 m"),
    ("1e9m", r"the length '1e9m' is 1000000000000 mm; a printed pattern's squares are 0.1 mm to 10 m"),
    (1e-9, r"the length 1e-09 is 0 mm"),
    (float("inf"), r"the length inf must be positive"),
])
def test_parse_length_refuses(text, message):
    with pytest.raises(InputError, match=message):
        parse_length(text)


def test_chessboard_points_row_major():
    pts = BoardSpec("chessboard", 9, 6, "25mm").object_points()
    assert pts.shape == (54, 2)
    assert np.allclose(pts[1], [0.025, 0]) and np.allclose(pts[9], [0, 0.025]) and np.allclose(pts[-1], [0.2, 0.125])


def test_charuco_points_match_opencv():
    """Our ids and positions must be OpenCV's CharucoBoard.getChessboardCorners, also for legacy boards."""
    cv2 = pytest.importorskip("cv2")
    for legacy in (False, True):
        spec = BoardSpec("charuco", 6, 8, "40mm", "30mm", "DICT_4X4_50", legacy)
        board = cv2.aruco.CharucoBoard((6, 8), 0.04, 0.03, cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50))
        board.setLegacyPattern(legacy)
        assert np.allclose(spec.object_points(), board.getChessboardCorners()[:, :2], atol=1e-7)


def test_acircles_points_follow_opencv_sample():
    """OpenCV's calibration.cpp: Point3f((2*j + i % 2)*squareSize, i*squareSize, 0), i rows, j columns."""
    s = 0.02
    expected = [((2 * j + i % 2) * s, i * s) for i in range(11) for j in range(4)]
    assert np.allclose(BoardSpec("acircles", 4, 11, s).object_points(), expected)


@pytest.mark.parametrize("spec", [
    BoardSpec("chessboard", 9, 6, "25mm"),
    BoardSpec("charuco", 5, 7, "30mm", "22mm", "DICT_6X6_250", True),
    BoardSpec("acircles", 4, 11, "15mm", "8mm"),
    BoardSpec("circles", 7, 5, "20mm"),
])
def test_json_round_trip(spec, tmp_path):
    assert BoardSpec.from_json(json.loads(json.dumps(spec.to_json()))) == spec
    save_board_json(spec, tmp_path / "board.json")
    assert load_board_json(tmp_path / "board.json") == spec
    assert spec.board().spec == spec.to_json()


def test_charuco_json_uses_option_names():
    data = BoardSpec("charuco", 5, 7, "30mm", "22mm").to_json()
    assert {"squares_x", "squares_y", "square", "marker", "dictionary", "legacy"} <= set(data)
    assert "cols" not in data


@pytest.mark.parametrize("kwargs, message", [
    (dict(type="hexagons", cols=3, rows=3, square=0.01), "unknown pattern"),
    (dict(type="chessboard", cols=1, rows=6, square=0.01), "cols is 1"),
    (dict(type="chessboard", cols=9.5, rows=6, square=0.01), "whole number"),
    (dict(type="charuco", cols=5, rows=7, square=0.03), "needs a marker length"),
    (dict(type="charuco", cols=5, rows=7, square=0.03, marker=0.03), "must be smaller than the square"),
    (dict(type="charuco", cols=5, rows=7, square=0.03, marker=0.02, dictionary="DICT_9X9_1"), "unknown ArUco"),
    (dict(type="charuco", cols=20, rows=20, square=0.03, marker=0.02, dictionary="DICT_4X4_50"), "needs 200 markers"),
    (dict(type="chessboard", cols=9, rows=6, square=0.02, marker=0.01), "no marker"),
    (dict(type="circles", cols=4, rows=5, square=0.02, marker=0.03), "overlap"),
])
def test_bad_specs_explain(kwargs, message):
    with pytest.raises(InputError, match=message):
        BoardSpec(**kwargs)


def test_board_json_errors(tmp_path):
    path = tmp_path / "board.json"
    path.write_text("{not json")
    with pytest.raises(InputError, match="not valid JSON"):
        load_board_json(path)
    path.write_text(json.dumps({"type": "chessboard", "cols": 9}))
    with pytest.raises(InputError, match="needs rows, square"):
        load_board_json(path)
    path.write_text(json.dumps({"type": "chessboard", "cols": 9, "rows": 6, "square": "25mm", "colour": "red"}))
    with pytest.raises(InputError, match="unknown setting"):
        load_board_json(path)
    with pytest.raises(InputError, match="cannot read the board file"):
        load_board_json(tmp_path / "missing.json")


def _parse(line):
    parser = argparse.ArgumentParser()
    add_pattern_arguments(parser)
    return parser.parse_args(line.split())


def test_options_make_specs():
    assert spec_from_args(_parse("--pattern chessboard --cols 9 --rows 6 --square 25mm")) == \
        BoardSpec("chessboard", 9, 6, 0.025)
    assert spec_from_args(_parse("--pattern charuco --squares-x 5 --squares-y 7 --square 3cm --marker 22mm "
                                 "--dictionary DICT_4X4_50 --legacy")) == \
        BoardSpec("charuco", 5, 7, 0.03, 0.022, "DICT_4X4_50", True)


@pytest.mark.parametrize("line, message", [
    ("--cols 9 --rows 6", "say which pattern"),
    ("--pattern chessboard --cols 9 --rows 6", "needs --square"),
    ("--pattern charuco --cols 5 --rows 7 --square 3cm --marker 2cm", "--cols --rows do\\(es\\) not apply"),
    ("--pattern chessboard --squares-x 5 --cols 9 --rows 6 --square 1cm", "--squares-x do\\(es\\) not apply"),
])
def test_options_errors(line, message):
    with pytest.raises(InputError, match=message):
        spec_from_args(_parse(line))


def test_board_json_cannot_be_contradicted(tmp_path):
    """A user cannot type 8 where they printed 9."""
    save_board_json(BoardSpec("chessboard", 9, 6, "25mm"), tmp_path / "board.json")
    board = str(tmp_path / "board.json")
    assert spec_from_args(_parse(f"--board {board} --cols 9 --square 2.5cm")).cols == 9
    with pytest.raises(InputError, match="--cols 8 contradicts"):
        spec_from_args(_parse(f"--board {board} --cols 8"))
    with pytest.raises(InputError, match="--pattern charuco contradicts"):
        spec_from_args(_parse(f"--board {board} --pattern charuco"))


def test_patterns_module_needs_no_opencv():
    """core/ stays free of cv2 (and bpy): the Blender panel and the lead's CLI import it anywhere."""
    import subprocess
    import sys

    code = "import sys, zhang_calib.core.patterns, zhang_calib.cli.pattern_options; " \
           "assert 'cv2' not in sys.modules and 'bpy' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True)
