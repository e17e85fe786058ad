"""A real Blender binary: the installed zip, the batch script, `--command zhang_calib`, the UI.

With .ci/run this is Debian trixie's Blender 4.3.2 on Python 3.13 and numpy 2.2, with no system scipy
or OpenCV: whatever the add-on imports must come from the wheels inside the zip.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from extension_zip import REPO, SAMPLE_PHOTOS
from opencv_reference import assert_close_to_opencv

CHECK_SCRIPT = REPO / "tests/install/in_blender_check.py"
UI_DRIVER = Path(__file__).with_name("ui_driver.py")
TOP_BAR_PROBE = Path(__file__).with_name("top_bar_probe.py")
BOARD_ARGS = ["--pattern", "chessboard", "--cols", "9", "--rows", "6", "--square", "25mm"]
DOCS_IMG = REPO / "docs/img"
CLIP = REPO / "tests" / "data" / "video" / "board-6s.mp4"
#: How long one UI session may take before it counts as hung: a bound, never a wait (a session takes one to
#: three minutes; a CI machine busy with other work has taken over five). ZHANG_CALIB_UI_TIMEOUT overrides it.
UI_TIMEOUT_S = float(os.environ.get("ZHANG_CALIB_UI_TIMEOUT", "1200"))


# Never --factory-startup where the add-on is needed: it ignores the user preferences that enable it.


def check_result(proc) -> dict:
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("ZHANG_CALIB_RESULT ")]
    assert lines, f"no result line:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    result = json.loads(lines[-1].split(" ", 1)[1])
    assert "error" not in result, f"{result['error']}\n{result.get('traceback', '')}"
    return result


def test_install_file_enables_it_on_the_bundled_wheels(blender):
    result = check_result(blender.run("-b", "--python", str(CHECK_SCRIPT), "--"))
    assert result["enabled"] and result["loaded"]
    assert {"detect", "calibrate", "build_scene", "do_all"} <= set(result["operators"])
    assert result["panels"]
    # scipy and OpenCV come from the zip's wheels, unpacked for this Blender's Python only.
    py = "python" + ".".join(result["python"].split(".")[:2])
    site = blender.user_dir / "extensions/.local/lib" / py / "site-packages"
    for module in ("scipy_file", "cv2_file"):
        assert Path(result[module]).resolve().is_relative_to(site.resolve()), (module, result[module], site)


@pytest.fixture(scope="session")
def batch_blend(blender, tmp_path_factory) -> Path:
    """shot.blend from `blender -b --python zhang_calib/batch.py -- <sample photos> ... --out shot.blend`."""
    out = tmp_path_factory.mktemp("batch") / "shot.blend"
    proc = blender.run("-b", "--python", str(REPO / "zhang_calib/batch.py"), "--",
                       str(SAMPLE_PHOTOS), *BOARD_ARGS, "--out", str(out), cwd=REPO)
    assert out.is_file(), f"batch.py made no {out}:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    return out


def test_batch_blend_cameras_project_the_board_like_the_calibration(blender, batch_blend):
    proc = blender.run("-b", "--python", str(CHECK_SCRIPT), "--",
                       "--open", str(batch_blend), "--check", "*")
    calibration = check_result(proc)["calibration"]
    photos = sorted(p.stem for p in SAMPLE_PHOTOS.glob("*.jpg"))
    assert sorted(Path(v).stem for v in calibration["views"]) == photos
    assert set(photos) <= set(calibration["cameras"])
    # Each photo's Blender camera (pose, lens, shift, sensor fit, pixel aspect) sends the board's
    # corners where the calibration's pinhole does: 0.01 px is float32 matrices at 640 px.
    worst = max(calibration["projection_error_px"].values())
    assert worst < 0.01, calibration["projection_error_px"]
    assert calibration["rms_px"] < 1.0
    assert_close_to_opencv(calibration["K"], SAMPLE_PHOTOS)


def test_batch_blend_view_cameras_line_their_photos_up_with_the_board(blender, batch_blend, tmp_path):
    """Looking through a photo's camera in a real Blender: read from the background image this Blender
    loaded (tests/install/lineup_check.py), as the bpy-module test does in 4.2 and 5.0."""
    proc = blender.run("-b", "--python", str(CHECK_SCRIPT), "--", "--open", str(batch_blend), "--check", "*",
                       "--lineup", str(tmp_path))
    lineup = check_result(proc)["lineup"]
    print(f"real Blender line-up: display {max(lineup['coded_max_px'].values()):.5f} px at worst; chessboard "
          f"in the background vs the board, median {lineup['corner_median_px']:.3f} px, 95th percentile "
          f"{lineup['corner_p95_px']:.3f} px, max {lineup['corner_max_px']:.3f} px")
    assert max(lineup["coded_max_px"].values()) < 0.01, lineup["coded_max_px"]
    assert lineup["corner_median_px"] < 0.2 and lineup["corner_p95_px"] < 0.6, lineup


def test_batch_blend_takes_a_clip(blender, tmp_path):
    """`blender -b --python zhang_calib/batch.py -- clip.mp4 ...`: the clip in the scene from frame 1,
    its tracking camera set, and the animated camera keyed at the chosen frames' scene frames."""
    out = tmp_path / "clip.blend"
    proc = blender.run("-b", "--python", str(REPO / "zhang_calib/batch.py"), "--", str(CLIP), *BOARD_ARGS,
                       "--start", "10", "--end", "89", "--max-frames", "6", "--out", str(out), cwd=REPO)
    assert out.is_file() and "frames chosen" in proc.stdout, f"{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    expr = ("import bpy, json; s = bpy.context.scene; (c,) = bpy.data.movieclips; "
            "a = next(o for o in bpy.data.objects if o.name.endswith(' views')); "
            "keys = sorted({int(k.co[0]) for f in a.animation_data.action.fcurves for k in f.keyframe_points}); "
            "print('ZHANG_CALIB_RESULT ' + json.dumps({'clip': bpy.path.abspath(c.filepath), 'range': [s.frame_start, "
            "s.frame_end], 'fx': c.tracking.camera.focal_length_pixels, 'keys': keys, "
            "'views': [o['zhang_calib_view'] for o in bpy.data.objects if o.get('zhang_calib_view')]}))")
    result = check_result(blender.run("-b", str(out), "--python-expr", expr))
    numbers = sorted(int(v.rsplit("#", 1)[1]) for v in result["views"])
    assert Path(result["clip"]).resolve() == CLIP and result["range"] == [11, 90]  # clip frame n at scene frame n + 1
    assert 3 <= len(numbers) <= 6 and all(10 <= n <= 89 for n in numbers)
    assert result["keys"] == [n + 1 for n in numbers]
    assert abs(result["fx"] - 467.2) / 467.2 < 0.01  # the clip's truth


