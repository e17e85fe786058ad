"""The bad-input battery: every command and file reader, each case with its exact outcome.

Each case runs `python -m zhang_calib ...` in this process (cli.main, the entry point every command
shares) on files made for it in a fresh folder, and asserts:
- the exit code (2 for a problem with the input, 0 where the input is acceptable and the result is
  checked instead), and one `error: ...` line on stderr matching the case's pattern: the sentence
  names the problem;
- no Python traceback anywhere;
- no input changed (every file in the folder is hashed before and after, except the outputs);
- no partial file of ours left behind.

docs/reliability.md gives the counts; tests/test_signals.py covers Ctrl-C and kills during writes.
"""
from __future__ import annotations

import copy
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import pytest

from zhang_calib.cli import main
from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.solve.calibrate import calibrate
from zhang_calib.core.files import PARTIAL_MARK
from zhang_calib.core.io import calibration_to_json, observations_to_json
from zhang_calib.core.synthetic import random_scene

ROOT = Path(__file__).resolve().parents[1]
PHOTOS = ROOT / "tests" / "data" / "opencv-left"
BOARD = ["--pattern", "chessboard", "--cols", "9", "--rows", "6", "--square", "25mm"]


@pytest.fixture(scope="module")
def good():
    """A valid observations dict and calibration dict (a synthetic 640 x 480 camera, 6 views)."""
    K = np.array([[600.0, 0.0, 322.0], [0.0, 601.0, 238.0], [0.0, 0.0, 1.0]])
    obs, _, _ = random_scene(6, 9, 6, np.random.default_rng(2), noise_px=0.2, image_size=(640, 480), K=K,
                             full=np.array([-0.1, 0.02, 0.0, 0.0, 0.0, 0.0]))
    cal = calibrate(obs, CalibrationOptions(model="radial2"))
    return observations_to_json(obs), calibration_to_json(cal)


@dataclass
class Case:
    """One bad input: the files to make, the command line, what must happen."""

    name: str
    argv: list[str]  # "{dir}" becomes the case's folder
    message: str = ""  # a regex the stderr must match ("" only for accepted input)
    code: int = 2
    files: Callable[[Path, tuple], None] | None = None
    outputs: tuple[str, ...] = ()  # files the command may write (left out of the unchanged check)
    check: Callable[[Path], None] | None = None  # for accepted input: the result is right


def _json(name: str, make: Callable[[dict, dict], object]):
    """A files() that writes make(observations, calibration) as JSON to `name`."""
    def files(folder: Path, base: tuple):
        obs, cal = copy.deepcopy(base[0]), copy.deepcopy(base[1])
        data = make(obs, cal)
        (folder / name).write_text(data if isinstance(data, str) else json.dumps(data))
    return files


def _obs(change: Callable[[dict], object]):
    def make(obs, cal):
        result = change(obs)
        return obs if result is None else result
    return _json("obs.json", make)


def _cal(change: Callable[[dict], object], name: str = "cal.json"):
    def make(obs, cal):
        result = change(cal)
        return cal if result is None else result
    return _json(name, make)


def _both(*makers):
    def files(folder, base):
        for make in makers:
            make(folder, base)
    return files


def _set(d: dict, path: list, value):
    for key in path[:-1]:
        d = d[key]
    d[path[-1]] = value


def _setter(path, value):
    return lambda d: _set(d, path, value)


def _drop(*path):
    """Remove the key at `path` (the change returns None, so the changed dict is written)."""
    def change(d):
        for key in path[:-1]:
            d = d[key]
        del d[path[-1]]
    return change


def _bytes(name: str, data: bytes):
    def files(folder, base):
        (folder / name).write_bytes(data)
    return files


def _copy_photo(name: str, source: str = "left01.jpg"):
    def files(folder, base):
        (folder / name).write_bytes((PHOTOS / source).read_bytes())
    return files


def _good_obs(folder, base):
    _obs(lambda o: None)(folder, base)


def _good_cal(folder, base):
    _cal(lambda c: None)(folder, base)


CALIBRATE = ["calibrate", "{dir}/obs.json", "-o", "{dir}/out.json"]
STMAP = ["stmap", "{dir}/cal.json", "--direction", "undistort", "-o", "{dir}/map.exr"]
EXPORT = ["export", "{dir}/cal.json", "-o"]


