"""The compositor set-up Build Scene makes: its structure on both APIs, and what its Movie Distortion
nodes do to pixels, measured against our distortion model.

Measurement: the clip is a coordinate ramp (R = u, G = v, OpenCV pixel centres), so every output pixel
holds the source position the node sampled (bilinear interpolation reproduces a ramp exactly). For
UNDISTORT out(x) = in(distort(x)); for DISTORT out(x) = in(undistort(x)). Pixels sampling within 1.5 px
of the border are left out. The figures go to out/movie-distortion-<version>.json and docs/blender.md.
"""
from __future__ import annotations

import json

import bpy
import numpy as np
import pytest

from conftest import REPO
from zhang_calib.blender.scene import compositor
from zhang_calib.blender.scene.node_tree import uses_node_groups
from zhang_calib.blender.scene.build import build_scene
from zhang_calib.core.lens.distortion import full_vector
from zhang_calib.core.patterns import BoardSpec
from zhang_calib.core.types import Calibration, ViewResult
from zhang_calib.core.lens.undistort import distort_pixels, undistort_pixels

VERSION = ".".join(map(str, bpy.app.version[:2]))
W, H = 640, 480
K = np.array([[532.8, 0.0, 342.5], [0.0, 532.9, 233.9], [0.0, 0.0, 1.0]])
DIST = {"k1": -0.2811, "k2": 0.0732, "p1": 0.00113, "p2": -0.000185, "k3": 0.0152}

#: The Movie Distortion node against our model, median px. 4.2 is exact to the issue's 0.1 px; 5.0 has
#: the canvas defect of blender-facts.md. The range is what we measured, so a fix (or a worse defect)
#: in Blender makes this test fail and the docs get updated.
EXPECTED_MEDIAN_PX = {"4.2": (0.0, 0.1), "5.0": (0.5, 20.0)}


def _calibration(spec_board):
    views = [ViewResult("plate01.exr", np.array([0.1, -0.1, 0.0]), np.array([-0.1, -0.07, 0.5]), 0.1,
                        np.arange(54), np.zeros((54, 2)), np.ones(54, bool))]
    return Calibration((W, H), "brown", K, DIST, spec_board, 0.1, {}, views, {"K": K, "distortion": DIST})


def refuse_overscan(monkeypatch) -> None:
    """Every lens is too strong to overscan: Build Scene then makes no exact paths."""
    from zhang_calib.core.errors import InputError
    from zhang_calib.core.tools import overscan

    def refuse(*args, **kwargs):
        raise InputError("this lens needs more overscan than 4")

    monkeypatch.setattr(overscan, "overscan_camera", refuse)


def build_on_a_white_plate(tmp_path, owner: str):
    """Build Scene's report for the test lens on one white plate."""
    from zhang_calib.exchange.exr import write_exr

    path = tmp_path / "plate01.exr"
    write_exr(path, np.ones((H, W, 4), np.float32))
    return build_scene(bpy.context.scene, owner, _calibration(BoardSpec("chessboard", 9, 6, 0.025).board()),
                       {"plate01.exr": str(path)})


@pytest.fixture
def ramp_scene(tmp_path):
    from zhang_calib.exchange.exr import write_exr

    rows, cols = np.mgrid[0:H, 0:W].astype(np.float32)
    path = tmp_path / "plate01.exr"
    write_exr(path, np.dstack([cols, rows, np.zeros_like(cols), np.ones_like(cols)]))
    cal = _calibration(BoardSpec("chessboard", 9, 6, 0.025).board())
    scene = bpy.context.scene
    report = build_scene(scene, "ramp", cal, {"plate01.exr": str(path)})
    report.clip.colorspace_settings.name = "Non-Color"
    return scene, report, tmp_path


def test_build_makes_labelled_undistort_and_distort_nodes(ramp_scene):
    scene, report, _ = ramp_scene
    tree = report.compositor.tree
    nodes = compositor.find_distortion_nodes(tree, "ramp")
    assert set(nodes) == {"UNDISTORT", "DISTORT"}
    assert nodes["UNDISTORT"].label == compositor.UNDISTORT_LABEL
    assert nodes["DISTORT"].label == compositor.DISTORT_LABEL
    assert nodes["DISTORT"].mute and not nodes["UNDISTORT"].mute  # the noisy solver stays off by default
    assert nodes["UNDISTORT"].clip == report.clip and nodes["DISTORT"].clip == report.clip
    # The plate feeds Undistort; the render feeds Distort; not Distort but this scene's plain render feeds
    # the output until the overscan frames exist (then the exact path does: test_f12_after_build.py).
    assert nodes["UNDISTORT"].inputs["Image"].links[0].from_node.bl_idname == "CompositorNodeMovieClip"
    assert nodes["DISTORT"].inputs["Image"].links[0].from_node.bl_idname == "CompositorNodeRLayers"
    out_kind = "NodeGroupOutput" if uses_node_groups() else "CompositorNodeComposite"
    assert not any(link.to_node.bl_idname == out_kind for link in nodes["DISTORT"].outputs["Image"].links)
    assert report.compositor.output_from == "plain"
    output = next(n for n in tree.nodes if n.bl_idname == out_kind)
    plain = output.inputs[0].links[0].from_node
    assert plain.bl_idname == "CompositorNodeRLayers" and plain.scene == scene and plain.parent is not None
    if uses_node_groups():
        assert scene.compositing_node_group == tree
    else:
        assert scene.node_tree == tree and scene.use_nodes