def test_command_zhang_calib_calibrates_and_reports_errors(blender, tmp_path):
    out = tmp_path / "calibration.json"
    blender.run("--command", "zhang_calib", "calibrate", str(SAMPLE_PHOTOS), *BOARD_ARGS, "-o", str(out))
    data = json.loads(out.read_text())
    assert_close_to_opencv(np.asarray(data["K"]), SAMPLE_PHOTOS)
    # A bad input is one clear line and a non-zero exit, not a traceback.
    empty = tmp_path / "no-photos"
    empty.mkdir()
    proc = blender.run("--command", "zhang_calib", "calibrate", str(empty), *BOARD_ARGS,
                       "-o", str(tmp_path / "x.json"), check=False)
    assert proc.returncode != 0
    assert "error:" in proc.stderr and "Traceback" not in proc.stderr, proc.stderr[-2000:]


def xvfb_run(blender) -> str:
    """xvfb-run beside ZHANG_CALIB_BLENDER (the chroot's wrapper) or on PATH."""
    beside = Path(blender.binary).with_name("xvfb-run")
    found = str(beside) if beside.exists() else shutil.which("xvfb-run")
    if not found:
        pytest.fail("the UI test needs xvfb-run (Debian: apt-get install xvfb xauth imagemagick)")
    return found


def assert_top_bar_drawn(image: np.ndarray, report: dict, name: str) -> None:
    """The top bar (File, Edit ... and the workspace tabs) is drawn in a screenshot: its strip is not
    one flat colour (left undrawn it is Blender's plain background, grey spread under 2)."""
    top, bottom = report["topbar"]
    spread = float(image[top:bottom].mean(axis=2).std())
    assert spread > 10, f"{name}: the top bar is blank (grey spread {spread:.1f})"


def sidebar_crop(image: np.ndarray, report: dict) -> np.ndarray:
    """The sidebar region of a screenshot (the report gives it in screen pixels, y down)."""
    box = report["sidebar"]
    return image[box["top"]:box["bottom"], box["left"]:box["right"]]


#: The screenshots the session saves into docs/img, by step: the sidebar alone where only the panel
#: changed, the whole window where the rest of Blender shows the result.
SHOTS = {"01-default-scene": "sidebar", "02-photos-added": "sidebar", "03-detected": "sidebar",
         "04-calibrated": "sidebar", "05-built": "window", "06-look-through": "window",
         "07-show-detection": "window", "08-compositing": "window", "09-movie-clip-editor": "window",
         "10-undone": "sidebar", "11-do-all": "sidebar"}


