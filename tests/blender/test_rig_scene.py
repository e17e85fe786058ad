"""Build Scene for a rig (blender/scene/rig.py), in bpy 5.0 and 4.2: every camera under every instant's
empty projects the board where the rig's calibration does (through Blender's own camera model, to
0.01 px); Blender's stereo 3D is set for a pair; each camera has its own background; rebuilding keeps
the rig in place and another build never replaces it."""
import bpy
import cv2
import numpy as np
import pytest

from projection_helpers import pixels_through_blender
from zhang_calib.blender.scene.build import build_scene
from zhang_calib.blender.scene.cameras import apply_render_settings, camera_settings
from zhang_calib.blender.scene.rig import build_rig, rig_text_name
from zhang_calib.core.lens.projection import project
from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.rig.record import pose_matrix, pose_vectors
from zhang_calib.core.rig.synthetic import fisheye, pinhole, rig_scene
from zhang_calib.core.solve.rig import calibrate_rig
from zhang_calib.core.tools.blender_camera import board_to_world


def make_rig(right_size=(640, 480), right_fisheye=False):
    right = (fisheye("right", image_size=right_size, fov_deg=150, rvec=(0.0, -0.05, 0.0), tvec=(-0.12, 0.0, 0.0))
             if right_fisheye else
             pinhole("right", image_size=right_size, f=500.0 * right_size[0] / 640, rvec=(0.02, -0.05, 0.01),
                     tvec=(-0.12, 0.002, 0.001)))
    truth = [pinhole("left", image_size=(640, 480), f=500.0), right]
    cameras, _ = rig_scene(truth, 6, np.random.default_rng(11), noise_px=0.3, pitch=0.04, distance_m=(0.6, 1.1))
    options = [CalibrationOptions(model="brown"), CalibrationOptions(model="fisheye" if right_fisheye else "brown")]
    return calibrate_rig(cameras, options)


@pytest.fixture(scope="module")
def rig():
    return make_rig()


def photos_for(rig, folder):
    """A grey picture of the right size for every view, as each camera's photo."""
    photos = {}
    for camera in rig.cameras:
        w, h = camera.calibration.image_size
        photos[camera.name] = {}
        for view in camera.calibration.views:
            path = folder / camera.name / view.name
            path.parent.mkdir(parents=True, exist_ok=True)
            cv2.imwrite(str(path), np.full((h, w), 120, np.uint8))
            photos[camera.name][view.name] = str(path)
    return photos


def worst_projection_px(scene, rig, report):
    board = rig.reference.calibration.board.object_points
    world = board_to_world(board)
    worst = 0.0
    for instant in rig.instants:
        for camera in rig.cameras:
            obj = report.cameras[instant.name][camera.name]
            cal = camera.calibration
            # Blender's resolution and pixel aspect are the scene's: each camera is looked through at its own.
            apply_render_settings(scene, camera_settings(cal, 36.0, "AUTO"))
            T = pose_matrix(camera.rvec, camera.tvec) @ pose_matrix(instant.rvec, instant.tvec)
            ours = project(cal.K, np.zeros(6), *pose_vectors(T), board)  # the pinhole the camera is
            theirs = pixels_through_blender(scene, obj, world)
            worst = max(worst, float(np.abs(theirs - ours).max()))
    return worst


def test_every_camera_at_every_instant_projects_the_board_like_the_rig(rig, tmp_path):
    scene = bpy.context.scene
    report = build_rig(scene, "stereo", rig, photos_for(rig, tmp_path), plate_dir=tmp_path / "plates")
    assert set(report.instants) == {i.name for i in rig.instants}
    for instant in rig.instants:
        empty = report.instants[instant.name]
        assert empty.type == "EMPTY" and empty.name == f"stereo {instant.name}"
        assert {o.name for o in empty.children} == {f"stereo {instant.name}_L", f"stereo {instant.name}_R"}
    bpy.context.view_layer.update()
    assert worst_projection_px(scene, rig, report) < 0.01


def test_a_pair_gets_blenders_stereo_3d(rig, tmp_path):
    scene = bpy.context.scene
    scene.frame_current = 113  # a frame outside the rig's instants: the build goes to the first
    report = build_rig(scene, "stereo", rig, {}, plate_dir=tmp_path)
    assert scene.frame_current == 1
    render = scene.render
    assert render.use_multiview and render.views_format == "MULTIVIEW"
    assert render.views["left"].camera_suffix == "_L" and render.views["right"].camera_suffix == "_R"
    assert render.views["left"].use and render.views["right"].use
    left, right = report.animated_cameras["left"], report.animated_cameras["right"]
    assert (left.name, right.name) == ("stereo_L", "stereo_R") and scene.camera == left
    baseline = float(np.linalg.norm(rig.cameras[1].centre))
    assert left.data.stereo.interocular_distance == pytest.approx(baseline, rel=1e-6)
    assert report.stereo[:2] == ("left", "right")
    # The right eye sits to the right of the left one, in the left camera's own axes (x right).
    bpy.context.view_layer.update()
    offset = left.matrix_world.inverted() @ right.matrix_world.translation
    assert offset.x == pytest.approx(baseline, rel=0.05) and offset.x > 0
    # The animated rig is keyed at every instant, the scene's range over them.
    assert (scene.frame_start, scene.frame_end) == (1, len(rig.instants))
    scene.frame_set(3)
    bpy.context.view_layer.update()
    third = report.cameras[rig.instants[2].name]["left"]
    assert np.allclose(np.array(left.matrix_world), np.array(third.matrix_world), atol=1e-5)


