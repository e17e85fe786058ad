"""F12 after Build Scene, as an artist presses it, in bpy 4.2 and 5.0.

Right after Build Scene the compositor's output is this scene's plain render: F12 gives a full frame
(alpha over the whole plate), the board where the calibrated pinhole puts it, and the panel says that the
CG is undistorted. Render Overscan Frames renders the frames the exact redistort path reads and switches
the output to it: F12 then gives the board where the calibrated lens, distortion included, puts it (its
corners, found by OpenCV in the render, against the model's projection), and the panel says so. Cycles
on the CPU renders four photos' frames (four photos keep the overscan animation short).
"""
from __future__ import annotations

from pathlib import Path

import bpy
import cv2
import numpy as np
import pytest

from conftest import SAMPLES
from zhang_calib.blender import result_store
from zhang_calib.blender.panels.main import render_line
from zhang_calib.blender.scene.compositor import output_source
from zhang_calib.blender.scene.overscan_render import find_render_scene, frame_files, frames_ready, mark_rendered
from zhang_calib.core.lens.distortion import full_vector
from zhang_calib.core.lens.projection import project
from zhang_calib.exchange.exr import write_exr

PHOTOS = ("left01.jpg", "left02.jpg", "left03.jpg", "left04.jpg")
#: OpenCV's corners found in a render against the projection they should match: a rendered board's
#: corners scatter by about 0.2 px (measured: median 0.20 px, max 0.45 px on the plain render); the
#: pinhole and the lens differ by pixels on these photos.
TOLERANCE_MEDIAN_PX, TOLERANCE_MAX_PX = 0.3, 0.7


def _quick_cycles(scene) -> None:
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 4
    scene.cycles.use_denoising = False
    scene.cycles.use_adaptive_sampling = False
    scene.render.threads_mode, scene.render.threads = "FIXED", 2


@pytest.fixture
def built(addon, tmp_path):
    scene = bpy.context.scene
    _quick_cycles(scene)  # the overscan scene takes the main scene's engine when Build Scene makes it
    settings = scene.zhang_calib
    settings.name = "f12"
    settings.pattern, settings.cols, settings.rows, settings.square = "chessboard", 9, 6, 0.025
    # What Auto chooses on all twelve photos; on four it would take Brown, whose k3 folds the frame's
    # left edge (the board never went there), which no overscan can then cover.
    settings.model = "radial2"
    for name in PHOTOS:
        settings.photos.add().filepath = str(SAMPLES / name)
    for step in (bpy.ops.zhangcalib.detect, bpy.ops.zhangcalib.calibrate, bpy.ops.zhangcalib.build_scene):
        assert step() == {"FINISHED"}
    _quick_cycles(find_render_scene("f12"))  # the artist's render settings for it
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "shot.blend"))  # the overscan frames go next to it
    return scene, settings, tmp_path


def _f12(scene, path) -> np.ndarray:
    """What F12 gives at the scene's frame, as RGBA 8-bit (row 0 on top)."""
    scene.render.image_settings.file_format = "PNG"
    scene.render.image_settings.color_mode = "RGBA"
    scene.render.filepath = str(path)
    assert bpy.ops.render.render(write_still=True) == {"FINISHED"}
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    assert image is not None and image.shape[2] == 4, path
    return image


def _board_corners(image: np.ndarray) -> np.ndarray:
    gray = cv2.cvtColor(image[..., :3], cv2.COLOR_BGR2GRAY)
    found, corners = cv2.findChessboardCorners(gray, (9, 6))
    assert found, "no chessboard in the render"
    corners = cv2.cornerSubPix(gray, corners, (5, 5), (-1, -1),
                               (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 40, 0.01)).reshape(-1, 2)
    return corners


def _offsets(corners: np.ndarray, expected: np.ndarray) -> np.ndarray:
    """Each expected point's distance to the nearest found corner (OpenCV may start the grid at either end)."""
    return np.linalg.norm(expected[:, None, :] - corners[None, :, :], axis=2).min(axis=1)