@pytest.fixture(scope="session")
def ui_session(blender, tmp_path_factory) -> tuple[dict, Path, str]:
    """An artist's session in the real Blender's UI, driven by real events (ui_driver.py): the report,
    the screenshots' folder and Blender's console output."""
    shoot = tmp_path_factory.mktemp("shoot")
    for photo in SAMPLE_PHOTOS.iterdir():
        shutil.copy(photo, shoot)
    session = shoot / "session.blend"  # Blender's default scene, saved among the photos
    blender.run("-b", "--factory-startup", "--python-expr",
                f"import bpy; bpy.ops.wm.save_as_mainfile(filepath={str(session)!r})")
    out, report_path = tmp_path_factory.mktemp("ui-shots"), shoot.parent / "ui-report.json"
    started = time.time()
    report, console = _run_ui(blender, session, out, report_path)
    report["wall_seconds"] = round(time.time() - started, 1)
    return report, out, console


#: The clip session's screenshots: the sidebar as it chose and detected, then the window through a
#: frame's camera and through the views camera; the Rigs panel after Build Rig, and the window through
#: the rig's right camera.
CLIP_SHOTS = {"12-clip-chosen": "sidebar", "13-clip-detected": "sidebar", "14-clip-look-through": "window",
              "15-clip-views-camera": "window", "19-rig-built": "sidebar", "20-rig-right-camera": "window"}


def _run_ui(blender, session: Path, out: Path, report_path: Path, *extra: str) -> tuple[dict, str]:
    """The UI driver in a real Blender under Xvfb on `session`; (its report, Blender's console output)."""
    proc = blender.run(str(session), "--python", str(UI_DRIVER), "--", "--out-dir", str(out), "--report",
                       str(report_path), *extra, check=False,
                       prefix=(xvfb_run(blender), "-a", "-s", "-screen 0 1600x1200x24"), timeout=UI_TIMEOUT_S)
    assert report_path.exists(), f"exit {proc.returncode}:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    report = json.loads(report_path.read_text())
    assert "error" not in report, report["error"]
    return report, proc.stdout + proc.stderr


def write_rig_file(folder: Path, out: Path) -> None:
    """`python -m zhang_calib calibrate-rig left.json right.json -o out` on a synthetic stereo pair's
    observations (core/rig/synthetic.py): 640 x 480, 12 cm apart, the right camera turned 3 degrees in,
    a 9 x 6 board of 25 mm squares (the test clip's) 0.6 to 1.2 m away. Square pixels (--fix-aspect):
    Blender holds one pixel aspect per scene, the reference camera's, and two cameras' fy/fx fitted apart
    differ a little (without it the board through the right camera was 0.07 px off here; the build warns)."""
    from zhang_calib.core.io import save_observations
    from zhang_calib.core.rig.synthetic import rig_scene, webcam_pair

    cameras, _ = rig_scene(webcam_pair(), 12, np.random.default_rng(2), noise_px=0.3, pitch=0.025, distance_m=(0.6, 1.2))
    paths = []
    for name, obs in cameras:
        paths.append(folder / f"{name}.json")
        save_observations(obs, paths[-1])
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.run([sys.executable, "-m", "zhang_calib", "calibrate-rig", *map(str, paths), "--model", "brown",
                           "--fix-aspect", "-o", str(out)], capture_output=True, text=True, env=env, cwd=REPO, timeout=600)
    assert proc.returncode == 0 and out.is_file(), proc.stderr


@pytest.fixture(scope="session")
def ui_clip_session(blender, tmp_path_factory) -> tuple[dict, Path]:
    """Use Active Clip in the real Blender's UI (ui_driver.py --session clip): a .blend whose scene
    holds the test clip from scene frame 101, its range over the clip's frames 10 to 89; then Build Rig
    from File on stereo.json beside it (write_rig_file)."""
    shoot = tmp_path_factory.mktemp("clip-shoot")
    session = shoot / "session.blend"
    setup = (f"import bpy; clip = bpy.data.movieclips.load({str(CLIP)!r}); clip.frame_start = 101; "
             "scene = bpy.context.scene; scene.active_clip = clip; scene.frame_start, scene.frame_end = 111, 190; "
             f"bpy.ops.wm.save_as_mainfile(filepath={str(session)!r})")
    blender.run("-b", "--factory-startup", "--python-expr", setup)
    write_rig_file(tmp_path_factory.mktemp("rig-observations"), shoot / "stereo.json")
    out, report_path = tmp_path_factory.mktemp("ui-clip-shots"), shoot / "ui-report.json"
    report, console = _run_ui(blender, session, out, report_path, "--session", "clip")
    report["rig_file"] = str(shoot / "stereo.json")
    return report, out, console


#: The names session's screenshots: the photo list of 17 long names, the stale build, the rebuild.
NAMES_SHOTS = {"16-long-names": "sidebar", "17-stale-build": "sidebar", "18-rebuilt": "sidebar"}
#: 17 of the test clip's frames, as photos whose names share a long prefix and end in their number.
NAMES_PREFIX = "hillside_survey_camera_B_board_take_"


