"""Looking through a photo's camera, the board lines up: each view camera shows its photo undistorted
with the lens (scene/undistorted_photos.py), read back from what Blender will show.

- The remap itself: against the lens's own distortion of every pixel, to float precision.
- The line-up, to our 0.01 px: the photo is a position code (float EXR, R = u, G = v); at each board
  corner projected through the Blender camera, the background image Blender loaded says which photo
  pixel it shows, and the calibration's full projection says where the corner is in the photo.
- On the real sample photos, what an artist sees: the corners OpenCV finds in the background image
  against the board projected through the camera, next to the same measure on the raw photo (the
  misalignment the raw background gave).
"""
from __future__ import annotations

import sys
from pathlib import Path

import bpy
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "install"))
from lineup_check import coded_errors, coded_photo, corner_errors  # noqa: E402

from zhang_calib.blender.scene.build import build_scene
from zhang_calib.blender.scene.undistorted_photos import remap_bilinear, undistort_map, undistort_picture
from zhang_calib.core.tools.blender_camera import board_to_world
from zhang_calib.core.lens.distortion import full_vector
from zhang_calib.core.lens.projection import project
from zhang_calib.core.tools.stmap import pixels_from_st
from zhang_calib.core.lens.undistort import distort_pixels


def test_the_remap_samples_the_photo_where_the_lens_puts_each_ideal_pixel(opencv_calibration):
    cal = opencv_calibration
    stmap = undistort_map(cal)
    v, u = np.mgrid[0:480, 0:640].astype(float)
    where, ok = distort_pixels(cal.K, full_vector(cal.model, cal.distortion), np.dstack([u, v]))
    assert np.array_equal(stmap.valid, ok)
    assert np.abs(pixels_from_st(stmap.st, (640, 480)) - where)[ok].max() < 1e-3  # float32 (s, t)
    code = np.dstack([u, v]).astype(np.float64)
    out = remap_bilinear(code, pixels_from_st(stmap.st, (640, 480)), stmap.valid)
    inside = ok & (where[..., 0] >= 0) & (where[..., 0] <= 639) & (where[..., 1] >= 0) & (where[..., 1] <= 479)
    assert np.abs(out - where)[inside].max() < 1e-3
    # 8-bit in, 8-bit out; nothing past the photo's edge is invented.
    assert undistort_picture(np.full((480, 640, 3), 200, np.uint8), stmap).dtype == np.uint8


@pytest.fixture
def coded_build(addon, opencv_calibration, tmp_path):
    import cv2

    from zhang_calib.exchange import exr  # noqa: F401  (OpenCV writes EXR only with this set)

    path = tmp_path / "code.exr"
    assert cv2.imwrite(str(path), coded_photo(640, 480), [cv2.IMWRITE_EXR_TYPE, cv2.IMWRITE_EXR_TYPE_FLOAT])
    photos = {v.name: str(path) for v in opencv_calibration.views}
    scene = bpy.context.scene
    return scene, build_scene(scene, "lineup", opencv_calibration, photos, plate_dir=tmp_path / "plates")


def test_every_view_camera_lines_its_photo_up_with_the_board_to_a_hundredth_of_a_pixel(coded_build,
                                                                                      opencv_calibration):
    scene, report = coded_build
    cal = opencv_calibration
    corners = np.column_stack([cal.board.object_points, np.zeros(54)])
    full = full_vector(cal.model, cal.distortion)
    worst = {}
    for view, camera in zip(cal.views, report.cameras):
        in_photo = project(cal.K, full, view.rvec, view.tvec, corners)
        worst[view.name] = float(coded_errors(bpy, scene, camera, board_to_world(corners), in_photo).max())
    print("line-up, worst corner per camera (px):", {k: round(v, 5) for k, v in worst.items()})
    assert max(worst.values()) < 0.01, worst


def test_on_the_sample_photos_the_board_sits_on_the_photographed_one(addon, opencv_calibration, sample_photos,
                                                                     tmp_path):
    from zhang_calib.detect import read_image
    from zhang_calib.detect.image_io import to_gray8

    cal = opencv_calibration
    scene = bpy.context.scene
    report = build_scene(scene, "samples", cal, sample_photos, plate_dir=tmp_path / "plates")
    world = board_to_world(np.column_stack([cal.board.object_points, np.zeros(54)]))
    shown, raw = [], []
    for view, camera in zip(cal.views, report.cameras):
        shown.append(corner_errors(bpy, scene, camera, world, (9, 6)))
        raw.append(corner_errors(bpy, scene, camera, world, (9, 6), to_gray8(read_image(sample_photos[view.name]))))
    shown, raw = np.concatenate(shown), np.concatenate(raw)
    figures = {name: (np.median(e), np.percentile(e, 95), e.max()) for name, e in (("undistorted", shown), ("raw", raw))}
    print("board vs photo through the view cameras, median / 95th percentile / max px: "
          + "; ".join(f"{name} background {m:.3f} / {p:.3f} / {x:.3f}" for name, (m, p, x) in figures.items()))
    # The undistorted photo leaves only the calibration's own residuals (RMS 0.2 px) and corner-finding
    # noise; the raw photo was off by the distortion itself.
    assert np.median(shown) < 0.2 and np.percentile(shown, 95) < 0.6
    assert np.median(raw) > 1.0 and np.percentile(raw, 95) > 5.0