def test_each_camera_has_its_own_undistorted_background(rig, tmp_path):
    scene = bpy.context.scene
    report = build_rig(scene, "stereo", rig, photos_for(rig, tmp_path), plate_dir=tmp_path / "plates")
    instant = rig.instants[0]
    images = set()
    for camera in rig.cameras:
        obj = report.cameras[instant.name][camera.name]
        (background,) = obj.data.background_images
        assert obj.data.show_background_images and "undistorted" in background.image.filepath
        images.add(background.image.filepath)
    assert len(images) == 2
    # The cameras' pixel aspects differ (fy/fx 1.002 each, calibrated apart): the scene holds one, said.
    assert [w for w in report.warnings if "pixel aspect" not in w] == []


def test_rebuilding_keeps_the_rig_in_place_and_nothing_replaces_it(rig, tmp_path):
    scene = bpy.context.scene
    first = build_rig(scene, "stereo", rig, {}, plate_dir=tmp_path)
    names = sorted(o.name for o in bpy.data.objects)
    pointers = {o.name: o.as_pointer() for o in bpy.data.objects}
    build_rig(scene, "stereo", rig, {}, plate_dir=tmp_path)
    assert sorted(o.name for o in bpy.data.objects) == names
    assert {o.name: o.as_pointer() for o in bpy.data.objects} == pointers
    # Another rig, and one camera of it built alone, go beside it.
    build_rig(scene, "second", rig, {}, plate_dir=tmp_path)
    build_scene(scene, "stereo.right", rig.cameras[1].calibration, {}, plate_dir=tmp_path)
    assert set(names) <= {o.name for o in bpy.data.objects}
    assert {"stereo", "second", "stereo.right"} <= {c.name for c in bpy.data.collections}
    assert rig_text_name("stereo") in bpy.data.texts and rig_text_name("second") in bpy.data.texts
    assert all(o.users_collection[0].name == "stereo" for o in first.collection.objects)


def test_mixed_sizes_and_a_fisheye_member(tmp_path):
    rig = make_rig(right_size=(800, 600), right_fisheye=True)
    scene = bpy.context.scene
    report = build_rig(scene, "mixed", rig, {}, plate_dir=tmp_path)
    assert any("the scene renders at 640 x 480 px, left's size; right is 800 x 600" in w for w in report.warnings)
    fish = report.cameras[rig.instants[0].name]["right"]
    assert fish.data.type == "PANO" and report.animated_cameras["right"].data.type == "PANO"
    assert report.cameras[rig.instants[0].name]["left"].data.type == "PERSP"


def test_build_rig_from_a_file_then_rebuild_it_from_the_blend(addon, rig, tmp_path):
    from test_panels import draw
    from zhang_calib.core.rig.rig_file import save_rig

    save_rig(rig, tmp_path / "pair.json")
    assert bpy.ops.zhangcalib.build_rig(filepath=str(tmp_path / "pair.json")) == {"FINISHED"}
    assert "pair 01_L" in bpy.data.objects and bpy.context.scene.render.use_multiview
    bpy.data.objects.remove(bpy.data.objects["pair 01_R"])
    assert bpy.ops.zhangcalib.build_rig(name="pair") == {"FINISHED"}  # from the text kept in the .blend
    assert "pair 01_R" in bpy.data.objects
    shown = draw("ZHANGCALIB_PT_rig")
    assert "zhangcalib.build_rig" in shown.operators
    shown_text = " ".join(shown.texts)  # long lines wrap at spaces
    assert "pair: 2 cameras" in shown_text and "left: brown, 640x480" in shown_text and "the reference" in shown_text
    assert "right: brown, 640x480" in shown_text and " mm from left, turned " in shown_text
    assert "epipolar left-right: " in shown_text


def test_an_anamorphic_pair_is_told_to_hold_one_squeeze(tmp_path):
    """An anamorphic lens's pixel aspect is its squeeze: two calibrated apart differ a little, and the
    hint is one squeeze for both, not --fix-aspect (which the anamorphic model refuses)."""
    from zhang_calib.core.lens.distortion import FULL_ORDER
    from zhang_calib.core.rig.synthetic import TrueCamera

    def anamorphic(name, rvec=(0.0, 0.0, 0.0), tvec=(0.0, 0.0, 0.0)):
        K = np.array([[600.0 / 1.5, 0.0, 480.0], [0.0, 600.0, 270.0], [0.0, 0.0, 1.0]])
        full = np.zeros(len(FULL_ORDER))
        full[FULL_ORDER.index("cx02")], full[FULL_ORDER.index("squeeze")] = -0.03, 1.5
        return TrueCamera(name, "anamorphic4", (960, 540), K, full, np.array(rvec, float), np.array(tvec, float))

    truth = [anamorphic("left"), anamorphic("right", rvec=(0.0, -0.05, 0.0), tvec=(-0.12, 0.0, 0.0))]
    cameras, _ = rig_scene(truth, 12, np.random.default_rng(5), noise_px=0.3, pitch=0.04, distance_m=(0.6, 1.1))
    rig = calibrate_rig(cameras, CalibrationOptions(model="anamorphic4"))
    report = build_rig(bpy.context.scene, "anamorphic", rig, {}, plate_dir=tmp_path)
    aspect = [w for w in report.warnings if "pixel aspect" in w]
    assert len(aspect) == 1 and "--fix squeeze=S for one squeeze in every camera" in aspect[0], report.warnings
    assert "--fix-aspect" not in aspect[0]
