"""Build Scene's exact distortion: the overscan render camera and scene, and the ST-map (Map UV) paths
next to the Movie Distortion nodes, labelled apart.

The end-to-end check renders a "grid" through the overscan camera: a large plane on the board's plane
whose emission is its own world position (x, y), so every rendered pixel holds the world point it sees.
Cycles samples each pixel at its centre (pixel filter 0.01 px wide), so one sample is exact. As a user
would, the test renders the overscan scene (its EXR frames go next to the .blend), then the main scene,
whose compositor's redistort path reads those frames. Every plate pixel's world point is projected
through the calibrated lens model (distortion included): it must land back on that plate pixel, within
0.05 px everywhere, with no sample falling outside the overscanned render.
"""
from __future__ import annotations

import bpy
import numpy as np
import pytest

from projection_helpers import pixels_through_blender
from zhang_calib.blender.scene.build import build_scene
from zhang_calib.blender.scene.compositor import connect_output, find_distortion_nodes
from zhang_calib.blender.scene.node_tree import uses_node_groups
from zhang_calib.core.tools.blender_camera import board_to_world
from zhang_calib.core.lens.distortion import full_vector
from zhang_calib.core.tools.overscan import overscan_camera
from zhang_calib.core.lens.projection import project
from zhang_calib.core.tools.stmap import build_stmap, pixels_from_st
from zhang_calib.exchange.exr import read_exr


@pytest.fixture
def built(addon, opencv_calibration, sample_photos, tmp_path):
    scene = bpy.context.scene
    return scene, build_scene(scene, "exact", opencv_calibration, sample_photos, plate_dir=tmp_path / "plates")


def test_the_overscan_camera_is_the_overscanned_pinhole(built, opencv_calibration):
    scene, report = built
    cal = opencv_calibration
    oc = overscan_camera(cal, "auto")
    assert oc.size[0] > 1.1 * 640  # the sample lens has strong barrel distortion
    render = report.overscan_scene.render
    assert (render.resolution_x, render.resolution_y, render.resolution_percentage) == (*oc.size, 100)
    assert report.overscan_scene.camera == report.overscan
    assert report.overscan.name == "exact overscan" and report.collection in report.overscan.users_collection
    # The recipe: lens kept, sensor scaled by s, shift divided by s.
    plate, over = report.cameras[0].data, report.overscan.data
    s = oc.scale_x
    assert over.lens == pytest.approx(plate.lens, rel=1e-6)
    assert over.sensor_width == pytest.approx(plate.sensor_width * s, rel=1e-6)
    assert over.shift_x == pytest.approx(plate.shift_x / s, abs=1e-6)
    assert over.shift_y == pytest.approx(plate.shift_y / s, abs=1e-6)
    # Projected through Blender's own camera model at each view's frame, the board lands where the
    # overscanned pinhole K_o puts it (it follows the animated camera).
    corners = cal.board.object_points
    for view in cal.views[:3]:
        scene.frame_set(report.frames[view.name])
        got = pixels_through_blender(report.overscan_scene, report.overscan, board_to_world(corners))
        expected = project(oc.K, np.zeros(6), view.rvec, view.tvec, corners)
        assert np.abs(got - expected).max() < 0.01, view.name


def test_build_scene_labels_the_exact_paths_next_to_movie_distortion(built, opencv_calibration, sample_photos,
                                                                   tmp_path):
    scene, report = built
    tree = report.compositor.tree
    assert set(find_distortion_nodes(tree, "exact")) == {"UNDISTORT", "DISTORT"}  # still there
    frames = {n.label for n in tree.nodes if n.bl_idname == "NodeFrame"}
    assert any("Movie Distortion" in label for label in frames), frames
    w, h = report.compositor.render_size
    assert f"exact: EXACT distort render (ST map), {w}x{h} overscan" in frames, frames
    assert f"exact: EXACT undistort plate (ST map), ideal {w}x{h}" in frames, frames
    groups = [n for n in tree.nodes if n.bl_idname == "CompositorNodeGroup"]
    assert len(groups) == 2 and all(n.parent is not None and "EXACT" in n.parent.label for n in groups)
    # Until the overscan frames exist this scene's plain render drives the output (F12 is never empty);
    # the exact redistort path takes over once they do. Movie Distortion is the approximate one.
    out_kind = "NodeGroupOutput" if uses_node_groups() else "CompositorNodeComposite"
    output = next(n for n in tree.nodes if n.bl_idname == out_kind)
    assert output.inputs[0].links[0].from_node.name == "ZhangCalib exact plain render"
    assert report.compositor.output_from == "plain"
    assert connect_output(scene, "exact", exact=True) == "exact"
    assert output.inputs[0].links[0].from_node.name == "ZhangCalib exact stmap-redistort"
    source = tree.nodes["ZhangCalib exact stmap-redistort source"]
    assert source.bl_idname == "CompositorNodeImage" and source.image.source == "SEQUENCE"
    assert source.image.filepath == "//exact overscan/0001.exr"
    assert report.overscan_scene.render.filepath == "//exact overscan/"
    assert "'exact overscan render'" in source.label
    # Building again keeps one set of everything.
    count = len(tree.nodes)
    again = build_scene(scene, "exact", opencv_calibration, sample_photos, plate_dir=tmp_path / "plates")
    assert len(tree.nodes) == count and again.overscan == report.overscan
    assert len([s for s in bpy.data.scenes if s.get("zhang_calib") == "exact"]) == 1