@pytest.fixture(scope="session")
def ui_names_session(blender, tmp_path_factory) -> tuple[dict, Path, str]:
    """17 photos named hillside_survey_camera_B_board_take_1.jpg ... _17.jpg (the test clip's sharpest
    frames, spread over it), calibrated, built, recalibrated with another model and rebuilt in the UI."""
    import cv2

    from zhang_calib.detect.synthetic_clip import truth_points

    shoot = tmp_path_factory.mktemp("names-shoot")
    truth = json.loads(CLIP.with_suffix(".truth.json").read_text())
    capture = cv2.VideoCapture(str(CLIP))
    frames = []
    while True:
        ok, frame = capture.read()
        if not ok:
            break
        frames.append(frame)
    inside = [n for n in range(len(frames)) if _board_inside(truth_points(truth, n), frames[n].shape)]
    chosen = [inside[round(i * (len(inside) - 1) / 16)] for i in range(17)]  # spread over the shot
    for take, n in enumerate(chosen, 1):
        cv2.imwrite(str(shoot / f"{NAMES_PREFIX}{take}.jpg"), frames[n], [cv2.IMWRITE_JPEG_QUALITY, 95])
    session = shoot / "session.blend"
    blender.run("-b", "--factory-startup", "--python-expr",
                f"import bpy; bpy.ops.wm.save_as_mainfile(filepath={str(session)!r})")
    out, report_path = tmp_path_factory.mktemp("ui-names-shots"), shoot / "ui-report.json"
    report, console = _run_ui(blender, session, out, report_path, "--session", "names")
    return report, out, console


def _board_inside(points, shape, margin: float = 20.0) -> bool:
    h, w = shape[:2]
    return bool(np.all(points >= margin) and np.all(points[:, 0] <= w - margin) and np.all(points[:, 1] <= h - margin))


def test_ui_use_active_clip_calibrates_the_clip_and_lines_it_up(ui_clip_session):
    import cv2

    report, out, _ = ui_clip_session
    print("clip session, seconds per step:", report["timings"])
    assert report["exit"] == 0 and report["too_wide"] == [], report["too_wide"]
    assert _step(report, "use active clip")["clip"] == "board-6s.mp4"
    detected = _step(report, "clip detect")
    numbers = [int(v.rsplit("#", 1)[1]) for v in detected["views"]]
    assert len(numbers) >= 3 and all(10 <= n <= 89 for n in numbers) and "frames chosen" in detected["summary"]
    assert all(0 < rms < 1 for rms in _step(report, "clip calibrate")["rms"])
    looked = _step(report, "clip look through")
    # Look Through on a frame's row goes to the scene frame showing it (clip frame_start 101, offset 0).
    assert looked["camera_view"] == looked["view"] and looked["background"] == ["IMAGE"]
    assert looked["frame"] == int(looked["view"].rsplit("#", 1)[1]) + 101
    built = _step(report, "clip build")
    assert built["range"] == [111, 190] and built["clips"] == ["board-6s.mp4"]  # the user's clip and range
    assert built["frame"] == looked["frame"] and built["background"] == ["MOVIE_CLIP"]
    for name, kind in CLIP_SHOTS.items():
        image = cv2.imread(str(out / f"{name}.png"))
        assert image is not None and image.shape[:2] == (1200, 1600), name
        kept = sidebar_crop(image, report) if kind == "sidebar" else image
        assert cv2.imwrite(str(DOCS_IMG / f"ui-{name}.png"), kept, [cv2.IMWRITE_PNG_COMPRESSION, 9])


def rig_file_pixels(rig: dict, camera: dict, instant: dict) -> np.ndarray:
    """The board's corners where the rig file puts them in `camera` at `instant`: its pinhole K [R | t]
    (Blender's cameras hold no distortion), T_cam_board = T_cam_ref T_ref_board, composed here with
    OpenCV's Rodrigues."""
    import cv2

    board = np.asarray(rig["cameras"][0]["board"]["object_points"], float)
    board = np.column_stack([board, np.zeros(len(board))]) if board.shape[1] == 2 else board
    R_ref, R_cam = (cv2.Rodrigues(np.asarray(v, float))[0] for v in (instant["rvec"], camera["rvec"]))
    R, t = R_cam @ R_ref, R_cam @ np.asarray(instant["tvec"], float) + np.asarray(camera["tvec"], float)
    xc = board @ R.T + t
    return (xc / xc[:, 2:]) @ np.asarray(camera["K"], float).T[:, :2]


