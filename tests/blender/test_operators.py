"""The operators in background mode through bpy.ops, on the sample photos (OpenCV's left01..13, 9x6).

Detect, Calibrate and Build Scene make the collection; running them again updates it (one collection,
the same objects); the user's own objects are untouched; Ctrl-Z-able operators are flagged UNDO.
The calibrated values are checked against OpenCV's calibrateCamera on the same photos
(tests/data/opencv-left/SOURCE.md: fx 532.784, fy 532.907, cx 342.363, cy 234.479, RMS 0.198) and
against the command line's calibration of them.
"""
import shutil
from pathlib import Path

import bpy
import numpy as np
import pytest

from conftest import SAMPLES
from projection_helpers import pixels_through_blender


def _setup(name="opencv-left"):
    settings = bpy.context.scene.zhang_calib
    settings.name = name
    settings.pattern = "chessboard"
    settings.cols, settings.rows, settings.square = 9, 6, 0.025
    assert bpy.ops.zhangcalib.add_photos(directory=str(SAMPLES), whole_folder=True) == {"FINISHED"}
    return settings


def _our_collections(name):
    return [c for c in bpy.data.collections if c.get("zhang_calib") == name]


def test_detect_calibrate_build_twice_gives_one_collection(addon, tmp_path):
    scene = bpy.context.scene
    user_cube = bpy.data.objects.new("my own empty", None)
    scene.collection.objects.link(user_cube)
    settings = _setup()
    settings.model = "brown"  # OpenCV's model, to compare with OpenCV's numbers
    assert len(settings.photos) == 12

    assert bpy.ops.zhangcalib.detect() == {"FINISHED"}
    assert all(p.status == "DETECTED" and p.point_count == 54 for p in settings.photos)
    assert [p.view_name for p in settings.photos] == [Path(p.filepath).name for p in settings.photos]
    assert bpy.ops.zhangcalib.calibrate() == {"FINISHED"}
    assert all(p.rms_px > 0 for p in settings.photos)
    assert bpy.ops.zhangcalib.build_scene() == {"FINISHED"}

    (collection,) = _our_collections("opencv-left")
    names = sorted(o.name for o in collection.objects)
    assert names[:12] == sorted(f"left{n:02d}" for n in (1, 2, 3, 4, 5, 6, 7, 8, 9, 11, 12, 13))
    first_ids = {o.name: o.as_pointer() for o in collection.objects}
    objects_before = len(bpy.data.objects)

    assert bpy.ops.zhangcalib.build_scene() == {"FINISHED"}
    assert bpy.ops.zhangcalib.do_all() == {"FINISHED"}
    (again,) = _our_collections("opencv-left")
    assert again == collection
    assert {o.name: o.as_pointer() for o in again.objects} == first_ids  # updated in place
    assert len(bpy.data.objects) == objects_before
    assert "my own empty" in bpy.data.objects and user_cube.users_collection == (scene.collection,)

    # The result is stored in the .blend as JSON and matches OpenCV on the same photos.
    from zhang_calib.blender import result_store

    cal, photos = result_store.load_result("opencv-left")
    assert len(photos) == 12
    np.testing.assert_allclose([cal.fx, cal.fy, cal.cx, cal.cy], [532.784, 532.907, 342.363, 234.479], atol=1.0)
    # The RMS is the command line's on the same photos and options (its refined corners fit better than
    # OpenCV's cornerSubPix ones, whose RMS is 0.198).
    from zhang_calib.cli import main
    from zhang_calib.core.io import load_calibration

    assert main(["calibrate", str(SAMPLES), "--pattern", "chessboard", "--cols", "9", "--rows", "6",
                 "--square", "25mm", "--model", "brown", "--no-cache", "-o", str(tmp_path / "cli.json")]) == 0
    cli = load_calibration(tmp_path / "cli.json")
    assert cal.rms_px == pytest.approx(cli.rms_px, abs=1e-6) and cal.rms_px < 0.198
    np.testing.assert_allclose(cal.K, cli.K, atol=1e-6)

    # The Results panel shows the stored values (drawn with a recording stand-in layout).
    class Recorder:
        def __init__(self):
            self.texts = []

        def __getattr__(self, name):
            def call(*args, **kwargs):
                if "text" in kwargs:
                    self.texts.append(kwargs["text"])
                return self
            return call

    layout = Recorder()
    bpy.types.ZHANGCALIB_PT_results.draw(type("P", (), {"layout": layout})(), bpy.context)
    assert f"RMS {cal.rms_px:.3f} px, 12 photos" in layout.texts, layout.texts
    assert "Lens model: Brown" in layout.texts  # the model's name, not its id
    assert f"Focal length {cal.fx * 36 / 640:.2f} mm (36 mm sensor)" in " ".join(layout.texts)
    assert f"{cal.fx:.3f} px" in layout.texts  # units on every number

    # Every view camera projects the board where the calibrated pinhole does.
    from zhang_calib.core.tools.blender_camera import board_to_world
    from zhang_calib.core.lens.projection import project

    corners = np.column_stack([cal.board.object_points, np.zeros(54)])
    for view in cal.views:
        obj = next(o for o in collection.objects if o.get("zhang_calib_view") == view.name)
        got = pixels_through_blender(scene, obj, board_to_world(corners))
        assert np.abs(got - project(cal.K, np.zeros(6), view.rvec, view.tvec, corners)).max() < 0.01