def _position_plane(collection):
    """A 40 m square on the world's XY plane whose emission colour is its world position (x, y, 0)."""
    mesh = bpy.data.meshes.new("position plane")
    mesh.from_pydata([(-20, -20, 0), (20, -20, 0), (20, 20, 0), (-20, 20, 0)], [], [(0, 1, 2, 3)])
    material = bpy.data.materials.new("position")
    if not material.node_tree:  # 5.0 gives new materials a node tree (and deprecates use_nodes)
        material.use_nodes = True
    nodes, links = material.node_tree.nodes, material.node_tree.links
    nodes.clear()
    coordinates = nodes.new("ShaderNodeTexCoord")
    emission = nodes.new("ShaderNodeEmission")
    output = nodes.new("ShaderNodeOutputMaterial")
    links.new(coordinates.outputs["Object"], emission.inputs["Color"])
    links.new(emission.outputs["Emission"], output.inputs["Surface"])
    mesh.materials.append(material)
    obj = bpy.data.objects.new("position plane", mesh)
    collection.objects.link(obj)
    return obj


def _point_sampling_cycles(scene):
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 1
    scene.cycles.max_bounces = 0
    scene.cycles.use_denoising = False
    scene.cycles.filter_width = 0.01  # every sample at the pixel centre: the position there, exactly
    scene.render.threads_mode, scene.render.threads = "FIXED", 2
    scene.view_settings.view_transform = "Standard"


def test_exact_redistort_of_the_overscanned_render_reproduces_the_model(built, opencv_calibration, tmp_path):
    scene, report = built
    cal = opencv_calibration
    # Not the first view: the main scene stays at frame 1 while the overscan scene renders this view's
    # frame, so the overscan camera must follow the animated camera in its own scene's frame.
    view = cal.views[5]
    assert report.frames[view.name] == 6 and scene.frame_current == 1
    report.board.hide_render = True  # the plane below takes its place
    _position_plane(scene.collection)
    for s in (scene, report.overscan_scene):
        _point_sampling_cycles(s)
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "shot.blend"))  # "//" is now tmp_path
    frame = report.frames[view.name]
    # 1. The overscan render, as the user makes it: the overscan scene's animation, here one frame.
    overscan = report.overscan_scene
    overscan.render.image_settings.color_depth = "32"  # positions, not colours: full float
    overscan.frame_start = overscan.frame_end = frame
    bpy.ops.render.render(animation=True, scene=overscan.name)
    assert (tmp_path / "exact overscan" / f"{frame:04d}.exr").is_file()
    # 2. The main scene's compositor: only the redistort path to the output, no layers of its own. Render
    # Overscan Frames makes the same switch once it has rendered every frame (test_f12_after_build.py).
    tree = report.compositor.tree
    assert connect_output(scene, "exact", exact=True) == "exact"
    for node in [n for n in tree.nodes if n.bl_idname == "CompositorNodeRLayers"]:
        tree.nodes.remove(node)
    out_kind = "NodeGroupOutput" if uses_node_groups() else "CompositorNodeComposite"
    output = next(n for n in tree.nodes if n.bl_idname == out_kind)
    assert output.inputs[0].links[0].from_socket == report.compositor.redistort
    scene.frame_set(frame)
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    scene.render.filepath = str(tmp_path / "redistorted.exr")
    bpy.ops.render.render(write_still=True)
    out = read_exr(tmp_path / "redistorted.exr")

    W, H = cal.image_size
    assert out.shape[:2] == (H, W)
    world = np.column_stack([out[..., 0].ravel(), out[..., 1].ravel(), np.zeros(W * H)])
    board = board_to_world(world)  # T_world_board is a half turn: its own inverse
    seen_at = project(cal.K, full_vector(cal.model, cal.distortion), view.rvec, view.tvec, board)
    grid = np.stack(np.meshgrid(np.arange(W, dtype=float), np.arange(H, dtype=float)), axis=-1).reshape(-1, 2)
    error = np.hypot(*(seen_at - grid).T)
    print(f"Blender {bpy.app.version_string} exact redistort of the overscanned render: median "
          f"{np.median(error):.2e} px, max {error.max():.2e} px over all {W}x{H} plate pixels")
    assert error.max() < 0.05, (np.median(error), error.max())
    assert np.abs(out[..., 3] - 1).max() < 1e-4  # every plate pixel filled: nothing sampled off the render
    # The map itself: no valid sample lies outside the render's pixel centres.
    stmap = build_stmap(cal, "redistort", overscan_camera(cal, "auto"))
    assert stmap.valid.all()
    src = pixels_from_st(stmap.st, stmap.source_size)
    w_o, h_o = stmap.source_size
    assert src[..., 0].min() >= 0 and src[..., 0].max() <= w_o - 1
    assert src[..., 1].min() >= 0 and src[..., 1].max() <= h_o - 1