def test_ui_build_rig_from_a_file_makes_the_stereo_pair(ui_clip_session):
    """The Rigs panel opened, Build Rig from File and the rig file picked in its file browser: each
    instant's empty holds both cameras at the file's relative pose (the board through each Blender camera
    where the file's own pinhole puts it, to 0.01 px), Blender's stereo views are set, the panel's box says
    what the rig is, and Ctrl Numpad 0 on the right camera shows the board where the right camera saw it
    (and, in Blender's stereo display, where the left one did)."""
    import cv2

    report, out, _ = ui_clip_session
    rig = json.loads(Path(report["rig_file"]).read_text())
    cameras = {c["name"]: c for c in rig["cameras"]}
    assert report["rig_browser"]["directory"].rstrip("/") == str(Path(report["rig_file"]).parent)
    worst = 0.0
    for instant in rig["instants"]:
        for name, camera in cameras.items():
            drawn = np.asarray(report["rig_pixels"][instant["name"]][name])
            worst = max(worst, float(np.abs(drawn - rig_file_pixels(rig, camera, instant)).max()))
    print(f"rig: {len(rig['instants'])} instants x {len(cameras)} cameras, board through Blender's cameras "
          f"{worst:.5f} px from the rig file's at worst")
    assert worst < 0.01
    parents = report["rig_parents"]
    for instant in rig["instants"]:
        for suffix in ("_L", "_R"):
            assert parents[f"stereo {instant['name']}{suffix}"] == f"stereo {instant['name']}"
    assert parents["stereo_L"] == parents["stereo_R"] == "stereo rig"
    # Stereo 3D: each eye renders through its own calibrated camera (Multi-View, by the names' suffixes).
    stereo = report["stereo"]
    assert stereo["use_multiview"] and stereo["views_format"] == "MULTIVIEW", stereo
    assert stereo["views"]["left"] == [True, "_L"] and stereo["views"]["right"] == [True, "_R"], stereo
    baseline = float(np.linalg.norm(cameras["right"]["tvec"]))  # the reference camera is at the origin
    assert all(abs(d - baseline) < 1e-6 for d in stereo["interocular"].values()), (baseline, stereo)
    built = _step(report, "build rig")
    assert built["scene_camera"] == "stereo_L" and built["range"] == [1, 12] and built["render"] == [640, 480]
    # The panel's box: the rig, each camera (the right one's baseline), the pair's epipolar error; all fit.
    texts = " ".join(report["rig_texts"])  # long lines wrap at spaces
    assert f"stereo: 2 cameras, 12 instants, RMS {rig['rms_px']:.3f} px" in texts, texts
    assert "left: brown, 640x480, RMS " in texts and " px; the reference" in texts, texts
    assert f"px; {1000 * baseline:.1f} \u00b1 " in texts and " mm from left, turned " in texts, texts
    assert f"epipolar left-right: {rig['epipolar'][0]['rms_px']:.3f} px" in texts, texts
    assert report["too_wide"] == [], report["too_wide"]
    # Through the right camera: the viewport draws the board where the right camera (at this frame's
    # instant) puts it, in the camera frame Blender draws.
    right = _step(report, "rig right camera")
    assert right["scene_camera"] == "stereo_R" and right["perspective"] == "CAMERA", right
    instant = rig["instants"][min(max(right["frame"], 1), len(rig["instants"])) - 1]
    pixels = np.asarray(report["rig_right_pixels"])
    assert np.abs(pixels - rig_file_pixels(rig, cameras["right"], instant)).max() < 0.01
    left, top, frame_right, bottom = report["rig_camera_frame"]["frame"]
    on_screen = np.column_stack([left + (pixels[:, 0] + 0.5) / 640 * (frame_right - left),
                                 top + (pixels[:, 1] + 0.5) / 480 * (bottom - top)])
    off = float(np.abs(np.asarray(report["rig_viewport_board"]) - on_screen).max())
    print(f"through the right camera, frame {right['frame']}: the board drawn {off:.2f} screen px from the right "
          f"camera's own pixels; camera frame {report['rig_camera_frame']}")
    assert off < 0.5
    frame = report["rig_camera_frame"]
    v_left, v_top, v_right, v_bottom = frame["visible"]
    assert v_left <= left and frame_right <= v_right and v_top <= top and bottom <= v_bottom, frame
    # With the stereo views on, the viewport draws both eyes (an anaglyph): in the screenshot the board is red
    # where the left camera alone sees it and cyan where the right alone does, each eye through its own
    # calibrated camera (measured: (110, 63, 63) and (63, 104, 105) RGB).
    image = cv2.imread(str(out / "20-rig-right-camera.png")).astype(float)

    def on_screen_of(name):
        p = rig_file_pixels(rig, cameras[name], instant)
        return np.column_stack([left + (p[:, 0] + 0.5) / 640 * (frame_right - left),
                                top + (p[:, 1] + 0.5) / 480 * (bottom - top)])

    eyes = {"left": on_screen_of("left"), "right": on_screen_of("right")}
    for name, point in (("left", eyes["left"][eyes["left"][:, 0].argmax()]),
                        ("right", eyes["right"][eyes["right"][:, 0].argmin()])):
        x, y = (int(round(v)) for v in point)
        b, g, r = image[y - 2:y + 3, x - 2:x + 3].reshape(-1, 3).mean(axis=0)
        red = r > g + 25 and r > b + 25
        cyan = g > r + 25 and b > r + 25
        assert (red if name == "left" else cyan), (name, x, y, (r, g, b))