def _obs_cases() -> list[Case]:
    """Observations files read by calibrate: each field, each wrong type."""
    field_cases = [
        ("views-as-dict", _setter(["views"], {"a": 1}), r"views must be a list of objects, one per view"),
        ("views-of-numbers", _setter(["views"], [1, 2]), r"views must be a list of objects"),
        ("no-views", _setter(["views"], []), r"there are no views to calibrate from"),
        ("image-size-missing", _drop("image_size"), r"image_size \[W, H\] is missing"),
        ("image-size-float", _setter(["image_size"], [640.5, 480]), r"image_size must be whole pixels"),
        ("image-size-float-whole", _setter(["image_size"], [640.0, 480.0]), r"image_size must be whole pixels"),
        ("image-size-string", _setter(["image_size"], "640x480"), r"image_size must be \[W, H\] in pixels, not '640x480'"),
        ("image-size-three", _setter(["image_size"], [640, 480, 3]), r"image_size must be \[W, H\] in pixels"),
        ("image-size-zero", _setter(["image_size"], [0, 480]), r"image_size must be positive, not 0 x 480"),
        ("image-size-negative", _setter(["image_size"], [-640, 480]), r"image_size must be positive"),
        ("image-size-huge", _setter(["image_size"], [1000000000, 480]), r"larger than any photo \(30000 px a side at most\)"),
        ("image-size-bool", _setter(["image_size"], [True, 480]), r"image_size must be whole pixels"),
        ("board-missing", _drop("board"), r"board.object_points must be a list of \[X, Y\] pairs"),
        ("board-points-strings", _setter(["board", "object_points"], [["0", "0"]] * 54), r"board.object_points must hold numbers only, not '0'"),
        ("board-points-3d", _setter(["board", "object_points"], [[0, 0, 0]] * 54), r"board.object_points must be a list of \[x, y\] pairs"),
        ("board-points-nan", lambda o: o["board"]["object_points"][3].__setitem__(0, float("nan")), r"board.object_points must hold finite numbers"),
        ("board-too-few", _setter(["board", "object_points"], [[0, 0], [1, 0], [0, 1]]), r"the board has 3 points; at least 4"),
        ("board-spec-garbage", _setter(["board", "spec"], {"type": "chessboard", "cols": "nine"}), r"board.spec: .*needs rows, square|board.spec: "),
        ("board-spec-unknown-type", _setter(["board", "spec"], {"type": "hexagons"}), r"board.spec: type must be one of chessboard"),
        ("view-points-missing", _drop("views", 0, "image_points"), r"view 'view0000' has no list of \[u, v\] image_points"),
        ("view-points-strings", lambda o: o["views"][0]["image_points"][0].__setitem__(0, "12"), r"view 'view0000' image_points must hold numbers only, not '12'"),
        ("view-points-bools", lambda o: o["views"][0]["image_points"][0].__setitem__(0, True), r"image_points must hold numbers only, not True"),
        ("view-points-null", lambda o: o["views"][0]["image_points"][0].__setitem__(1, None), r"image_points must hold numbers only, not None"),
        ("view-points-flat", lambda o: o["views"][0].__setitem__("image_points", [1, 2, 3, 4]), r"image_points must be a list of \[x, y\] pairs"),
        ("view-points-1e300", lambda o: o["views"][0]["image_points"][5].__setitem__(0, 1e300), r"point 5 at \(1e\+300, .*\) px lies outside the 640 x 480 image"),
        ("view-points-shifted", lambda o: [p.__setitem__(0, p[0] + 2000) for v in o["views"] for p in v["image_points"]] and None, r"view 'view0000': point 0 at .* px lies outside the 640 x 480 image \(54 point\(s\) do\)"),
        ("view-points-negative", lambda o: o["views"][2]["image_points"][0].__setitem__(1, -40.0), r"view 'view0002': point 0 at .* lies outside"),
        ("view-ids-float", lambda o: o["views"][0].__setitem__("point_ids", [0.9] + list(range(1, 54))), r"view 'view0000' point_ids must hold whole numbers only, not 0.9"),
        ("view-ids-strings", lambda o: o["views"][0].__setitem__("point_ids", ["0"] + list(range(1, 54))), r"point_ids must hold whole numbers only, not '0'"),
        ("view-ids-negative", lambda o: o["views"][0].__setitem__("point_ids", [-1] + list(range(1, 54))), r"view 'view0000' refers to point id -1, but the board has only 54 points"),
        ("view-ids-beyond", lambda o: o["views"][0].__setitem__("point_ids", list(range(53)) + [99]), r"refers to point id 99, but the board has only 54 points"),
        ("view-ids-twice", lambda o: o["views"][0].__setitem__("point_ids", [0] + list(range(53))), r"view 'view0000' lists the same point id twice"),
        ("view-ids-count", lambda o: o["views"][0].__setitem__("point_ids", list(range(53))), r"has 54 image points but 53 point ids"),
        ("view-ids-dict", lambda o: o["views"][0].__setitem__("point_ids", {"a": 0}), r"point_ids must be a list of whole numbers, not dict"),
        ("view-name-number", lambda o: o["views"][0].__setitem__("name", 7), r"view 0's name must be text, not 7"),
        ("view-names-twice", lambda o: o["views"][1].__setitem__("name", "view0000"), r"two views are named 'view0000'"),
        ("view-too-few", lambda o: o["views"][0].update(image_points=o["views"][0]["image_points"][:3], point_ids=[0, 1, 2]), r"view 'view0000' has 3 points; at least 4 are needed"),
        ("view-collinear-board", lambda o: o["views"][0].update(image_points=o["views"][0]["image_points"][:9], point_ids=list(range(9))), r"its 9 points lie on one line of the board"),
        ("view-identical-points", lambda o: o["views"][0].__setitem__("image_points", [[100.0, 100.0]] * 54), r"its 54 image points lie on one line \(or on one spot\)"),
        ("view-collinear-image", lambda o: o["views"][0].__setitem__("image_points", [[10.0 + i, 20.0 + 2 * i] for i in range(54)]), r"image points lie on one line"),
        ("no-point-ids-wrong-count", lambda o: o["views"][0].update(point_ids=None, image_points=o["views"][0]["image_points"][:50]), r"has 50 points and no point_ids, but the board has 54"),
        ("format-other", _setter(["format"], "zhang_calib.calibration/1"), r"is not a zhang_calib.observations/1 file \(its format is 'zhang_calib.calibration/1'\)"),
        ("format-missing", _drop("format"), r"is not a zhang_calib.observations/1 file \(its format is None\)"),
        ("top-level-list", lambda o: [o], r"is not a zhang_calib.observations/1 file \(its format is 'list'\)"),
        ("not-json", lambda o: "{not json", r"obs.json is not valid JSON \(line 1"),
        ("deeply-nested", lambda o: "[" * 100000, r"nested too deeply"),
        ("empty-file", lambda o: "", r"obs.json is not valid JSON"),
    ]
    cases = [Case(f"obs-{name}", CALIBRATE, message, files=_obs(change)) for name, change, message in field_cases]
    cases += [
        Case("obs-not-utf8", CALIBRATE, r"obs.json is not a UTF-8 text file \(byte 1 is not text\)",
             files=_bytes("obs.json", b'{\xff"format": 1}')),
        Case("obs-missing-file", CALIBRATE, r"cannot read .*obs.json: No such file or directory"),
        Case("obs-is-a-folder", ["calibrate", "{dir}/obs.json", "-o", "{dir}/out.json"], r"cannot read .*obs.json: it is a folder, not a file",
             files=lambda folder, base: (folder / "obs.json").mkdir()),
        Case("obs-a-far-outlier", CALIBRATE, r"the calibration came out meaningless .*try --robust",
             files=_obs(lambda o: o["views"][1]["image_points"].__setitem__(10, [630.0, 5.0]))),
        Case("obs-far-outlier-robust", [*CALIBRATE, "--robust", "--model", "radial2"], code=0, outputs=("out.json",),
             files=_obs(lambda o: o["views"][1]["image_points"].__setitem__(10, [630.0, 5.0])),
             check=lambda d: _assert_dropped(d / "out.json", [["view0001", 10]])),
    ]
    return cases


def _assert_dropped(path: Path, expected):
    data = json.loads(path.read_text())
    assert data["rejected"] == expected and 550 < data["K"][0][0] < 650, (data["rejected"], data["K"])


