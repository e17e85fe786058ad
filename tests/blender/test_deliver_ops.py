"""The deliverables' operators in Blender: import a calibration file, set a clip's camera at another
resolution, export calibration files and ST maps, and build the ST-map compositor path.

Clip cameras are checked by projecting rays through the camera read back from Blender's own
properties (whose pixel setters depend on the clip's size), against OpenCV's projection of the
calibrated camera scaled independently here.
"""
from __future__ import annotations

import cv2
import bpy
import numpy as np
import pytest

from zhang_calib.core.tools.blender_camera import ClipCameraSettings, calibration_from_clip_camera
from zhang_calib.core.tools.stmap import build_stmap
from zhang_calib.exchange.exr import read_exr
from zhang_calib.exchange.opencv_files import calibration_from_intrinsics, read_opencv, write_opencv

K = np.array([[532.8, 0.0, 342.5], [0.0, 532.9, 233.9], [0.0, 0.0, 1.0]])
DIST = {"k1": -0.2811, "k2": 0.0732, "p1": 0.00113, "p2": -0.000185, "k3": 0.0152}
CAL = calibration_from_intrinsics(K, (640, 480), "brown", DIST, rms_px=0.2)
D = np.array([DIST[n] for n in ("k1", "k2", "p1", "p2", "k3")])
RAYS = np.random.default_rng(4).uniform([-0.5, -0.4, 1.0], [0.5, 0.4, 1.0], (100, 3))


def project(K_, D_):
    return cv2.projectPoints(RAYS, np.zeros(3), np.zeros(3), K_, D_)[0].reshape(-1, 2)


@pytest.fixture
def imported(addon, tmp_path):
    path = tmp_path / "lens.yaml"
    write_opencv(CAL, path)
    assert bpy.ops.zhangcalib.import_calibration(filepath=str(path)) == {"FINISHED"}
    return path


def make_clip(tmp_path, size):
    path = tmp_path / f"plate_{size[0]}x{size[1]}.png"
    cv2.imwrite(str(path), np.full((size[1], size[0], 3), 128, np.uint8))
    return bpy.data.movieclips.load(str(path))


def clip_camera_from_blender(clip) -> tuple[np.ndarray, dict]:
    cam = clip.tracking.camera
    names = ("brown_k1", "brown_k2", "brown_k3", "brown_k4", "brown_p1", "brown_p2")
    settings = ClipCameraSettings(cam.focal_length_pixels, tuple(cam.principal_point_pixels), cam.pixel_aspect,
                                  cam.sensor_width, cam.distortion_model, {n: getattr(cam, n) for n in names})
    K_, model, dist = calibration_from_clip_camera(settings, tuple(clip.size))
    return K_, dist


def test_clip_at_half_resolution_gets_the_scaled_lens(imported, tmp_path):
    clip = make_clip(tmp_path, (320, 240))
    assert bpy.ops.zhangcalib.set_clip_camera(clip=clip.name) == {"FINISHED"}
    K_clip, dist = clip_camera_from_blender(clip)
    D_clip = np.array([dist[n] for n in ("k1", "k2", "p1", "p2", "k3")])
    # Blender keeps these in float32: 1e-6 relative, so 1e-3 px at this size.
    np.testing.assert_allclose(project(K_clip, D_clip), (project(K, D) + 0.5) / 2 - 0.5, atol=2e-3)
    assert clip.tracking.settings.refine_intrinsics_focal_length is False


def test_clip_of_another_shape_is_refused_unless_the_crop_is_given(imported, tmp_path):
    clip = make_clip(tmp_path, (320, 180))
    with pytest.raises(RuntimeError, match=r"320x180 \(16:9\).*640x480 \(4:3\).*crop"):
        bpy.ops.zhangcalib.set_clip_camera(clip=clip.name)
    deliver = bpy.context.scene.zhang_calib_deliver
    deliver.use_crop = True
    deliver.crop_x, deliver.crop_y, deliver.crop_width, deliver.crop_height = 0.0, 60.0, 640.0, 360.0
    assert bpy.ops.zhangcalib.set_clip_camera(clip=clip.name) == {"FINISHED"}
    K_clip, dist = clip_camera_from_blender(clip)
    D_clip = np.array([dist[n] for n in ("k1", "k2", "p1", "p2", "k3")])
    full = project(K, D)
    expected = np.column_stack([(full[:, 0] + 0.5) / 2 - 0.5, (full[:, 1] - 60 + 0.5) / 2 - 0.5])
    np.testing.assert_allclose(project(K_clip, D_clip), expected, atol=2e-3)


