"""Blender shows the photos detection measured: upright (EXIF applied) and, in the clip, every photo.

Checked on what Blender itself reads: a background image's pixels, the Show Detection image, and the
movie clip's frames rendered through the compositor (clip_probe.py), against detection's own reader
(`detect.read_image`). The photos' folders must be left exactly as they were.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import struct
from pathlib import Path

import bpy
import cv2
import numpy as np
import pytest

from clip_probe import clip_frame, displayed_rgb, image_rgb
from conftest import SAMPLES
from zhang_calib.blender.scene import plates
from zhang_calib.core.errors import InputError
from zhang_calib.core.rotation import rodrigues_to_matrix


def jpeg_with_orientation(jpeg: bytes, orientation: int) -> bytes:
    """A JPEG with an APP1 Exif block holding only IFD0's Orientation tag (what phones write)."""
    entry = struct.pack("<HHIHH", 0x0112, 3, 1, orientation, 0)
    tiff = b"II*\x00" + struct.pack("<I", 8) + struct.pack("<H", 1) + entry + struct.pack("<I", 0)
    body = b"Exif\x00\x00" + tiff
    return jpeg[:2] + b"\xff\xe1" + struct.pack(">H", len(body) + 2) + body + jpeg[2:]


def folder_state(folder) -> dict:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())}


@pytest.fixture
def phone_folder(tmp_path):
    """left01..03 as they are, and left04 stored sideways with EXIF "rotate 90 CW" (orientation 6), so
    it is displayed (and detected) as the upright left04."""
    folder = tmp_path / "phone"
    folder.mkdir()
    for i in (1, 2, 3):
        shutil.copy(SAMPLES / f"left0{i}.jpg", folder)
    upright = cv2.imread(str(SAMPLES / "left04.jpg"))
    ok, stored = cv2.imencode(".jpg", cv2.rotate(upright, cv2.ROTATE_90_COUNTERCLOCKWISE),
                              [cv2.IMWRITE_JPEG_QUALITY, 98])
    (folder / "left04.jpg").write_bytes(jpeg_with_orientation(stored.tobytes(), 6))
    return folder


def test_a_rotated_photo_is_shown_upright_everywhere(addon, phone_folder, tmp_path):
    before = folder_state(phone_folder)
    rotated = phone_folder / "left04.jpg"
    # The problem: Blender's loader ignores EXIF and shows the stored, sideways pixels.
    raw = bpy.data.images.load(str(rotated))
    assert tuple(raw.size) == (480, 640)
    bpy.data.images.remove(raw)

    settings = bpy.context.scene.zhang_calib
    settings.name = "phone"
    settings.pattern = "chessboard"
    settings.cols, settings.rows, settings.square = 9, 6, 0.025
    assert bpy.ops.zhangcalib.add_photos(directory=str(phone_folder), whole_folder=True) == {"FINISHED"}
    assert bpy.ops.zhangcalib.do_all() == {"FINISHED"}
    upright = displayed_rgb(rotated)
    assert upright.shape == (480, 640, 3)

    # The camera's background is the upright picture undistorted with the lens, exactly (a lossless PNG
    # of our remap; tests/blender/test_undistorted_backgrounds.py checks the remap's geometry).
    from zhang_calib.blender import result_store
    from zhang_calib.blender.scene.undistorted_photos import undistort_map, undistort_picture
    from zhang_calib.detect import read_image

    cal, _ = result_store.load_result("phone")
    camera = bpy.data.objects["left04"]
    background = camera.data.background_images[0].image
    assert tuple(background.size) == (640, 480)
    expected = undistort_picture(read_image(rotated), undistort_map(cal))[..., ::-1] / 255.0
    assert np.abs(image_rgb(background) - expected).max() < 1e-6

    # Show Detection draws on the upright picture, its marks on the detected corners.
    settings.photos_index = [p.filepath.endswith("left04.jpg") for p in settings.photos].index(True)
    assert bpy.ops.zhangcalib.show_detection() == {"FINISHED"}
    check = bpy.data.images["phone check: left04.jpg"]
    assert tuple(check.size) == (640, 480)
    obs, _, _ = result_store.load_observations("phone")
    view = next(v for v in obs.views if v.name == "left04.jpg")
    rgb = image_rgb(check)
    for u, v in view.image_points[:5]:  # the detected cross's arm, 5 px right of the corner: green
        r, g, b = rgb[int(round(v)), int(round(u)) + 5]
        assert g > 0.6 and r < 0.5 and b < 0.5, (u, v, rgb[int(round(v)), int(round(u)) + 5])
    from zhang_calib.blender.detection_overlay import UNTRUSTED
    from zhang_calib.blender.scene.clip_lens import trusted_region

    # Away from every mark and arrow, below the legend, and off the trusted region's drawn border, the
    # rest is the upright photo: as it is where the lens is trusted, shaded with the tint where it is not
    # (four photos trust only a small part of the frame).
    far = np.ones((480, 640), bool)
    rows, cols = np.mgrid[0:480, 0:640]
    for u, v in view.image_points:
        far &= (rows - v) ** 2 + (cols - u) ** 2 > 40 ** 2
    far[:120, :] = False
    far[-3:, :] = far[:, :3] = far[:, -3:] = False  # the border is drawn round the frame's edge too
    trusted = trusted_region(cal)
    kernel = np.ones((7, 7), np.uint8)
    inside = far & cv2.erode(trusted.astype(np.uint8), kernel).astype(bool)
    outside = far & cv2.erode((~trusted).astype(np.uint8), kernel).astype(bool)
    assert inside.sum() + outside.sum() > 50_000
    assert np.abs(rgb[inside] - upright[inside]).max(initial=0) < 1e-6
    tint = np.array(UNTRUSTED, np.float64)[::-1]  # BGR to RGB
    shaded = (0.55 * np.round(upright * 255) + 0.45 * tint).astype(np.uint8) / 255.0
    assert np.abs(rgb[outside] - shaded[outside]).max() < 1e-6

    # The movie clip shows it upright at its frame (4), the others at theirs.
    clip = bpy.data.movieclips["phone photos"]
    assert tuple(clip.size) == (640, 480) and clip.frame_duration == 4
    for frame, name in ((1, "left01.jpg"), (4, "left04.jpg")):
        seen = clip_frame(clip, frame, tmp_path / f"frame{frame}.exr")
        assert np.abs(seen - displayed_rgb(phone_folder / name)).mean() < 1.0 / 255, frame

    assert folder_state(phone_folder) == before  # nothing written next to the photos, nothing changed