def test_f12_right_after_build_gives_the_plain_render_and_the_panel_says_so(built):
    scene, settings, tmp_path = built
    assert output_source(scene, "f12") == "plain"
    icon, sentence = render_line(scene, "f12")
    assert sentence.startswith("F12 renders the CG undistorted")
    image = _f12(scene, tmp_path / "plain.png")
    cal, _ = result_store.load_result("f12")
    assert image.shape[:2] == (cal.image_size[1], cal.image_size[0])
    assert image[..., 3].min() > 0  # no empty frame: every plate pixel holds the render
    # The scene camera is the first photo's; the plain render holds its board where the pinhole puts it.
    view = cal.views[0]
    assert scene.camera["zhang_calib_view"] == view.name
    pinhole = project(cal.K, np.zeros(6), view.rvec, view.tvec, cal.board.object_points)
    lens = project(cal.K, full_vector(cal.model, cal.distortion), view.rvec, view.tvec, cal.board.object_points)
    corners = _board_corners(image)
    offsets = _offsets(corners, pinhole)
    print(f"Blender {bpy.app.version_string} F12 after Build Scene (plain render): board corners from the pinhole, "
          f"median {np.median(offsets):.3f} px, max {offsets.max():.3f} px (the lens is "
          f"{np.median(_offsets(corners, lens)):.2f} px off)")
    # OpenCV's corners on a 4-sample render of the textured board: about 0.2 px of their own scatter.
    assert np.median(offsets) < TOLERANCE_MEDIAN_PX and offsets.max() < TOLERANCE_MAX_PX
    assert np.median(_offsets(corners, lens)) > 1.0  # undistorted, as the panel says


@pytest.mark.slow
def test_after_render_overscan_frames_f12_gives_the_cg_bent_like_the_lens(built):
    scene, settings, tmp_path = built
    assert bpy.ops.zhangcalib.render_overscan() == {"FINISHED"}
    assert output_source(scene, "f12") == "exact"
    cal, _ = result_store.load_result("f12")
    assert frames_ready(find_render_scene("f12"), result_store.calibration_fingerprint(cal))
    icon, sentence = render_line(scene, "f12")
    assert icon == "CHECKMARK" and sentence.startswith("F12 gives the CG bent like the lens")
    image = _f12(scene, tmp_path / "exact.png")
    assert image[..., 3].min() > 0  # the overscan covers the whole plate: nothing empty at the corners
    view = cal.views[0]
    lens = project(cal.K, full_vector(cal.model, cal.distortion), view.rvec, view.tvec, cal.board.object_points)
    pinhole = project(cal.K, np.zeros(6), view.rvec, view.tvec, cal.board.object_points)
    corners = _board_corners(image)
    offsets = _offsets(corners, lens)
    print(f"Blender {bpy.app.version_string} F12 after Render Overscan Frames: board corners from the calibrated "
          f"lens, median {np.median(offsets):.3f} px, max {offsets.max():.3f} px (the pinhole is "
          f"{np.median(_offsets(corners, pinhole)):.2f} px off)")
    assert np.median(offsets) < TOLERANCE_MEDIAN_PX and offsets.max() < TOLERANCE_MAX_PX
    assert np.median(_offsets(corners, pinhole)) > 1.0  # the lens's bend is there, not the plain render


def test_a_rebuild_for_another_calibration_goes_back_to_the_plain_render(built):
    """Frames rendered for an earlier calibration are never read as this one's."""
    scene, settings, tmp_path = built
    render_scene = find_render_scene("f12")
    cal, _ = result_store.load_result("f12")
    w, h = render_scene.render.resolution_x, render_scene.render.resolution_y
    for path in map(Path, frame_files(render_scene).values()):  # as if rendered for this calibration
        path.parent.mkdir(parents=True, exist_ok=True)
        write_exr(path, np.ones((h, w, 4), np.float32))
    mark_rendered(render_scene, result_store.calibration_fingerprint(cal))
    assert bpy.ops.zhangcalib.build_scene() == {"FINISHED"}
    assert output_source(scene, "f12") == "exact"  # the same calibration: its frames are read
    settings.model = "brown"
    assert bpy.ops.zhangcalib.calibrate() == {"FINISHED"} and bpy.ops.zhangcalib.build_scene() == {"FINISHED"}
    assert output_source(scene, "f12") == "plain"
    assert render_line(scene, "f12")[1].startswith("F12 renders the CG undistorted")


def test_render_overscan_frames_says_what_it_needs(addon):
    assert not bpy.ops.zhangcalib.render_overscan.poll()  # nothing built: the button is greyed out
    settings = bpy.context.scene.zhang_calib
    settings.pattern, settings.cols, settings.rows, settings.square = "chessboard", 9, 6, 0.025
    for name in PHOTOS:
        settings.photos.add().filepath = str(SAMPLES / name)
    assert bpy.ops.zhangcalib.do_all() == {"FINISHED"}
    with pytest.raises(RuntimeError, match=r"save the \.blend first: the overscan frames are written next to it, "
                                           r"in //Calibration overscan/"):
        bpy.ops.zhangcalib.render_overscan()