def _cal_cases() -> list[Case]:
    """Calibration files read by stmap and export."""
    field_cases = [
        ("fx-zero", _setter(["K", 0, 0], 0.0), r"the focal lengths must be positive, not fx = 0"),
        ("fx-negative", _setter(["K", 0, 0], -500.0), r"the focal lengths must be positive, not fx = -500"),
        ("fx-tiny", _setter(["K", 0, 0], 1e-9), r"fx = 1e-09, fy = 60\d.\d+ px is no lens for a 640 x 480 image"),
        ("fx-huge", _setter(["K", 1, 1], 1e12), r"is no lens for a 640 x 480 image"),
        ("K-last-row", _setter(["K", 2], [0, 0, 2]), r"K must be \[\[fx, skew, cx\], \[0, fy, cy\], \[0, 0, 1\]\]"),
        ("K-lower", _setter(["K", 1, 0], 3.0), r"K must be \[\[fx, skew, cx\]"),
        ("K-2x2", _setter(["K"], [[1, 0], [0, 1]]), r"K must be a list of rows of 3 numbers|K must be a 3x3 matrix"),
        ("K-strings", _setter(["K", 0, 0], "600"), r"K must hold numbers only, not '600'"),
        ("K-missing", _drop("K"), r"K \(3x3\) is missing"),
        ("K-nan", _setter(["K", 0, 2], float("nan")), r"K must hold finite numbers"),
        ("pp-far-outside", _setter(["K", 0, 2], 5000.0), r"the principal point \(5000, 23\d.\d+\) px lies far outside the 640 x 480 image"),
        ("model-unknown", _setter(["model"], "fisheye9"), r"unknown distortion model 'fisheye9'"),
        ("model-number", _setter(["model"], 3), r"unknown distortion model 3"),
        ("distortion-extra", lambda c: c["distortion"].update(k3=0.1), r"model 'radial2' has no coefficient\(s\) k3"),
        ("distortion-string", lambda c: c["distortion"].update(k1="big"), r"distortion k1 must hold numbers only, not 'big'"),
        ("distortion-missing", _drop("distortion", "k2"), r"distortion is missing k2 of model 'radial2'"),
        ("distortion-list", _setter(["distortion"], [0.1, 0.2]), r"distortion must be an object of name: value"),
        ("image-size-zero", _setter(["image_size"], [0, 0]), r"image_size must be positive, not 0 x 0"),
        ("image-size-float", _setter(["image_size"], [640.7, 480]), r"image_size must be whole pixels"),
        ("image-size-huge", _setter(["image_size"], [100000, 100000]), r"larger than any photo"),
        ("view-no-rvec", _drop("views", 0, "rvec"), r"view 'view0000' has no rvec \(3 numbers\)"),
        ("view-rvec-two", lambda c: c["views"][0].__setitem__("rvec", [0.1, 0.2]), r"rvec and tvec must hold 3 numbers each"),
        ("view-tvec-two", lambda c: c["views"][0].__setitem__("tvec", [0.1, 0.2]), r"rvec and tvec must hold 3 numbers each"),
        ("view-huge-rvec", lambda c: c["views"][0].__setitem__("rvec", [1e9, 0, 0]), r"has a rotation of 1e\+09 rad"),
        ("view-absurd-rvec", lambda c: c["views"][0].__setitem__("rvec", [1e200, 1e200, 0]),
         r"view 'view0000' has a rotation of 1.41e\+200 rad; a Rodrigues vector's length is an angle, at most pi$"),
        ("view-board-behind", lambda c: c["views"][0].__setitem__("tvec", [0.0, 0.0, -1.0]), r"in view 'view0000' the board is behind the camera"),
        ("view-residuals-count", lambda c: c["views"][0].__setitem__("residuals", [[0, 0]]), r"needs one residual and one inlier flag per point id"),
        ("view-inlier-numbers", lambda c: c["views"][0].__setitem__("inlier", [1] * 54), r"inlier must be a list of true/false"),
        ("views-dict", _setter(["views"], {"v": {}}), r"views must be a list of objects"),
        ("format-observations", _setter(["format"], "zhang_calib.observations/1"), r"is a 'zhang_calib.observations/1' file, not a calibration"),
        ("not-json", lambda c: "[[[", r"cal.json is not valid JSON|not an OpenCV FileStorage"),
    ]
    return [Case(f"cal-{name}-{command}", argv, message, files=_cal(change))
            for name, change, message in field_cases
            for command, argv in (("stmap", STMAP), ("export", [*EXPORT, "{dir}/out.yaml"]))]