def test_build_scene_from_the_stored_result_after_save_and_reload(addon, tmp_path):
    settings = _setup("reload")
    assert bpy.ops.zhangcalib.do_all() == {"FINISHED"}
    path = tmp_path / "shot.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.open_mainfile(filepath=str(path))
    assert "reload.calibration.json" in bpy.data.texts
    for obj in list(_our_collections("reload")[0].objects):
        bpy.data.objects.remove(obj)
    assert bpy.context.scene.zhang_calib.name == "reload"
    assert bpy.ops.zhangcalib.build_scene() == {"FINISHED"}
    # 12 views, the animated camera and the overscan render camera
    assert len([o for o in _our_collections("reload")[0].objects if o.type == "CAMERA"]) == 14


def test_photos_of_one_name_in_two_folders_are_two_views(addon, tmp_path, monkeypatch):
    """Two folders of six photos, three file names in both: twelve views, each found again by its one
    name in the calibration, the photo list, Show Detection and the built cameras."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    photos = sorted(SAMPLES.glob("*.jpg"))
    for folder, chosen, names in (("a", photos[:6], [p.name for p in photos[:6]]),
                                  ("b", photos[6:], ["left01.jpg", "left02.jpg", "left03.jpg", "x1.jpg", "x2.jpg",
                                                     "x3.jpg"])):
        (tmp_path / folder).mkdir()
        for source, name in zip(chosen, names):
            shutil.copy(source, tmp_path / folder / name)
    settings = bpy.context.scene.zhang_calib
    settings.name = "two folders"
    settings.cols, settings.rows, settings.square = 9, 6, 0.025
    for folder in ("a", "b"):
        assert bpy.ops.zhangcalib.add_photos(directory=str(tmp_path / folder), whole_folder=True) == {"FINISHED"}
    assert bpy.ops.zhangcalib.detect() == {"FINISHED"}
    names = [p.view_name for p in settings.photos]
    assert len(set(names)) == 12 and {"a/left01.jpg", "b/left01.jpg", "left04.jpg", "x1.jpg"} <= set(names)
    assert bpy.ops.zhangcalib.calibrate() == {"FINISHED"}
    from zhang_calib.blender import result_store

    cal, paths = result_store.load_result("two folders")
    assert len(cal.views) == 12 and sorted(v.name for v in cal.views) == sorted(names)
    assert all(p.rms_px > 0 for p in settings.photos)
    assert paths["b/left01.jpg"] == str(tmp_path / "b" / "left01.jpg")
    settings.photos_index = names.index("b/left01.jpg")
    assert bpy.ops.zhangcalib.show_detection() == {"FINISHED"}
    assert "two folders check: b/left01.jpg" in bpy.data.images
    assert bpy.ops.zhangcalib.build_scene() == {"FINISHED"}
    cameras = {o["zhang_calib_view"]: o.name for o in _our_collections("two folders")[0].objects
               if "zhang_calib_view" in o}
    assert set(cameras) == set(names)
    assert cameras["a/left01.jpg"] == "a/left01" and cameras["b/left01.jpg"] == "b/left01" and cameras["x1.jpg"] == "x1"


def test_operators_refuse_bad_input_with_a_sentence(addon, tmp_path):
    settings = bpy.context.scene.zhang_calib
    settings.name = "bad"
    with pytest.raises(RuntimeError, match="no photos to use"):
        bpy.ops.zhangcalib.detect()
    with pytest.raises(RuntimeError, match="no calibration named"):
        bpy.ops.zhangcalib.build_scene()
    with pytest.raises(RuntimeError, match="holds no photos"):
        bpy.ops.zhangcalib.add_photos(directory=str(tmp_path), whole_folder=True)
    _setup("bad")
    settings.cols, settings.rows = 11, 8  # the photos show 9 x 6
    with pytest.raises(RuntimeError, match="found in none"):
        bpy.ops.zhangcalib.detect()
    assert all(p.status == "NOT_DETECTED" and p.message for p in settings.photos)


def test_scene_operators_are_undoable(addon):
    for op in (bpy.types.ZHANGCALIB_OT_build_scene, bpy.types.ZHANGCALIB_OT_calibrate, bpy.types.ZHANGCALIB_OT_do_all):
        assert {"REGISTER", "UNDO"} <= set(op.bl_options)


def test_show_detection_draws_the_marks_and_steps_through_the_photos(addon):
    from clip_probe import image_rgb

    from zhang_calib.blender import result_store

    settings = _setup("check")
    assert bpy.ops.zhangcalib.do_all() == {"FINISHED"}
    settings.photos_index = 0
    assert bpy.ops.zhangcalib.show_detection() == {"FINISHED"}
    image = bpy.data.images["check check: left01.jpg"]
    assert image["zhang_calib_check"] == "detection"  # the Image Editor's header then offers Previous/Next
    rgb = image_rgb(image)
    obs, _, _ = result_store.load_observations("check")
    for u, v in obs.views[0].image_points[20:30]:  # the detected cross's arm, 5 px right: green
        r, g, b = rgb[int(round(v)), int(round(u)) + 5]
        assert g > 0.6 and r < 0.5 and b < 0.5
    # (the legend and the shading are checked on a drawing of known content: test_detection_overlay.py)

    # Next and Previous step through the detected photos, wrapping at the ends.
    assert bpy.ops.zhangcalib.show_detection(step=1) == {"FINISHED"}
    assert settings.photos_index == 1 and "check check: left02.jpg" in bpy.data.images
    settings.photos_index = 0
    assert bpy.ops.zhangcalib.show_detection(step=-1) == {"FINISHED"}
    assert settings.photos_index == len(settings.photos) - 1


def test_build_scene_without_board_points_skips_the_board(addon, opencv_calibration):
    from dataclasses import replace

    from zhang_calib.blender.scene.build import build_scene
    from zhang_calib.core.types import Board

    cal = replace(opencv_calibration, board=Board(np.zeros((0, 2))))
    report = build_scene(bpy.context.scene, "boardless", cal, {})
    assert report.board is None and len(report.cameras) == 12
    assert any("no board points" in w for w in report.warnings)