def test_export_calibration_and_stmap_from_blender(imported, tmp_path):
    scene = bpy.context.scene
    scene.zhang_calib_deliver.export_format = "opencv-json"
    assert bpy.ops.zhangcalib.export_calibration(filepath=str(tmp_path / "out.json")) == {"FINISHED"}
    back = read_opencv(tmp_path / "out.json")
    assert np.array_equal(back.K, K) and back.distortion == CAL.distortion

    scene.zhang_calib_deliver.direction = "redistort"
    scene.zhang_calib_deliver.overscan_auto = True
    assert bpy.ops.zhangcalib.export_stmap(filepath=str(tmp_path / "map.exr")) == {"FINISHED"}
    assert np.array_equal(read_exr(tmp_path / "map.exr"), build_stmap(CAL, "redistort", "auto").rgba())


def test_the_panel_exports_every_format_of_the_command_line_and_reads_them_back(addon, tmp_path):
    """The panel's format menu is the command line's table less the formats that can only refuse the
    lens (the command line's own refusal says which), and each format it offers is written by the
    panel's operator (a file picker, or a folder picker for COLMAP) and read back where it has a reader."""
    from conftest import SAMPLES

    from zhang_calib.blender import result_store
    from zhang_calib.blender.deliver_properties import EXPORT_ITEMS, chosen_format_refusal, offered_formats
    from zhang_calib.core.errors import InputError
    from zhang_calib.exchange.formats import FORMATS, save
    from zhang_calib.exchange.load import load_any

    assert [item[0] for item in EXPORT_ITEMS] == list(FORMATS)
    deliver = bpy.context.scene.zhang_calib_deliver
    assert offered_formats(bpy.context) == list(FORMATS)  # no calibration yet: all of them
    settings = bpy.context.scene.zhang_calib
    settings.pattern, settings.cols, settings.rows, settings.square = "chessboard", 9, 6, 0.025
    assert bpy.ops.zhangcalib.add_photos(directory=str(SAMPLES), whole_folder=True) == {"FINISHED"}
    assert bpy.ops.zhangcalib.detect() == {"FINISHED"} and bpy.ops.zhangcalib.calibrate() == {"FINISHED"}
    cal, _ = result_store.load_result(settings.name)
    assert cal.model == "radial2"
    refused = {}
    for fmt in FORMATS.values():
        if fmt.is_folder:
            continue
        try:
            save(cal, tmp_path / f"cli-{fmt.name}{fmt.suffixes[0]}", fmt.name)
        except InputError as error:
            refused[fmt.name] = str(error)
    assert set(refused) == {"3de-anamorphic4"}, refused
    offered = [name for name in FORMATS if name not in refused]
    assert offered_formats(bpy.context) == offered
    with pytest.raises(TypeError, match="3de-anamorphic4"):  # Blender's own check against the menu's items
        deliver.export_format = "3de-anamorphic4"
    for name in offered:
        fmt = FORMATS[name]
        deliver.export_format = fmt.name
        assert deliver.export_format == fmt.name
        if fmt.is_folder:
            assert not bpy.ops.zhangcalib.export_calibration.poll()
            folder = tmp_path / fmt.name
            folder.mkdir()
            assert bpy.ops.zhangcalib.export_calibration_folder(directory=str(folder) + "/") == {"FINISHED"}
            written = folder
            assert {p.name for p in folder.iterdir()} == {"cameras.txt", "images.txt", "points3D.txt"}
        else:
            assert not bpy.ops.zhangcalib.export_calibration_folder.poll()
            # A name without the format's suffix gets it.
            assert bpy.ops.zhangcalib.export_calibration(filepath=str(tmp_path / f"out-{fmt.name}")) == {"FINISHED"}
            written = tmp_path / f"out-{fmt.name}{fmt.suffixes[0]}"
            assert written.is_file(), fmt.name
        if fmt.reader is not None and fmt.name != "opencv-json":  # load_any reads a .json as ours
            back = load_any(written)
            np.testing.assert_allclose(back.K, cal.K, atol=1e-4, err_msg=fmt.name)
    # A format chosen for an earlier lens that this one does not fit: the panel's one line is the
    # command line's refusal, and the export refuses with it too.
    deliver.export_format_name = "3de-anamorphic4"
    assert chosen_format_refusal(bpy.context) == refused["3de-anamorphic4"]
    with pytest.raises(RuntimeError, match="3DE's anamorphic lens file holds our anamorphic models"):
        bpy.ops.zhangcalib.export_calibration(filepath=str(tmp_path / "stale.txt"))
    assert not (tmp_path / "stale.txt").exists()

    class Recorder:  # a stand-in layout that records the labels and operators drawn
        def __init__(self):
            self.texts, self.operators = [], []

        def __getattr__(self, name):
            def call(*args, **kwargs):
                if "text" in kwargs:
                    self.texts.append(kwargs["text"])
                if name == "operator":
                    self.operators.append(args[0])
                return self
            return call

    layout = Recorder()
    bpy.types.ZHANGCALIB_PT_deliver.draw(type("P", (), {"layout": layout})(), bpy.context)
    assert " ".join(layout.texts).count("3DE's anamorphic lens file holds our anamorphic models") == 1
    assert "zhangcalib.export_calibration" not in layout.operators