def _cli_cases() -> list[Case]:
    lengths = [
        ("square-no-unit", ["--square", "25"], r"the length '25' has no unit: say 25mm, 2.5cm, 0.025m or 1in"),
        ("square-tiny", ["--square", "1e-12m"], r"the length '1e-12m' is 0 mm; a printed pattern's squares are 0.1 mm to 10 m"),
        ("square-huge", ["--square", "1e9m"], r"a printed pattern's squares are 0.1 mm to 10 m"),
        ("square-negative", ["--square=-25mm"], r"the length '-25mm' must be positive"),
        ("square-words", ["--square", "big"], r"cannot read the length 'big'"),
    ]
    cases = [Case(f"detect-{name}", ["detect", str(PHOTOS / "left01.jpg"), "--pattern", "chessboard", "--cols", "9",
                                     "--rows", "6", *extra, "-o", "{dir}/o.json", "--no-cache"], message)
             for name, extra, message in lengths]
    cases += [
        Case("calibrate-fix-negative-fx", [*CALIBRATE, "--fix", "fx=-500"], r"a focal length is a positive number of pixels: cannot fix fx=-500", files=_good_obs),
        Case("calibrate-fix-zero-fx", [*CALIBRATE, "--fix", "fx=0"], r"cannot fix fx=0", files=_good_obs),
        Case("calibrate-fix-twice", [*CALIBRATE, "--fix", "k1=0", "--fix", "k1=0.5"], r"k1 is fixed twice \(k1=0 and k1=0.5\); give it once", files=_good_obs),
        Case("calibrate-fix-no-value", [*CALIBRATE, "--fix", "k1"], r"fix parameters as NAME=VALUE, e.g. k3=0; got 'k1'", files=_good_obs),
        Case("calibrate-fix-unknown", [*CALIBRATE, "--model", "radial2", "--fix", "k3=0"], r"cannot fix k3: model 'radial2' has", files=_good_obs),
        Case("calibrate-fix-nan", [*CALIBRATE, "--fix", "k1=nan"], r"the value fixed for k1 must be a finite number, not nan", files=_good_obs),
        Case("calibrate-fix-skew-free", [*CALIBRATE, "--free-skew", "--fix", "skew=0"], r"the skew cannot be both free", files=_good_obs),
        Case("calibrate-fix-aspect-and-fx", [*CALIBRATE, "--fix-aspect", "--fix", "fx=600"], r"with a fixed aspect \(fx = fy\), fix neither", files=_good_obs),
        Case("calibrate-fix-pp-and-cx", [*CALIBRATE, "--fix-principal-point", "--fix", "cx=300"], r"--fix-principal-point holds cx, cy", files=_good_obs),
        Case("calibrate-outlier-sigma-low", [*CALIBRATE, "--outlier-sigma", "0.5"], r"outlier rejection needs a threshold above 1 sigma", files=_good_obs),
        Case("calibrate-model-unknown", [*CALIBRATE, "--model", "fisheye9"], r"argument --model: invalid choice: 'fisheye9'", files=_good_obs),
        Case("calibrate-robust-unknown", [*CALIBRATE, "--robust", "tukey"], r"argument --robust: invalid choice: 'tukey'", files=_good_obs),
        Case("calibrate-option-ambiguous", ["calibrate", "{dir}/obs.json", "--out", "{dir}/out.json"], r"ambiguous option: --out could match --output, --outlier-sigma \(`python -m zhang_calib calibrate --help` lists the options\)", files=_good_obs),
        Case("calibrate-square-with-obs", [*CALIBRATE, "--square", "50mm"], r"--square only applies to detecting photos; .*obs.json holds detections already", files=_good_obs),
        Case("calibrate-pattern-with-obs", [*CALIBRATE, "--pattern", "chessboard"], r"--pattern only applies to detecting photos", files=_good_obs),
        Case("calibrate-two-obs", ["calibrate", "{dir}/obs.json", "{dir}/obs2.json", "-o", "{dir}/out.json"], r"give one observations file alone \(or photos\): got 2 inputs",
             files=_both(_good_obs, _json("obs2.json", lambda o, c: o))),
        Case("calibrate-obs-among-photos", ["calibrate", str(PHOTOS / "left01.jpg"), "{dir}/obs.json", *BOARD, "-o", "{dir}/out.json"],
             r"give one observations file alone", files=_good_obs),
        Case("calibrate-output-is-input", ["calibrate", "{dir}/obs.json", "-o", "{dir}/obs.json"], r"the calibration .*obs.json is also an input; refusing to overwrite it", files=_good_obs),
        Case("calibrate-output-is-photo", ["calibrate", "{dir}/obs.json", "-o", "{dir}/a.jpg"], r"a.jpg holds a JPEG photo; refusing to replace it with a zhang_calib.calibration/1 file",
             files=_both(_good_obs, _copy_photo("a.jpg"))),
        Case("calibrate-output-is-observations", ["calibrate", "{dir}/obs.json", "-o", "{dir}/other.json"], r"other.json holds a zhang_calib.observations/1 file; refusing to replace it",
             files=_both(_good_obs, _json("other.json", lambda o, c: o))),
        Case("calibrate-outputs-same", ["calibrate", str(PHOTOS), *BOARD, "-o", "{dir}/s.json", "--observations-out", "{dir}/s.json"], r"is also another output of this command"),
        Case("calibrate-observations-out-is-input", ["calibrate", str(PHOTOS / "left01.jpg"), *BOARD, "-o", "{dir}/r.json", "--observations-out", str(PHOTOS / "left01.jpg")],
             r"--observations-out .*left01.jpg is also an input"),
        Case("calibrate-output-folder-missing", ["calibrate", "{dir}/obs.json", "-o", "{dir}/nope/out.json"], r"the folder .*nope does not exist; create it first", files=_good_obs),
        Case("calibrate-output-is-folder", ["calibrate", "{dir}/obs.json", "-o", "{dir}"], r"is a folder; give a file name", files=_good_obs),
        Case("calibrate-no-photos", ["calibrate", "{dir}/empty", *BOARD, "-o", "{dir}/out.json"], r"no photos in .*empty \(looked for \.jpg",
             files=lambda folder, base: (folder / "empty").mkdir()),
        Case("calibrate-no-pattern", ["calibrate", str(PHOTOS), "-o", "{dir}/out.json"], r"say which pattern: --pattern chessboard\|charuco\|circles\|acircles, or --board board.json"),
        Case("calibrate-wrong-counts", ["calibrate", str(PHOTOS / "left01.jpg"), "--pattern", "chessboard", "--cols", "7", "--rows", "6", "--square", "25mm",
                                        "-o", "{dir}/out.json", "--no-cache"], r"was found in none of the 1 readable photo"),
        Case("detect-workers-zero", ["detect", str(PHOTOS / "left01.jpg"), *BOARD, "-o", "{dir}/o.json", "--workers", "0", "--no-cache"],
             r"workers must be a whole number of processes, 1 or more, not 0"),
        Case("detect-workers-negative", ["detect", str(PHOTOS / "left01.jpg"), *BOARD, "-o", "{dir}/o.json", "--workers", "-3", "--no-cache"],
             r"workers must be a whole number of processes, 1 or more, not -3"),
        Case("detect-output-is-photo", ["detect", "{dir}/a.jpg", str(PHOTOS / "left02.jpg"), *BOARD, "-o", "{dir}/a.jpg"], r"a.jpg is also an input; refusing to overwrite it",
             files=_copy_photo("a.jpg")),
        Case("detect-json-among-photos", ["detect", str(PHOTOS / "left01.jpg"), "{dir}/obs.json", *BOARD, "-o", "{dir}/o.json"],
             r"obs.json is a JSON file \(observations or a calibration: give it alone, without photos\), not a photo", files=_good_obs),
        Case("detect-missing-photo", ["detect", "{dir}/nope.jpg", *BOARD, "-o", "{dir}/o.json"], r"nope.jpg does not exist"),
        Case("detect-corrupt-only", ["detect", "{dir}/bad.jpg", *BOARD, "-o", "{dir}/o.json", "--no-cache"], r"none of the 1 file\(s\) is an image we can read",
             files=_bytes("bad.jpg", b"\xff\xd8\xff\xe0 not really")),
        Case("detect-board-and-contradiction", ["detect", str(PHOTOS / "left01.jpg"), "--board", "{dir}/board.json", "--rows", "5", "-o", "{dir}/o.json"],
             r"--rows 5 contradicts .*board.json, which says 6",
             files=_json("board.json", lambda o, c: {"format": "zhang_calib.board/1", "type": "chessboard", "cols": 9, "rows": 6, "square": 0.025})),
        Case("detect-board-garbage", ["detect", str(PHOTOS / "left01.jpg"), "--board", "{dir}/board.json", "-o", "{dir}/o.json"],
             r"board.json: unknown setting\(s\) colour for a chessboard board",
             files=_json("board.json", lambda o, c: {"type": "chessboard", "cols": 9, "rows": 6, "square": 0.025, "colour": "red"})),
        Case("detect-charuco-no-marker", ["detect", str(PHOTOS / "left01.jpg"), "--pattern", "charuco", "--squares-x", "5", "--squares-y", "7",
                                          "--square", "30mm", "-o", "{dir}/o.json"], r"a charuco pattern needs --marker"),
        Case("detect-cols-with-charuco", ["detect", str(PHOTOS / "left01.jpg"), "--pattern", "charuco", "--cols", "5", "--rows", "7",
                                          "--square", "30mm", "--marker", "20mm", "-o", "{dir}/o.json"], r"--cols --rows do\(es\) not apply to a charuco pattern"),
        Case("calibrate-trust-zero", [*CALIBRATE, "--trust-px", "0"], r"the trust threshold must be a positive number of pixels, not 0.0", files=_good_obs),
        Case("stmap-trust-negative", [*STMAP, "--trust-px", "-1"], r"--trust-px must be a positive number of pixels, not -1", files=_good_cal),
        Case("stmap-size-limit", [*STMAP, "--overscan", "1e6"], r"this map would be .* px .* over the limit of 100 megapixels", files=_good_cal),
        Case("stmap-overscan-below-one", [*STMAP, "--overscan", "0.5"], r"overscan must be at least 1 \(1 = none\), not 0.5", files=_good_cal),
        Case("stmap-overscan-words", [*STMAP, "--overscan", "lots"], r"overscan must be 'auto' or a number such as 1.1, not 'lots'", files=_good_cal),
        Case("stmap-max-megapixels-zero", [*STMAP, "--max-megapixels", "0"], r"the map size limit must be a positive number of megapixels", files=_good_cal),
        Case("stmap-missing-folder", ["stmap", "{dir}/cal.json", "--direction", "undistort", "-o", "{dir}/nope/m.exr"], r"cannot write the ST map .*nope/m.exr: the folder .*nope does not exist", files=_good_cal),
        Case("stmap-not-exr", ["stmap", "{dir}/cal.json", "--direction", "undistort", "-o", "{dir}/m.png"], r"an ST map is written as OpenEXR; give a file name ending in .exr", files=_good_cal),
        Case("stmap-output-is-input", ["stmap", "{dir}/cal.json", "--direction", "undistort", "-o", "{dir}/cal.json"], r"is also an input; refusing to overwrite it", files=_good_cal),
        Case("stmap-observations-given", ["stmap", "{dir}/obs.json", "--direction", "undistort", "-o", "{dir}/m.exr"], r"obs.json is a 'zhang_calib.observations/1' file, not a calibration", files=_good_obs),
        Case("stmap-blender-result", ["stmap", "{dir}/r.json", "--direction", "undistort", "-o", "{dir}/m.exr"], code=0, outputs=("m.exr",),
             files=_cal(lambda c: {"format": "zhang_calib.blender_result/1", "calibration": c, "photos": {}}, "r.json"),
             check=lambda d: (d / "m.exr").stat().st_size > 1000),
        Case("export-output-is-input", ["export", "{dir}/cal.json", "--format", "text", "-o", "{dir}/cal.json"], r"the export .*cal.json is also an input", files=_good_cal),
        Case("export-over-a-photo", ["export", "{dir}/cal.json", "--format", "text", "-o", "{dir}/a.txt"], r"a.txt holds a JPEG photo; refusing to replace it with a calibration summary",
             files=_both(_good_cal, _copy_photo("a.txt"))),
        Case("export-unknown-suffix", ["export", "{dir}/cal.json", "-o", "{dir}/out.abc"], r"cannot tell the format from .abc; give --format", files=_good_cal),
        Case("export-sensor-zero", ["export", "{dir}/cal.json", "--sensor-mm", "0", "-o", "{dir}/o.nk"], r"--sensor-mm must lie between 1 and 1000 mm, not 0", files=_good_cal),
        Case("export-sensor-inf", ["export", "{dir}/cal.json", "--sensor-mm", "inf", "-o", "{dir}/o.nk"], r"--sensor-mm must lie between 1 and 1000 mm, not inf", files=_good_cal),
        Case("build-scene-sensor-tiny", ["build-scene", "{dir}/cal.json", "--sensor-width", "0.5", "-o", "{dir}/s.blend"], r"--sensor-width must lie between 1 and 1000 mm, not 0.5", files=_good_cal),
        Case("blend-sensor-nan", ["blend", str(PHOTOS), *BOARD, "--sensor-width", "nan", "-o", "{dir}/s.blend"], r"--sensor-width must lie between 1 and 1000 mm, not nan"),
        Case("export-nothing", ["export", "{dir}/cal.json"], r"give -o OUTPUT to export, or --fidelity", files=_good_cal),
        Case("export-yaml-camera-given", ["export", "{dir}/camera.yaml", "-o", "{dir}/out.json"], code=0, outputs=("out.json",),
             files=lambda folder, base: main(["export", str(_write_cal(folder, base)), "-o", str(folder / "camera.yaml")]),
             check=lambda d: json.loads((d / "out.json").read_text())["format"] == "zhang_calib.calibration/1"),
        Case("export-blender-result", ["export", "{dir}/r.json", "-o", "{dir}/out.yaml"], code=0, outputs=("out.yaml",),
             files=_cal(lambda c: {"format": "zhang_calib.blender_result/1", "calibration": c, "photos": {}}, "r.json"),
             check=lambda d: "camera_matrix" in (d / "out.yaml").read_text()),
        Case("pattern-exists", ["pattern", "chessboard", "--cols", "9", "--rows", "6", "--square", "25mm", "-o", "{dir}/b.svg"],
             r"b.svg holds an SVG image and zhang_calib did not write it; pass --force to replace it, or choose another name$",
             files=_bytes("b.svg", b"<svg/>")),
        Case("pattern-too-large", ["pattern", "chessboard", "--cols", "9", "--rows", "6", "--square", "40mm", "-o", "{dir}/b.svg"],
             r"the largest square that fits is 26.0 mm"),
        Case("pattern-bad-suffix", ["pattern", "chessboard", "--cols", "9", "--rows", "6", "--square", "25mm", "-o", "{dir}/b.gif"],
             r"the extension must be one of .svg, .png, .pdf"),
        Case("pattern-bad-dpi", ["pattern", "chessboard", "--cols", "9", "--rows", "6", "--square", "25mm", "--dpi", "5", "-o", "{dir}/b.png"],
             r"--dpi 5 is out of range"),
        Case("pattern-no-unit", ["pattern", "chessboard", "--cols", "9", "--rows", "6", "--square", "25", "-o", "{dir}/b.svg"],
             r"the length '25' has no unit"),
        Case("pattern-square-board", ["pattern", "chessboard", "--cols", "1", "--rows", "6", "--square", "25mm", "-o", "{dir}/b.svg"],
             r"cols is 1; a chessboard needs at least 2"),
        Case("no-command", [], r"the following arguments are required: COMMAND"),
        Case("unknown-command", ["frobnicate"], r"invalid choice: 'frobnicate'"),
    ]
    return cases


