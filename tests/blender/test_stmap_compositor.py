"""Our ST-map path through Blender's compositor is exact; Blender's Movie Distortion node is measured
next to it, so docs/stmaps.md can state both.

The "grid" fed through the compositor is a coordinate ramp: R = u and G = v, the pixel's own position
(OpenCV centres, y down). Bilinear interpolation reproduces a linear ramp exactly, so every output pixel
holds, to float32 precision, the source position the node sampled: a dense grid of displacement
measurements, compared with where our model says the sample should come from. Pixels whose sample lies
within 1.5 px of the source border are left out (the interpolation needs its neighbours).

Both paths are run in the tested Blender versions (bpy 5.0.1 and 4.2 LTS). The figures are written to
out/stmap-compositor-<version>.json as well as asserted.
"""
from __future__ import annotations

import json
from pathlib import Path

import bpy
import numpy as np
import pytest

from conftest import compositor_result
from zhang_calib.blender.scene.movie_clip import apply_clip_camera
from zhang_calib.blender.scene.node_tree import uses_node_groups
from zhang_calib.blender.scene.stmap_images import load_stmap_image
from zhang_calib.blender.scene.stmap_nodes import build_stmap_compositor
from zhang_calib.core.tools.blender_camera import clip_camera_from_calibration
from zhang_calib.core.lens.distortion import full_vector
from zhang_calib.core.tools.stmap import build_stmap
from zhang_calib.core.lens.undistort import distort_pixels, undistort_pixels
from zhang_calib.exchange.exr import write_exr
from zhang_calib.exchange.opencv_files import calibration_from_intrinsics

REPO = Path(__file__).resolve().parents[2]
VERSION = ".".join(map(str, bpy.app.version[:2]))
W, H = 640, 480
# The OpenCV sample camera (barrel, about 1.2 overscan), with a little of every term.
K = np.array([[532.8, 0.0, 342.5], [0.0, 532.9, 233.9], [0.0, 0.0, 1.0]])
DIST = {"k1": -0.2811, "k2": 0.0732, "p1": 0.00113, "p2": -0.000185, "k3": 0.0152}
CAL = calibration_from_intrinsics(K, (W, H), "brown", DIST)
FULL = full_vector("brown", DIST)
RECORD: dict[str, dict] = {}


def ramp_image(tmp_path, size, name):
    w, h = size
    rows, cols = np.mgrid[0:h, 0:w].astype(np.float32)
    path = tmp_path / f"{name}.exr"
    write_exr(path, np.dstack([cols, rows, np.zeros_like(cols), np.ones_like(cols)]))
    return str(path)


def empty_compositor(scene):
    """4.x gives a new node tree Render Layers and Composite nodes; a Render Layers node would make the
    render need a camera and a scene, which this test does not have."""
    if not uses_node_groups():
        scene.use_nodes = True
        scene.node_tree.nodes.clear()


def render(scene, size, path):
    """Run the compositor (no Render Layers node, so nothing is rendered) and read the result."""
    scene.render.resolution_x, scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    return compositor_result(scene, path)


def displacement(out, expected, source_size, ok):
    """|sampled - expected| in px, over `ok` pixels whose expected sample is 1.5 px inside the source."""
    w, h = source_size
    inner = ok & (expected[..., 0] > 1.5) & (expected[..., 0] < w - 2.5)
    inner &= (expected[..., 1] > 1.5) & (expected[..., 1] < h - 2.5)
    err = np.hypot(out[..., 0] - expected[..., 0], out[..., 1] - expected[..., 1])[inner]
    return {"median_px": float(np.median(err)), "max_px": float(err.max()), "pixels": int(inner.sum()),
            "alpha_error": float(np.abs(out[..., 3][inner] - 1.0).max())}


def record(key, figures):
    RECORD[key] = figures
    out = REPO / "out"
    out.mkdir(exist_ok=True)
    (out / f"stmap-compositor-{VERSION}.json").write_text(json.dumps(RECORD, indent=1) + "\n")
    print(f"Blender {VERSION} {key}: {figures}")


def pixel_grid(size):
    w, h = size
    return np.stack(np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float)), axis=-1)


@pytest.mark.parametrize("overscan", [1.0, "auto"])
def test_redistort_through_map_uv_is_exact(tmp_path, overscan):
    stmap = build_stmap(CAL, "redistort", overscan)
    source = load_stmap_image(ramp_image(tmp_path, stmap.source_size, "ideal"))  # a data image, like a map
    scene = bpy.context.scene
    empty_compositor(scene)
    build_stmap_compositor(scene, "test", stmap, source)
    out = render(scene, stmap.output_size, tmp_path / "out.exr")
    expected, ok = undistort_pixels(K, FULL, pixel_grid((W, H)), K_ideal=stmap.camera.K)
    figures = displacement(out, expected, stmap.source_size, ok & stmap.valid)
    record(f"map_uv_redistort_overscan_{overscan}", figures)
    # Without overscan a fifth of the plate samples outside the render (and is left out); with it, none.
    assert figures["pixels"] > (0.99 if overscan == "auto" else 0.75) * W * H
    assert figures["max_px"] < 0.05
    assert figures["alpha_error"] < 1e-4  # the four taps' weights add up to an opaque pixel


def test_undistort_through_map_uv_is_exact(tmp_path):
    stmap = build_stmap(CAL, "undistort", "auto")
    source = load_stmap_image(ramp_image(tmp_path, (W, H), "plate"))
    scene = bpy.context.scene
    empty_compositor(scene)
    build_stmap_compositor(scene, "test", stmap, source)
    out = render(scene, stmap.output_size, tmp_path / "out.exr")
    expected, ok = distort_pixels(K, FULL, pixel_grid(stmap.output_size), K_ideal=stmap.camera.K)
    figures = displacement(out, expected, (W, H), ok)
    record("map_uv_undistort_overscan_auto", figures)
    assert figures["pixels"] > 0.6 * W * H
    assert figures["max_px"] < 0.05
    assert figures["alpha_error"] < 1e-4