def test_without_an_exact_path_the_distort_node_drives_the_output_unmuted(addon, tmp_path, monkeypatch):
    """A lens too strong to overscan has no exact paths: Blender's Distort node is then the output."""
    refuse_overscan(monkeypatch)
    report = build_on_a_white_plate(tmp_path, "strong")
    assert any("no exact (ST map) distortion paths" in w for w in report.warnings)
    distort = compositor.find_distortion_nodes(report.compositor.tree, "strong")["DISTORT"]
    assert not distort.mute and report.compositor.output_from == "approximate"
    out_kind = "NodeGroupOutput" if uses_node_groups() else "CompositorNodeComposite"
    assert any(link.to_node.bl_idname == out_kind for link in distort.outputs["Image"].links)


def test_rebuilding_keeps_one_set_of_nodes_and_the_users_nodes(ramp_scene):
    scene, report, tmp_path = ramp_scene
    tree = report.compositor.tree
    mine = tree.nodes.new("CompositorNodeBlur")
    mine.name = "users blur"
    count = len(tree.nodes)
    cal = _calibration(BoardSpec("chessboard", 9, 6, 0.025).board())
    again = build_scene(scene, "ramp", cal, {"plate01.exr": str(tmp_path / "plate01.exr")})
    assert again.compositor.tree == tree
    assert len(tree.nodes) == count and "users blur" in tree.nodes


def _render_through(scene, report, mode, tmp_path):
    """Feed the ramp clip through our node `mode` into the output and run the compositor."""
    from zhang_calib.exchange.exr import read_exr

    tree = report.compositor.tree
    nodes = compositor.find_distortion_nodes(tree, "ramp")
    plate = next(n for n in tree.nodes if n.bl_idname == "CompositorNodeMovieClip")
    render_layers = [n for n in tree.nodes if n.bl_idname == "CompositorNodeRLayers"]
    for node in render_layers:  # no scene render needed: only the plate is measured
        tree.nodes.remove(node)
    node = nodes[mode]
    node.mute = False  # Build Scene mutes the Distort node; using it is the user's choice
    tree.links.new(plate.outputs["Image"], node.inputs["Image"])
    out_kind = "NodeGroupOutput" if uses_node_groups() else "CompositorNodeComposite"
    output = next(n for n in tree.nodes if n.bl_idname == out_kind)
    tree.links.new(node.outputs["Image"], output.inputs[0])
    render = scene.render
    render.image_settings.file_format = "OPEN_EXR"
    render.image_settings.color_depth = "32"
    render.filepath = str(tmp_path / f"{mode}.exr")
    scene.view_settings.view_transform = "Standard"
    bpy.ops.render.render(write_still=True)
    return read_exr(tmp_path / f"{mode}.exr")


@pytest.mark.parametrize("mode", ["UNDISTORT", "DISTORT"])
def test_movie_distortion_node_against_our_model(ramp_scene, mode):
    scene, report, tmp_path = ramp_scene
    out = _render_through(scene, report, mode, tmp_path)
    full = full_vector("brown", DIST)
    grid = np.stack(np.meshgrid(np.arange(W, dtype=float), np.arange(H, dtype=float)), axis=-1)
    expected, ok = (distort_pixels if mode == "UNDISTORT" else undistort_pixels)(K, full, grid)
    inner = ok & (expected[..., 0] > 1.5) & (expected[..., 0] < W - 2.5)
    inner &= (expected[..., 1] > 1.5) & (expected[..., 1] < H - 2.5)
    delta = (out[..., :2] - expected)[inner]
    err = np.hypot(delta[:, 0], delta[:, 1])
    figures = {"median_px": float(np.median(err)), "p95_px": float(np.percentile(err, 95)),
               "max_px": float(err.max()), "mean_dx_px": float(delta[:, 0].mean()),
               "mean_dy_px": float(delta[:, 1].mean()), "pixels": int(inner.sum())}
    path = REPO / "out" / f"movie-distortion-{VERSION}.json"
    path.parent.mkdir(exist_ok=True)
    record = json.loads(path.read_text()) if path.exists() else {}
    record[mode] = figures
    path.write_text(json.dumps(record, indent=1) + "\n")
    print(f"Blender {VERSION} Movie Distortion {mode}: {figures}")
    assert figures["pixels"] > 0.6 * W * H
    low, high = EXPECTED_MEDIAN_PX[VERSION]
    assert low <= figures["median_px"] <= high, figures
    if VERSION == "4.2":
        assert figures["p95_px"] < 0.1, figures