def _write_cal(folder: Path, base: tuple) -> Path:
    path = folder / "src.json"
    path.write_text(json.dumps(base[1]))
    return path


#: Files of other programs, as found where an output is to go.
NOTES = b"my notes, not a calibration\n"
FOREIGN_YAML = b"%YAML:1.0\n---\ncamera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 1., 0., 0., 0., 1., 0., 0., 0., 1. ]\n"
FOREIGN_NUKE = b"#! /usr/local/Nuke14.0v5/libnuke-14.0.5.so -nx\nversion 14.0 v5\nRoot {\n inputs 0\n}\n"
FOREIGN_TDE = b"my 50mm\n5 3.6 2.4 1 0 0\n0\n3DE4 Radial - Standard, Degree 4\nDistortion - Degree 2\n0.01\n"
FOREIGN_EXR = b"v/1\x01\x02\x00\x00\x00channels\x00chlist\x00" + bytes(64)
FOREIGN_CHAN = b"1 0 0 5 0 0 0\n2 0.1 0 5 0 1 0\n"
FOREIGN_COLMAP = b"# Camera list with one line of data per camera:\n#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n1 PINHOLE 640 480 500 500 320 240\n"
FOREIGN_PAGE = b"<!doctype html><html><body>my page</body></html>\n"
FOREIGN_BLEND = b"BLENDER-v500REND" + bytes(64)
NOT_OURS = "and zhang_calib did not write it; pass --force to replace it, or choose another name$"
UNMARKED = "and such files carry no mark of who wrote them; pass --force to replace it, or choose another name$"