def _step(report: dict, name: str) -> dict:
    return next(s for s in report["steps"] if s["name"] == name)


def test_ui_session_every_step_does_what_the_artist_asked(ui_session):
    report, out, console = ui_session
    print("UI session, seconds per step:", report["timings"], "total", report["wall_seconds"])
    assert report["exit"] == 0 and report["addon_enabled"]
    # Add Photos with nothing selected took the folder, and never the .blend.
    photos = _step(report, "add photos")["photos"]
    assert len(photos) == 12 and not any(p.endswith(".blend") for p in photos)
    assert _step(report, "detect")["points"] == [54] * 12
    built = _step(report, "build scene")
    assert built["cube_kept"] and built["render"] == [640, 480]
    assert built["view_distance"] < 3.0, built  # framed on the 25 cm board, not Blender's 10 m grid
    looked = _step(report, "look through")
    assert looked["scene_camera"] == "left05" and looked["perspective"] == "CAMERA"
    assert len(looked["hidden"]) == 11 and "left05.jpg" not in looked["hidden"]
    assert looked["board_hidden"] and looked["grid_shown"] and looked["cube_hidden"]  # the photo can be seen
    shown = _step(report, "show detection")
    width, height = shown["screen"]
    assert shown["areas"][0][0] == "IMAGE_EDITOR" and shown["image"].endswith("check: left05.jpg")
    assert shown["areas"][0][1] > 0.6 * width and shown["areas"][0][2] > 0.6 * height, shown  # never a thumbnail
    composited = _step(report, "compositing")
    assert composited["selected"] == [] and composited["selected_in_groups"] == []
    assert "levenberg_marquardt" not in console and "Failed to solve" not in console
    clip = _step(report, "movie clip editor")
    assert clip["clip"].endswith(" photos") and clip["model"] in ("POLYNOMIAL", "BROWN")
    # One Ctrl-Z per step: Look Through, the click on the photo's row (Blender's own undo step for a
    # property), then the whole build, the user's cube kept; then Calibrate.
    undone = _step(report, "ctrl-z")
    assert undone["presses_to_unbuild"] == 3 and undone["objects"] == 0 and undone["cube"], undone
    assert undone["presses"] == 4 and undone["result_gone"], undone
    assert report["after_first_undo"]["looking_through"] == ""
    assert _step(report, "do all")["objects"] == built["objects"]


def test_ui_session_labels_fit_the_default_sidebar(ui_session):
    report, _, _ = ui_session
    assert report["sidebar_width"] == 291, report["sidebar_width"]
    assert report["labels_checked"] > 200
    assert report["too_wide"] == [], report["too_wide"]


def test_ui_session_sidebar_is_up_to_date_when_do_all_finishes(ui_session):
    """Four seconds after Do All, with no event to redraw it, the sidebar shows what a forced redraw shows."""
    import cv2

    report, out, _ = ui_session
    before = sidebar_crop(cv2.imread(str(out / "11-do-all.png")), report).astype(int)
    after = sidebar_crop(cv2.imread(str(out / "_after_redraw.png")), report).astype(int)
    changed = np.abs(before - after).max(axis=2) > 8
    print(f"sidebar pixels changed by a forced redraw 4 s after Do All: {int(changed.sum())} of {changed.size}")
    assert changed.sum() == 0


def test_ui_session_screenshots_go_in_the_docs(ui_session):
    import cv2

    report, out, _ = ui_session
    DOCS_IMG.mkdir(exist_ok=True)
    for name, kind in SHOTS.items():
        image = cv2.imread(str(out / f"{name}.png"))
        assert image is not None and image.shape[:2] == (1200, 1600), name
        sidebar = sidebar_crop(image, report)
        assert sidebar.mean(axis=2).std() > 10, name  # a drawn panel, not a blank region
        kept = sidebar if kind == "sidebar" else image
        assert cv2.imwrite(str(DOCS_IMG / f"ui-{name}.png"), kept, [cv2.IMWRITE_PNG_COMPRESSION, 9])