def test_the_clip_covers_every_photo_across_a_missing_number(addon, opencv_calibration, sample_photos, tmp_path):
    from zhang_calib.blender.scene.build import build_scene

    before = folder_state(SAMPLES)
    scene = bpy.context.scene
    report = build_scene(scene, "gaps", opencv_calibration, sample_photos, plate_dir=tmp_path / "plates")
    # OpenCV's samples skip left10: frames keep the file numbers, and frame 10 holds left09.
    assert report.frames["left09.jpg"] == 9 and report.frames["left11.jpg"] == 11
    assert report.clip.frame_duration == 13 and (scene.frame_start, scene.frame_end) == (1, 13)
    shown = {9: "left09.jpg", 10: "left09.jpg", 11: "left11.jpg", 13: "left13.jpg"}
    poses = {v.name: v for v in opencv_calibration.views}
    for frame, name in shown.items():
        seen = clip_frame(report.clip, frame, tmp_path / f"frame{frame}.exr")
        errors = {n: np.abs(seen - displayed_rgb(SAMPLES / n)).mean() for n in set(shown.values())}
        assert errors[name] < 1.0 / 255 and min(e for n, e in errors.items() if n != name) > 10 * errors[name]
        # The animated camera shows the same view's pose at that frame.
        scene.frame_set(frame)
        view = poses[name]
        centre = np.array(report.animated.matrix_world.translation)
        expected = -rodrigues_to_matrix(view.rvec).T @ view.tvec
        np.testing.assert_allclose(centre, expected * [1, -1, -1], atol=1e-5)
    assert folder_state(SAMPLES) == before


def test_photos_without_numbers_play_in_photo_order(addon, opencv_calibration, tmp_path):
    from dataclasses import replace

    from zhang_calib.blender.scene.build import build_scene

    folder = tmp_path / "named"
    folder.mkdir()
    views = []
    for view, name in zip(opencv_calibration.views[:3], ("kitchen.jpg", "attic.jpg", "garden.jpg")):
        shutil.copy(SAMPLES / view.name, folder / name)
        views.append(replace(view, name=name))
    cal = replace(opencv_calibration, views=views)
    report = build_scene(bpy.context.scene, "named", cal, {v.name: str(folder / v.name) for v in views},
                         plate_dir=tmp_path / "plates")
    assert report.frames == {"kitchen.jpg": 1, "attic.jpg": 2, "garden.jpg": 3}
    assert report.clip.frame_duration == 3
    seen = clip_frame(report.clip, 2, tmp_path / "frame2.exr")
    assert np.abs(seen - displayed_rgb(folder / "attic.jpg")).mean() < 1.0 / 255
    assert sorted(p.name for p in folder.iterdir()) == ["attic.jpg", "garden.jpg", "kitchen.jpg"]


def test_frame_files_hold_the_previous_photo():
    assert plates.frame_files({1: "a", 2: "b", 5: "e"}) == ["a", "b", "b", "b", "e"]
    assert plates.frame_files({3: "c", 4: "d"}) == ["c", "c", "c", "d"]
    with pytest.raises(InputError, match="at least one photo"):
        plates.frame_files({})


def test_a_consecutive_upright_sequence_is_used_as_it_is(tmp_path):
    files = []
    for i in (7, 8, 9):
        path = tmp_path / f"shot{i:03d}.png"
        path.write_bytes(b"x")
        files.append(str(path))
    assert plates.clip_first_file("s", dict(enumerate(files, 1)), tmp_path / "plates") == files[0]
    assert not (tmp_path / "plates").exists()
    # Mixed digit counts are not one sequence for Blender: a sequence of our own is made.
    odd = tmp_path / "shot10.png"
    odd.write_bytes(b"x")
    first = plates.clip_first_file("s", {1: files[2], 2: str(odd)}, tmp_path / "plates")
    assert first.endswith("frame_0001.png") and (tmp_path / "plates") in Path(first).parents
    assert os.path.realpath(first) == files[2]  # a link to the photo, not a copy of it