def _at(name: str, data: bytes, then=None):
    """A files() that puts `data` at `name` (folders made), after `then`'s files."""
    def files(folder, base):
        if then:
            then(folder, base)
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / name).write_bytes(data)
    return files


def _run_first(*argv):
    """A files() that writes the good calibration and runs a command once (its outputs are then ours)."""
    def files(folder, base):
        _good_cal(folder, base)
        assert main([a.replace("{dir}", str(folder)) for a in argv]) == 0
    return files


def _output_cases() -> list[Case]:
    """An existing output that is not a file zhang_calib wrote is never replaced without --force, in any
    command or format; ours is; two outputs that are one file (through a symlink too) are refused."""
    blend = ["blend", str(PHOTOS), *BOARD]
    cases = [
        Case("calibrate-over-notes", ["calibrate", "{dir}/obs.json", "-o", "{dir}/notes.txt"],
             r"notes.txt exists and is not a file zhang_calib wrote; pass --force to replace it with a "
             r"zhang_calib.calibration/1 file, or choose another name$", files=_at("notes.txt", NOTES, _good_obs)),
        Case("calibrate-over-json-without-format", ["calibrate", "{dir}/obs.json", "-o", "{dir}/mine.json"],
             r"mine.json exists and is not a file zhang_calib wrote; pass --force", files=_at("mine.json", b'{"mine": 1}', _good_obs)),
        Case("calibrate-over-notes-forced", ["calibrate", "{dir}/obs.json", "-o", "{dir}/notes.txt", "--force", "--model", "radial2"],
             code=0, outputs=("notes.txt",), files=_at("notes.txt", NOTES, _good_obs),
             check=lambda d: json.loads((d / "notes.txt").read_text())["format"] == "zhang_calib.calibration/1"),
        Case("calibrate-over-its-own-result", ["calibrate", "{dir}/obs.json", "-o", "{dir}/cal.json", "--model", "radial2"],
             code=0, outputs=("cal.json",), files=_both(_good_obs, _good_cal),
             check=lambda d: json.loads((d / "cal.json").read_text())["model"] == "radial2"),
        Case("calibrate-force-never-replaces-an-input", ["calibrate", "{dir}/obs.json", "-o", "{dir}/obs.json", "--force"],
             r"the calibration .*obs.json is also an input; refusing to overwrite it: choose another name$", files=_good_obs),
        Case("calibrate-rig-over-notes", ["calibrate-rig", "{dir}/obs.json", "{dir}/obs.json", "-o", "{dir}/notes.txt"],
             r"notes.txt exists and is not a file zhang_calib wrote; pass --force to replace it with a "
             r"zhang_calib.rig/1 file, or choose another name$", files=_at("notes.txt", NOTES, _good_obs)),
        Case("library-at-over-notes", ["library", "at", "{dir}/lens.json", "--focal", "24mm", "-o", "{dir}/notes.txt"],
             r"notes.txt exists and is not a file zhang_calib wrote; pass --force to replace it with a "
             r"zhang_calib.calibration/1 file, or choose another name$", files=_at("notes.txt", NOTES)),
        Case("detect-over-notes", ["detect", str(PHOTOS / "left01.jpg"), *BOARD, "-o", "{dir}/notes.txt"],
             r"notes.txt exists and is not a file zhang_calib wrote; pass --force to replace it with a "
             r"zhang_calib.observations/1 file, or choose another name$", files=_at("notes.txt", NOTES)),
        Case("export-over-foreign-opencv", [*EXPORT, "{dir}/camera.yaml"],
             r"camera.yaml holds an OpenCV calibration file " + NOT_OURS, files=_at("camera.yaml", FOREIGN_YAML, _good_cal)),
        Case("export-over-foreign-nuke", [*EXPORT, "{dir}/comp.nk"],
             r"comp.nk holds a Nuke script " + NOT_OURS, files=_at("comp.nk", FOREIGN_NUKE, _good_cal)),
        Case("export-nuke-over-foreign-map", [*EXPORT, "{dir}/lens.nk"],
             r"lens_undistort.exr holds an OpenEXR image " + UNMARKED, files=_at("lens_undistort.exr", FOREIGN_EXR, _good_cal)),
        Case("export-nuke-again", [*EXPORT, "{dir}/lens.nk"], code=0,
             outputs=("lens.nk", "lens_undistort.exr", "lens_redistort.exr"), files=_run_first(*EXPORT, "{dir}/lens.nk"),
             check=lambda d: (d / "lens.nk").read_text().startswith("#! nuke script written by zhang_calib")),
        Case("export-over-chan", [*EXPORT, "{dir}/cam.chan"], r"cam.chan holds a Nuke .chan file " + UNMARKED,
             files=_at("cam.chan", FOREIGN_CHAN, _good_cal)),
        Case("export-over-foreign-3de", [*EXPORT, "{dir}/lens.txt", "--format", "3de-radial4"],
             r"lens.txt holds a 3DEqualizer lens file " + NOT_OURS, files=_at("lens.txt", FOREIGN_TDE, _good_cal)),
        Case("export-3de-again", [*EXPORT, "{dir}/lens.txt", "--format", "3de-radial4"], code=0, outputs=("lens.txt",),
             files=_run_first(*EXPORT, "{dir}/lens.txt", "--format", "3de-radial4")),
        Case("export-summary-over-notes", [*EXPORT, "{dir}/notes.txt", "--format", "text"],
             r"notes.txt exists and is not a file zhang_calib wrote; pass --force to replace it with a calibration summary",
             files=_at("notes.txt", NOTES, _good_cal)),
        Case("export-opencv-json-over-ours", [*EXPORT, "{dir}/cv.json", "--format", "opencv-json"], code=0, outputs=("cv.json",),
             files=_run_first(*EXPORT, "{dir}/cv.json", "--format", "opencv-json")),
        Case("export-colmap-over-colmaps-own", [*EXPORT, "{dir}/sparse", "--format", "colmap"],
             r"sparse/cameras.txt holds a COLMAP text model file " + NOT_OURS, files=_at("sparse/cameras.txt", FOREIGN_COLMAP, _good_cal)),
        Case("export-colmap-again", [*EXPORT, "{dir}/sparse", "--format", "colmap"], code=0,
             outputs=("cameras.txt", "images.txt", "points3D.txt"), files=_run_first(*EXPORT, "{dir}/sparse", "--format", "colmap")),
        Case("export-colmap-beside-other-files", [*EXPORT, "{dir}/sparse", "--format", "colmap"], code=0,
             outputs=("cameras.txt", "images.txt", "points3D.txt"), files=_at("sparse/notes.txt", NOTES, _good_cal)),
        Case("stmap-over-foreign-exr", STMAP, r"map.exr holds an OpenEXR image " + UNMARKED, files=_at("map.exr", FOREIGN_EXR, _good_cal)),
        Case("stmap-over-notes", [*STMAP[:-1], "{dir}/notes.exr"], r"notes.exr exists and is not a file zhang_calib wrote; "
             r"pass --force to replace it with an OpenEXR image, or choose another name$", files=_at("notes.exr", NOTES, _good_cal)),
        Case("stmap-over-foreign-exr-forced", [*STMAP, "--force"], code=0, outputs=("map.exr",),
             files=_at("map.exr", FOREIGN_EXR, _good_cal), check=lambda d: (d / "map.exr").stat().st_size > 1000),
        Case("report-over-foreign-page", ["report", "{dir}/cal.json", "-o", "{dir}/rep"],
             r"rep/index.html holds a web page " + NOT_OURS, files=_at("rep/index.html", FOREIGN_PAGE, _good_cal)),
        Case("report-over-foreign-figure", ["report", "{dir}/cal.json", "-o", "{dir}/rep"],
             r"rep/coverage.png holds a PNG image " + NOT_OURS, files=_at("rep/coverage.png", b"\x89PNG\r\n\x1a\n" + bytes(64), _good_cal)),
        Case("report-into-a-folder-of-photos", ["report", "{dir}/cal.json", "-o", "{dir}/rep"], code=0,
             outputs=("index.html",) + REPORT_FIGURES, files=_copy_photo_to("rep/left01.jpg", _good_cal),
             check=lambda d: (d / "rep" / "left01.jpg").read_bytes() == (PHOTOS / "left01.jpg").read_bytes()),
        Case("build-scene-over-foreign-blend", ["build-scene", "{dir}/cal.json", "-o", "{dir}/shot.blend"],
             r"shot.blend holds a .blend file " + NOT_OURS, files=_at("shot.blend", FOREIGN_BLEND, _good_cal)),
        Case("blend-over-notes", [*blend, "-o", "{dir}/shot.blend"], r"shot.blend exists and is not a file zhang_calib wrote; "
             r"pass --force to replace it with a .blend file, or choose another name$", files=_at("shot.blend", NOTES)),
        Case("blend-json-over-notes", [*blend, "-o", "{dir}/shot.blend", "--json", "{dir}/notes.txt"],
             r"notes.txt exists and is not a file zhang_calib wrote; pass --force to replace it with a "
             r"zhang_calib.calibration/1 file", files=_at("notes.txt", NOTES)),
        Case("pattern-over-foreign-board-json", ["pattern", "chessboard", "--cols", "9", "--rows", "6", "--square", "25mm", "-o", "{dir}/b.svg"],
             r"b.json exists and is not a file zhang_calib wrote; pass --force to replace it with a zhang_calib.board/1 file",
             files=_at("b.json", b'{"mine": true}')),
        # --overscan auto keeps the whole plate; a lens that folds inside the frame has no such overscan.
        Case("stmap-auto-on-a-folding-lens", [*STMAP, "--overscan", "auto"],
             r"--overscan auto: no overscan keeps this plate whole, because the lens \(k1 = -5, k2 = [0-9.e-]+\) folds "
             r"back 1\d\d px from the principal point, so 100% of the frame's edge has no undistorted place; check the "
             r"coefficients, or give a factor \(--overscan 1\) for a map of the part inside the fold$",
             files=_cal(lambda c: c["distortion"].update(k1=-5.0))),
        Case("stmap-fixed-on-a-folding-lens", [*STMAP, "--overscan", "1"], code=0, outputs=("map.exr",),
             files=_cal(lambda c: c["distortion"].update(k1=-5.0)), check=lambda d: (d / "map.exr").stat().st_size > 1000),
        # A parent folder of photo folders: the sub-folders are named.
        Case("calibrate-parent-of-photo-folders", ["calibrate", "{dir}/shots", *BOARD, "-o", "{dir}/out.json"],
             r"no photos in .*/shots \(looked for .jpg, .jpeg, .jpe, .png, .tif ...\); folders inside are not searched: "
             r"give them instead, e.g. .*/shots/day1 .*/shots/day2$",
             files=lambda folder, base: (_copy_photo_to("shots/day1/left01.jpg")(folder, base),
                                         (folder / "shots" / "day2").mkdir())),
        # Two outputs of one command that are one file, however named: refused before any work.
        Case("blend-json-is-the-blend", [*blend, "-o", "{dir}/s.blend", "--json", "{dir}/s.blend"],
             r"--json .*/s.blend is also another output of this command \(the .blend .*/s.blend\); give each its own name$"),
        Case("blend-json-links-to-the-blend", [*blend, "-o", "{dir}/s.blend", "--json", "{dir}/link.json"],
             r"--json .*/link.json is also another output of this command \(the .blend .*/s.blend\); give each its own name$",
             files=lambda folder, base: (folder / "link.json").symlink_to(folder / "s.blend")),
        Case("calibrate-outputs-one-through-a-folder-link", ["calibrate", str(PHOTOS), *BOARD, "-o", "{dir}/a/r.json",
                                                             "--observations-out", "{dir}/b/r.json"],
             r"--observations-out .*/b/r.json is also another output of this command \(the calibration .*/a/r.json\)",
             files=lambda folder, base: ((folder / "a").mkdir(), (folder / "b").symlink_to(folder / "a"))),
    ]
    return cases


