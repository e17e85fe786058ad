"""A real Blender binary: the installed zip, the batch script, `--command zhang_calib`, the UI.

With .ci/run this is Debian trixie's Blender 4.3.2 on Python 3.13 and numpy 2.2, with no system scipy
or OpenCV: whatever the add-on imports must come from the wheels inside the zip.
"""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from extension_zip import REPO, SAMPLE_PHOTOS
from opencv_reference import assert_close_to_opencv

CHECK_SCRIPT = REPO / "tests/install/in_blender_check.py"
UI_DRIVER = Path(__file__).with_name("ui_screenshot_driver.py")
BOARD_ARGS = ["--pattern", "chessboard", "--cols", "9", "--rows", "6", "--square", "25mm"]
DOCS_IMG = REPO / "docs/img"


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


def sidebar_crop(png: Path, report: dict) -> np.ndarray:
    """The sidebar region of the screenshot (Blender's region y counts up from the window bottom)."""
    import cv2

    image = cv2.imread(str(png))
    assert image is not None, f"{png} is not an image"
    height = report["window"]["height"]
    assert image.shape[:2] == (height, report["window"]["width"]), image.shape
    box = report["sidebar"]
    top = height - (box["y"] + box["height"])
    return image[top:top + box["height"], box["x"]:box["x"] + box["width"]]


@pytest.mark.parametrize("stage", ["photos-added", "calibrated"])
def test_ui_sidebar_tab_draws(blender, tmp_path, stage):
    # Open a saved empty scene rather than the start-up file, which would put the splash on top.
    empty = tmp_path / "empty.blend"
    blender.run("-b", "--factory-startup", "--python-expr",
                "import bpy; bpy.ops.wm.read_homefile(use_empty=True); "
                f"bpy.ops.wm.save_as_mainfile(filepath={str(empty)!r})")
    shot, report_path = tmp_path / "shot.png", tmp_path / "report.json"
    args = ["--out", str(shot), "--report", str(report_path), "--tab", "Calibrate",
            "--photos", str(SAMPLE_PHOTOS), "--stage", stage]
    proc = blender.run(str(empty), "--python", str(UI_DRIVER), "--", *args, check=False,
                       prefix=(xvfb_run(blender), "-a", "-s", "-screen 0 1600x1200x24"), timeout=300)
    assert report_path.exists(), f"exit {proc.returncode}:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    report = json.loads(report_path.read_text())
    assert "error" not in report, report["error"]
    assert report["exit"] == 0, report
    assert report["addon_enabled"]
    assert "Calibrate" in report["panel_categories"] and report["active_tab"] == "Calibrate", report
    crop = sidebar_crop(shot, report)
    # Not blank: a drawn panel has text and widgets, so many grey levels and real contrast.
    gray = crop.mean(axis=2)
    assert gray.std() > 10 and len(np.unique(gray.astype(np.uint8))) > 40, (gray.std(), report)
    DOCS_IMG.mkdir(exist_ok=True)
    shutil.copyfile(shot, DOCS_IMG / f"panel-{stage}.png")