def test_the_stored_result_carries_the_fidelity_of_every_target(imported):
    from zhang_calib.blender import result_store
    from zhang_calib.exchange.fidelity import TARGETS

    rows = result_store.load_fidelity("Calibration")
    assert [r["target"] for r in rows] == list(TARGETS)
    by = {r["target"]: r for r in rows}
    assert by["blender-brown"]["badge"] == "exact" and by["blender-brown"]["frame"][1] < 1e-6
    assert by["blender-polynomial"]["badge"] == "lossy" and by["blender-polynomial"]["frame"][1] > 0.01
    assert by["opencv"]["trusted"] is None  # an imported lens: no views, no region the board covered


def test_import_refuses_a_fisheye_file(addon, tmp_path):
    fs = cv2.FileStorage(str(tmp_path / "fish.yaml"), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", 640)
    fs.write("image_height", 480)
    fs.write("camera_matrix", K)
    fs.write("distortion_coefficients", np.zeros((4, 1)))
    fs.write("distortion_model", "fisheye")
    fs.release()
    with pytest.raises(RuntimeError, match="'fisheye' camera model"):
        bpy.ops.zhangcalib.import_calibration(filepath=str(tmp_path / "fish.yaml"))


def test_stmap_compositor_operator_builds_the_map_uv_path(imported):
    bpy.context.scene.zhang_calib_deliver.direction = "redistort"
    assert bpy.ops.zhangcalib.stmap_compositor() == {"FINISHED"}
    scene = bpy.context.scene
    tree = scene.compositing_node_group if hasattr(scene, "compositing_node_group") else scene.node_tree
    kinds = [n.bl_idname for n in tree.nodes]
    (group,) = [n for n in tree.nodes if n.bl_idname == "CompositorNodeGroup"]
    inside = [n.bl_idname for n in group.node_tree.nodes]
    assert "CompositorNodeRLayers" in kinds and inside.count("CompositorNodeMapUV") in (1, 4)
    assert group.node_tree.name == "Calibration: exact redistort (ST map)"


def test_build_scene_from_an_imported_file(imported):
    """Import enables Build Scene without photos: the scene gets the lens as render settings."""
    assert bpy.ops.zhangcalib.build_scene() == {"FINISHED"}
    render = bpy.context.scene.render
    assert (render.resolution_x, render.resolution_y) == (640, 480)