def test_ui_compositor_after_home_shows_every_node_readable(ui_session):
    """Home over the compositor (the Compositing workspace) after Build Scene: the nodes as Blender drew
    them (their drawn sizes) overlap nowhere, the tree is compact, and Home shows each node of ours at
    least 70 px wide (measured: 77 px, 0.435 px per view unit). Blender 4.3.2's Home widens the view by
    the tree's height times the editor's aspect on top of the tree's width (and pads it by 10 %), so
    this 840 x 870 unit tree (Blender's default Render Layers and Composite on top) is drawn at 0.44,
    where 0.79 would fit it."""
    report, _, _ = ui_session
    composited = _step(report, "compositing")
    boxes = {name: box for name, box in composited["boxes"].items() if box[0] != "NodeFrame"}
    scale = next(b[3] / b[5] for b in boxes.values() if b[5] > 0)  # view units per location unit (UI scale)
    rects = {name: (x, y - h / scale, x + w / scale, y) for name, (_, x, y, w, h, _) in boxes.items()}
    left, bottom = min(r[0] for r in rects.values()), min(r[1] for r in rects.values())
    right, top = max(r[2] for r in rects.values()), max(r[3] for r in rects.values())
    print(f"compositor: {len(rects)} nodes in {right - left:.0f} x {top - bottom:.0f} units; after Home "
          f"{composited['px_per_unit']:.3f} px per view unit, editor {composited['editor']}")
    assert right - left <= 1600 and top - bottom <= 900, (right - left, top - bottom)
    names = sorted(rects)
    overlapping = [(a, b) for i, a in enumerate(names) for b in names[i + 1:]
                   if rects[a][0] < rects[b][2] and rects[b][0] < rects[a][2]
                   and rects[a][1] < rects[b][3] and rects[b][1] < rects[a][3]]
    assert overlapping == []
    ours = [b for name, b in boxes.items() if name.startswith("ZhangCalib ")]
    narrowest = min(b[3] for b in ours) * composited["px_per_unit"]  # drawn width (view units) in px
    assert narrowest >= 70, narrowest


def _frame_inside_the_visible_view(image: np.ndarray, looked: dict) -> None:
    """The whole camera frame inside the part of the viewport the sidebar and the toolbar leave, by
    Blender's own projection of its corners; and in the screenshot the photo ends at the frame's right
    edge, with plain viewport between it and the sidebar."""
    left, top, right, bottom = looked["frame"]
    v_left, v_top, v_right, v_bottom = looked["visible"]
    assert v_left <= left and right <= v_right and v_top <= top and bottom <= v_bottom, looked
    assert right - left > 0.5 * (v_right - v_left) or bottom - top > 0.5 * (v_bottom - v_top), looked  # not a thumbnail
    rows = slice(int(top + 0.2 * (bottom - top)), int(bottom - 0.2 * (bottom - top)))
    inside = image[rows, int(right) - 40:int(right) - 4].astype(float)
    outside = image[rows, int(right) + 4:int(v_right) - 4].astype(float)
    assert outside.shape[1] > 0, looked
    print(f"camera frame {looked['frame']} in the visible view {looked['visible']}: grey std inside its right "
          f"edge {inside.std():.1f}, between it and the sidebar {outside.std():.1f}")
    # The photo differs from the plain viewport beside it: by its texture, or (a plain wall at the photo's
    # edge) by its brightness.
    assert inside.std() > 4 * max(outside.std(), 1.0) or abs(inside.mean() - outside.mean()) > 20, \
        (inside.std(), outside.std(), inside.mean(), outside.mean())


def test_ui_look_through_frames_the_whole_camera_with_the_sidebar_open(ui_session):
    import cv2

    report, out, _ = ui_session
    assert report["sidebar_width"] > 200  # the sidebar is open, Calibrate tab up
    _frame_inside_the_visible_view(cv2.imread(str(out / "06-look-through.png")), report["camera_frame"])


def test_ui_ctrl_z_after_undoing_the_build_takes_the_calibration_and_keeps_the_detections(ui_session):
    report, _, _ = ui_session
    kept = report["after_calibration_undone"]
    assert kept["observations"] and kept["statuses"] == ["DETECTED"], kept


def test_ui_long_names_keep_what_tells_them_apart(ui_names_session):
    report, out, _ = ui_names_session
    photos = _step(report, "long names")["photos"]
    assert photos == [f"{NAMES_PREFIX}{n}.jpg" for n in range(1, 18)]  # natural order: 2 before 10
    assert set(_step(report, "long names")["statuses"]) == {"DETECTED"}
    rows = report["rows_drawn"]
    assert len(rows) >= 5 and len(set(rows)) == len(rows), rows
    for shown in rows:  # each row ends in its own take number, the middle elided where the row is short
        take = shown.rsplit("_", 1)[-1]
        assert take[:-4].isdigit() and shown.endswith(".jpg"), shown
    assert any("\u2026" in shown for shown in rows), rows  # the long names did need eliding
    assert report["too_wide"] == [], report["too_wide"]


def test_ui_names_session_look_through_and_show_detection_closed_at_once(ui_names_session):
    import cv2

    report, out, console = ui_names_session
    _frame_inside_the_visible_view(cv2.imread(str(out / "_names-look-through.png")), report["names_camera_frame"])
    # Closed, and no error from its fit timer: closing it before the timer fires (0.3 s) is the race, which
    # a busy machine may not reach in time; tests/blender/test_photo_list.py runs that order for certain.
    assert report["detection_closed_after"] is not None, report
    assert "Window not found" not in console