def movie_distortion(tmp_path, mode):
    """Blender's Movie Distortion node on a plate-sized ramp; returns the output image."""
    from zhang_calib.blender.scene.compositor import set_distortion_type

    clip = bpy.data.movieclips.load(ramp_image(tmp_path, (W, H), "clip"))
    clip.colorspace_settings.name = "Non-Color"
    apply_clip_camera(clip, clip_camera_from_calibration(K, (W, H), "brown", DIST))
    scene = bpy.context.scene
    if uses_node_groups():
        tree = bpy.data.node_groups.new("movie distortion", "CompositorNodeTree")
        tree.interface.new_socket("Image", in_out="OUTPUT", socket_type="NodeSocketColor")
        scene.compositing_node_group = tree
        out = tree.nodes.new("NodeGroupOutput").inputs[0]
    else:
        scene.use_nodes = True
        tree = scene.node_tree
        tree.nodes.clear()
        out = tree.nodes.new("CompositorNodeComposite").inputs["Image"]
    source = tree.nodes.new("CompositorNodeMovieClip")
    source.clip = clip
    node = tree.nodes.new("CompositorNodeMovieDistortion")
    node.clip = clip
    set_distortion_type(node, mode)
    tree.links.new(source.outputs["Image"], node.inputs["Image"])
    tree.links.new(node.outputs["Image"], out)
    return render(scene, (W, H), tmp_path / "out.exr")


#: What Blender's Movie Distortion node measured here (median px, as a range the test holds it to):
#: exact in 4.2, about a pixel or more off in 5.0 (blender-facts.md reports the same defect).
#: 5.0's error grows with the principal point's distance from the frame centre: this camera's cx is 23 px
#: off centre and gives 6.6 px (Distort) and 9.1 px (Undistort); a centred one gives 1.1 px.
MOVIE_DISTORTION_MEDIAN = {"4.2": (0.0, 0.05), "5.0": (0.5, 20.0)}


@pytest.mark.parametrize("mode", ["DISTORT", "UNDISTORT"])
def test_movie_distortion_node_error_is_recorded(tmp_path, mode):
    out = movie_distortion(tmp_path, mode)
    grid = pixel_grid((W, H))
    if mode == "DISTORT":  # out(x) = in(undistort(x))
        expected, ok = undistort_pixels(K, FULL, grid)
    else:  # out(x) = in(distort(x))
        expected, ok = distort_pixels(K, FULL, grid)
    figures = displacement(out, expected, (W, H), ok)
    record(f"movie_distortion_{mode.lower()}", figures)
    low, high = MOVIE_DISTORTION_MEDIAN[VERSION]
    assert low <= figures["median_px"] <= high, figures


def map_uv_nodes(tree):
    """The Map UV nodes of `tree` and of the node groups it uses."""
    found = [n for n in tree.nodes if n.bl_idname == "CompositorNodeMapUV"]
    for node in tree.nodes:
        if node.bl_idname == "CompositorNodeGroup" and node.node_tree is not None:
            found += map_uv_nodes(node.node_tree)
    return found


def test_build_scene_compositor_wires_the_exact_path_and_keeps_movie_distortion(tmp_path):
    """The call Build Scene makes: our Map UV paths, one node group each, drive the output; the Movie
    Distortion set-up stays beside them as the approximate alternative."""
    from zhang_calib.blender.scene.compositor import build_compositor, find_distortion_nodes
    from zhang_calib.core.tools.overscan import overscan_camera

    clip = bpy.data.movieclips.load(ramp_image(tmp_path, (W, H), "clip"))
    scene = bpy.context.scene
    oc = overscan_camera(CAL, "auto")
    render_scene = bpy.data.scenes.new("shot overscan render")
    image = bpy.data.images.new("frames", *oc.size, float_buffer=True)
    built = build_compositor(scene, "shot", CAL, clip, oc, render_scene, image, 12, frames_ready=True)
    tree = built.tree
    assert set(find_distortion_nodes(tree, "shot")) == {"UNDISTORT", "DISTORT"}
    assert built.render_size == build_stmap(CAL, "redistort", "auto").camera.size
    groups = [n for n in tree.nodes if n.bl_idname == "CompositorNodeGroup"]
    assert sorted(n.node_tree.name for n in groups) == ["shot: exact redistort (ST map)", "shot: exact undistort (ST map)"]
    assert all(len(n.inputs) == 1 and len(n.outputs) == 1 for n in groups)
    assert len(map_uv_nodes(tree)) == (2 if uses_node_groups() else 8)  # one per path in 5.0, four taps each in 4.x
    assert built.redistort.node.name == "ZhangCalib shot stmap-redistort"
    assert built.output_from == "exact"
    out_kind = "NodeGroupOutput" if uses_node_groups() else "CompositorNodeComposite"
    output = next(n for n in tree.nodes if n.bl_idname == out_kind)
    assert output.inputs[0].links[0].from_node == built.redistort.node
    assert not any(n.select for n in tree.nodes)
    assert not any(n.select for g in groups for n in g.node_tree.nodes)  # inside the groups neither
    # Running it again replaces our nodes and keeps the count; without the overscan frames this scene's
    # plain render drives the output instead.
    count = len(tree.nodes)
    again = build_compositor(scene, "shot", CAL, clip, oc, render_scene, image, 12)
    assert len(tree.nodes) == count and len(map_uv_nodes(tree)) == (2 if uses_node_groups() else 8)
    assert again.output_from == "plain" and output.inputs[0].links[0].from_socket == again.plain