REPORT_FIGURES = ("coverage.png", "uncertainty.png", "rms.png", "residuals.png")


def _copy_photo_to(name: str, then=None):
    return _at(name, (PHOTOS / "left01.jpg").read_bytes(), then)


CASES = _obs_cases() + _cal_cases() + _cli_cases() + _output_cases()


def test_the_battery_is_large_enough():
    assert len(CASES) >= 150, len(CASES)
    assert len({c.name for c in CASES}) == len(CASES)


def _snapshot(folder: Path, skip: set[str]) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file() and p.name not in skip}


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_bad_input(case, good, tmp_path, capsys):
    if case.files:
        case.files(tmp_path, good)
        capsys.readouterr()
    photos_before = _snapshot(PHOTOS, set())
    before = _snapshot(tmp_path, set(case.outputs))
    argv = [a.replace("{dir}", str(tmp_path)) for a in case.argv]
    code = main(argv)
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err, err
    assert code == case.code, (code, out[-2000:], err[-2000:])
    if case.code:
        errors = [line for line in err.splitlines() if line.startswith("error:") or ": error: " in line]
        assert errors, err
        import re
        assert re.search(case.message, errors[-1]), (case.message, errors[-1])
    if case.check:
        assert case.check(tmp_path) is not False
    after = _snapshot(tmp_path, set(case.outputs))
    for name, digest in before.items():
        assert after.get(name) == digest, f"{name} changed"
    if case.code:  # a refusal writes nothing at all
        assert set(after) == set(before), sorted(set(after) - set(before))
    assert not [p for p in tmp_path.rglob("*") if PARTIAL_MARK in p.name]
    assert _snapshot(PHOTOS, set()) == photos_before