def test_ui_recalibrating_after_a_build_says_the_scene_is_stale_and_rebuild_clears_it(ui_names_session):
    report, _, _ = ui_names_session
    stale = " ".join(report["stale_texts"])
    assert "The scene was built from an earlier calibration: Rebuild" in stale
    assert "Build Scene said:" not in stale and "holds this lens" not in stale  # nothing of the old lens
    rebuilt = " ".join(report["rebuilt_texts"])
    assert "earlier calibration" not in rebuilt and "Build Scene said:" in rebuilt
    assert "BROWN holds this lens exactly" in rebuilt and _step(report, "rebuilt")["clip_model"] == "BROWN"


def test_ui_names_session_screenshots_go_in_the_docs(ui_names_session):
    import cv2

    report, out, _ = ui_names_session
    for name, kind in NAMES_SHOTS.items():
        image = cv2.imread(str(out / f"{name}.png"))
        assert image is not None and image.shape[:2] == (1200, 1600), name
        kept = sidebar_crop(image, report) if kind == "sidebar" else image
        assert cv2.imwrite(str(DOCS_IMG / f"ui-{name}.png"), kept, [cv2.IMWRITE_PNG_COMPRESSION, 9])


#: Blender 4.3.2 under Xvfb (software GL) leaves its top bar undrawn, File/Edit and the workspace tabs
#: gone, from Build Scene on in a session that has opened Blender's file browser (Add Photos) before,
#: until a workspace switch redraws it. Blender alone does the same (the test below): its own file
#: browser, then a compositor like ours made in plain bpy calls. Not strict: the test below is the one
#: that fails the day Blender draws it (an XPASS here says so too).
TOP_BAR_BLANK = pytest.mark.xfail(strict=False, reason="Blender 4.3.2 under Xvfb: top bar undrawn after "
                                  "Build Scene in a session that opened the file browser")


@pytest.mark.parametrize("session, shots", [
    pytest.param("ui_session", SHOTS, marks=TOP_BAR_BLANK),
    ("ui_clip_session", CLIP_SHOTS),
    pytest.param("ui_names_session", NAMES_SHOTS, marks=TOP_BAR_BLANK)])
def test_ui_top_bar_is_drawn_in_every_screenshot(request, session, shots):
    import cv2

    report, out, _ = request.getfixturevalue(session)
    for name in shots:
        assert_top_bar_drawn(cv2.imread(str(out / f"{name}.png")), report, name)


def test_blender_alone_leaves_its_top_bar_undrawn_after_a_compositor_once_its_file_browser_was_open(blender,
                                                                                                    tmp_path):
    """Factory settings, no add-on (top_bar_probe.py): Blender's own file browser opened and cancelled,
    then a compositor of the kind Build Scene makes, in plain bpy calls, and the top bar is undrawn (its
    strip's grey spread 1.7 in 4.3.2, against 35 drawn); without the file browser the same compositor
    leaves it drawn. A Blender that draws it fails here, and TOP_BAR_BLANK can go."""
    photo = sorted(SAMPLE_PHOTOS.glob("*.jpg"))[0]
    spread = {}
    for name, steps in (("browser", ["start", "browser", "escape", "compositor"]), ("no browser", ["start", "compositor"])):
        out = tmp_path / name.replace(" ", "-")
        out.mkdir()
        report = out / "report.json"
        proc = blender.run("--factory-startup", "--python", str(TOP_BAR_PROBE), "--", "--out-dir", str(out),
                           "--report", str(report), "--photo", str(photo), *steps, check=False,
                           prefix=(xvfb_run(blender), "-a", "-s", "-screen 0 1600x1200x24"), timeout=UI_TIMEOUT_S)
        assert report.exists(), f"exit {proc.returncode}:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
        spread[name] = {s["step"]: (s["windows"], s["spread"]) for s in json.loads(report.read_text())}
    print("top bar grey spread by step:", spread)
    browser = spread["browser"]
    assert browser["01-browser"][0] == 2 and browser["02-escape"][0] == 1, browser  # it opened, and closed
    assert browser["00-start"][1] > 10 and browser["02-escape"][1] > 10, browser  # drawn until then
    assert browser["03-compositor"][1] < 3, browser  # undrawn
    assert spread["no browser"]["01-compositor"][1] > 10, spread


@pytest.mark.parametrize("session", ["ui_session", "ui_clip_session", "ui_names_session"])
def test_ui_console_has_no_traceback(request, session):
    _, _, console = request.getfixturevalue(session)
    assert "Traceback" not in console and "Error: Python" not in console, console[-3000:]
