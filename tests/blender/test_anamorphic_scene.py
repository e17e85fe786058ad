"""An anamorphic lens in Blender: the squeeze as the render's and the clip's pixel aspect (Blender's
cameras project the board where our pinhole K does), and the lens through the exact ST-map compositor
path (its Map UV nodes sample where our model says, within 0.05 px), since Blender's own distortion
models are radially symmetric and hold no anamorphic lens."""
from __future__ import annotations

import bpy
import numpy as np
import pytest

from projection_helpers import pixels_through_blender
from test_stmap_compositor import displacement, empty_compositor, pixel_grid, ramp_image, render
from zhang_calib.blender.scene.build import build_scene
from zhang_calib.blender.scene.stmap_images import load_stmap_image
from zhang_calib.blender.scene.stmap_nodes import build_stmap_compositor
from zhang_calib.core.lens.distortion import full_vector
from zhang_calib.core.lens.projection import project
from zhang_calib.core.lens.undistort import distort_pixels, undistort_pixels
from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.solve.calibrate import calibrate
from zhang_calib.core.synthetic import random_scene
from zhang_calib.core.tools.blender_camera import board_to_world
from zhang_calib.core.tools.stmap import build_stmap

W, H = 640, 480
SQUEEZE = 2.0
LENS = {"cx02": -0.04, "cy02": 0.02, "cx22": 0.01, "cy22": -0.015, "cx04": 0.003, "rotation_deg": 0.4,
        "squeeze": SQUEEZE}
K = np.array([[560.0 / SQUEEZE, 0.0, 323.5], [0.0, 560.0, 236.5], [0.0, 0.0, 1.0]])


@pytest.fixture(scope="module")
def anamorphic_calibration():
    obs, _, _ = random_scene(8, 9, 6, np.random.default_rng(3), noise_px=0.05, image_size=(W, H), K=K,
                             full=full_vector("anamorphic4", LENS), model="anamorphic4")
    return calibrate(obs, CalibrationOptions(model="anamorphic4"))


def test_the_squeeze_is_the_pixel_aspect_of_the_render_and_the_clip(addon, anamorphic_calibration, tmp_path):
    cal = anamorphic_calibration
    scene = bpy.context.scene
    report = build_scene(scene, "ana", cal, {}, plate_dir=tmp_path / "plates")
    render_settings = scene.render
    assert render_settings.pixel_aspect_x / render_settings.pixel_aspect_y == pytest.approx(cal.fy / cal.fx, rel=1e-6)
    assert cal.fy / cal.fx == pytest.approx(SQUEEZE, rel=1e-3)
    corners = cal.board.object_points
    for view in cal.views[:3]:
        scene.frame_set(report.frames[view.name])
        got = pixels_through_blender(scene, report.cameras[0] if len(report.cameras) == 1 else
                                     report.cameras[cal.views.index(view)], board_to_world(corners))
        expected = project(cal.K, np.zeros(6), view.rvec, view.tvec, corners)
        assert np.abs(got - expected).max() < 0.01, view.name


@pytest.mark.parametrize("direction", ["undistort", "redistort"])
def test_the_st_map_path_holds_the_anamorphic_lens_exactly(tmp_path, anamorphic_calibration, direction):
    cal = anamorphic_calibration
    full = full_vector(cal.model, cal.distortion)
    stmap = build_stmap(cal, direction, "auto")
    source = load_stmap_image(ramp_image(tmp_path, stmap.source_size, "source"))
    scene = bpy.context.scene
    empty_compositor(scene)
    build_stmap_compositor(scene, "ana", stmap, source)
    out = render(scene, stmap.output_size, tmp_path / "out.exr")
    if direction == "redistort":
        expected, ok = undistort_pixels(cal.K, full, pixel_grid((W, H)), K_ideal=stmap.camera.K, model=cal.model)
    else:
        expected, ok = distort_pixels(cal.K, full, pixel_grid(stmap.output_size), K_ideal=stmap.camera.K,
                                      model=cal.model)
    figures = displacement(out, expected, stmap.source_size, ok & (stmap.valid if direction == "redistort" else ok))
    assert figures["pixels"] > 0.6 * W * H
    assert figures["max_px"] < 0.05