# ---- start-up: --help and a refused argument load nothing heavy ------------------------------------

def _imported(*argv: str) -> tuple[int, set[str]]:
    """(exit code, top-level names of every module imported) of `python -m zhang_calib ARGV`."""
    import os
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-X", "importtime", "-m", "zhang_calib", *argv], cwd=ROOT,
                          capture_output=True, text=True, env=dict(os.environ, PYTHONPATH=str(ROOT)))
    names = {line.rsplit("|", 1)[1].strip().split(".")[0] for line in done.stderr.splitlines()
             if line.startswith("import time:") and "|" in line}
    return done.returncode, names


def test_the_overview_imports_no_numpy_scipy_or_opencv():
    code, names = _imported("--help")
    assert code == 0 and "zhang_calib" in names
    assert not names & {"numpy", "scipy", "cv2", "bpy"}, sorted(names & {"numpy", "scipy", "cv2", "bpy"})


@pytest.mark.parametrize("command", sorted(__import__("zhang_calib.cli", fromlist=["COMMANDS"]).COMMANDS))
def test_a_commands_help_and_refusal_import_no_scipy_or_opencv(command):
    """Each command's parser is built from light modules (cli/__init__.py): its --help, and a refusal of
    an unknown option, load neither scipy, OpenCV nor Blender."""
    for argv, expected in (([command, "--help"], 0), ([command, "--no-such-option"], 2)):
        code, names = _imported(*argv)
        assert code == expected, (argv, code)
        assert not names & {"scipy", "cv2", "bpy"}, (argv, sorted(names & {"scipy", "cv2", "bpy"}))


def test_a_length_without_a_unit_is_refused_before_opencv_loads(tmp_path):
    code, names = _imported("detect", str(PHOTOS / "left01.jpg"), "--pattern", "chessboard", "--cols", "9",
                            "--rows", "6", "--square", "25", "-o", str(tmp_path / "o.json"))
    assert code == 2 and not names & {"scipy", "cv2"}, sorted(names & {"scipy", "cv2"})
    assert list(tmp_path.iterdir()) == []


# ---- the words: what --help and the docs say is what the program does -----------------------------

def test_lengths_need_a_unit_in_the_help_the_docs_and_the_program(tmp_path, capsys):
    import re

    from zhang_calib.cli import build_parser

    commands = build_parser()._subparsers._group_actions[0].choices
    for name in ("detect", "calibrate", "blend", "pattern"):
        text = " ".join(commands[name].format_help().split())
        assert "--square LENGTH" in text and "with its unit: 25mm, 2.5cm, 0.025m or 1in" in text, name
        assert not re.search(r"\b0\.025(?![0-9m])", text), name  # no bare number offered as a length
    bare = re.compile(r"--(square|marker)[ =]`?\d+(\.\d+)?(?![\d.]*(mm|cm|m|in)\b)|`0\.025` \(metres\)")
    for doc in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        for number, line in enumerate(doc.read_text().splitlines(), 1):
            if bare.search(line) and not any(word in line for word in ("refused", "without a unit", "no unit")):
                raise AssertionError(f"{doc.name}:{number} offers a length without a unit: {line}")
    code = main(["detect", str(PHOTOS / "left01.jpg"), "--pattern", "chessboard", "--cols", "9", "--rows", "6",
                 "--square", "0.025", "-o", str(tmp_path / "o.json")])
    assert code == 2 and capsys.readouterr().err.strip() == \
        "error: the length '0.025' has no unit: say 25mm, 2.5cm, 0.025m or 1in"
    assert list(tmp_path.iterdir()) == []


def _bpy_or_skip():
    return pytest.importorskip("bpy", reason="builds a .blend with the bpy module: the .venv stage of "
                                             "scripts/run-tests has it, the Python 3.13 stage does not")


def test_build_scene_refuses_photos_of_another_size_by_name(good, tmp_path, capsys):
    _bpy_or_skip()
    import cv2

    (tmp_path / "result.json").write_text(json.dumps(good[1]))
    photos = tmp_path / "big"
    photos.mkdir()
    for view in good[1]["views"]:  # the views' photos, at 800 x 600 for a 640 x 480 calibration
        (photos / view["name"]).write_bytes(cv2.imencode(".png", np.full((600, 800, 3), 128, np.uint8))[1].tobytes())
    before = _snapshot(tmp_path, set())
    code = main(["build-scene", str(tmp_path / "result.json"), "--photos", str(photos), "-o", str(tmp_path / "s.blend")])
    err = capsys.readouterr().err
    assert code == 2 and err.strip().splitlines()[-1] == (
        f"error: the photo {photos}/view0000 is 800 x 600 px (and 5 more photos are not 640 x 480), but the "
        "calibration is 640 x 480 px: give the photos it was calibrated from, as they came from the camera "
        "(not resized or cropped)"), err
    assert _snapshot(tmp_path, set()) == before


def test_build_scenes_collection_is_named_as_its_help_says(good, tmp_path, capsys):
    _bpy_or_skip()
    from zhang_calib.cli import build_parser

    help_text = " ".join(build_parser()._subparsers._group_actions[0].choices["build-scene"].format_help().split())
    assert "default: the result file's name without .json (result.json: result; with --camera C: result.C)" in help_text
    (tmp_path / "result.json").write_text(json.dumps(good[1]))
    assert main(["build-scene", str(tmp_path / "result.json"), "-o", str(tmp_path / "s.blend")]) == 0
    assert "built collection 'result':" in capsys.readouterr().out
    # The .blend is ours now: the next build replaces it without --force, keeping the old as .blend1.
    assert main(["build-scene", str(tmp_path / "result.json"), "-o", str(tmp_path / "s.blend")]) == 0
    assert (tmp_path / "s.blend1").is_file()


def test_an_argument_argparse_refuses_is_one_line_not_the_usage(capsys):
    """argparse prints its whole usage text before the error; ours is the one line naming the problem."""
    assert main(["calibrate", "photos/", "--out", "x.json"]) == 2
    assert capsys.readouterr().err.splitlines() == [
        "python -m zhang_calib calibrate: error: ambiguous option: --out could match --output, --outlier-sigma "
        "(`python -m zhang_calib calibrate --help` lists the options)"]
