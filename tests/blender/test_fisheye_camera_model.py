"""Cycles' fisheye cameras measured by rendering each pixel's ray (fisheye_probe.py), in bpy 4.2 and 5.0:

- FISHEYE_LENS_POLYNOMIAL is core/tools/cycles_fisheye.py's formula, the principal-point shift (in frame
  widths and heights) and a pixel aspect included: the shift does work for panoramic cameras;
- FISHEYE_EQUIDISTANT is our fisheye model with k = 0 and cycles_fisheye.equidistant_intrinsics;
- a fisheye calibration's built cameras render every pixel's ray where the calibration puts it, within
  the polynomial fit's own reported error.

The renders are 1 sample at a 0.01 px box filter, 96 x 72 to 320 x 240 pixels: seconds each.
"""
from __future__ import annotations

import math

import bpy
import numpy as np
import pytest

from fisheye_probe import angle_px, pixel_grid, render_ray_directions
from zhang_calib.blender.scene.build import build_scene
from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.solve.calibrate import calibrate
from zhang_calib.core.tools.cycles_fisheye import (
    CyclesFisheyeSettings,
    equidistant_intrinsics,
    fit_polynomial,
    rays_of_pixels,
)
from zhang_calib.core.lens.distortion import full_vector
from zhang_calib.core.lens.observed_hull import observed_hull_mask
from zhang_calib.core.synthetic import fisheye_scene
from zhang_calib.core.lens.undistort import rays_from_pixels


def _camera(scene, panorama_type, settings: CyclesFisheyeSettings):
    cam = bpy.data.cameras.new("probe")
    cam.type = "PANO"
    cam.panorama_type = panorama_type
    for i, value in enumerate(settings.polynomial):
        setattr(cam, f"fisheye_polynomial_k{i}", value)
    cam.fisheye_fov = settings.fisheye_fov
    cam.sensor_fit, cam.sensor_width, cam.sensor_height = "HORIZONTAL", settings.sensor_width, settings.sensor_height
    cam.shift_x, cam.shift_y = settings.shift_x, settings.shift_y
    obj = bpy.data.objects.new("probe", cam)
    scene.collection.objects.link(obj)
    render = scene.render
    render.resolution_x, render.resolution_y, render.resolution_percentage = (settings.resolution_x,
                                                                              settings.resolution_y, 100)
    render.pixel_aspect_x, render.pixel_aspect_y = settings.pixel_aspect_x, settings.pixel_aspect_y
    return obj


@pytest.mark.parametrize("shift, aspect", [((0.0, 0.0), 1.0), ((0.04, -0.03), 1.0), ((-0.02, 0.05), 1.12)])
def test_polynomial_fisheye_is_cycles_formula_with_its_shift(tmp_path, shift, aspect):
    settings = CyclesFisheyeSettings((0.0, -0.06, 1e-5, -2e-6, 1e-8), math.radians(200), 36.0, 27.0 * aspect,
                                     shift[0], shift[1], 96, 72, 1.0, aspect, 16.0)
    scene = bpy.context.scene
    obj = _camera(scene, "FISHEYE_LENS_POLYNOMIAL", settings)
    seen = render_ray_directions(scene, obj, str(tmp_path / "rays.exr"))
    expected, rendered = rays_of_pixels(settings, pixel_grid(96, 72))
    px_per_radian = 1.0 / (0.06 * 36.0 / 96)  # at the axis
    error = angle_px(seen, expected, px_per_radian)[rendered]
    print(f"Blender {bpy.app.version_string}: polynomial fisheye, shift {shift}, aspect {aspect}: "
          f"max {error.max():.4f} px over {rendered.sum()} pixels")
    assert error.max() < 0.01
    # Without the shift the rays would be far off: the shift is applied, not ignored.
    if shift != (0.0, 0.0):
        unshifted, _ = rays_of_pixels(CyclesFisheyeSettings(**{**settings.as_dict(), "shift_x": 0.0,
                                                                "shift_y": 0.0}), pixel_grid(96, 72))
        assert angle_px(seen, unshifted, px_per_radian)[rendered].min() > 1.0


def test_equidistant_fisheye_is_our_model_with_k_zero(tmp_path):
    fov, shift = math.radians(190.0), (0.03, -0.02)
    settings = CyclesFisheyeSettings((0.0,) * 5, fov, 36.0, 27.0, shift[0], shift[1], 96, 72, 1.0, 1.0, 16.0)
    scene = bpy.context.scene
    obj = _camera(scene, "FISHEYE_EQUIDISTANT", settings)
    seen = render_ray_directions(scene, obj, str(tmp_path / "rays.exr"))
    K = equidistant_intrinsics(96, 72, fov, *shift)
    uv = pixel_grid(96, 72)
    expected, ok = rays_from_pixels(K, np.zeros(6), uv, "fisheye")
    # Cycles renders the ellipse inside the frame only (r > 1 is black).
    inside = np.hypot((uv[..., 0] - K[0, 2]) / K[0, 0], (uv[..., 1] - K[1, 2]) / K[1, 1]) < fov / 2 - 1e-3
    error = angle_px(seen, expected, K[0, 0])[ok & inside]
    print(f"Blender {bpy.app.version_string}: equidistant fisheye: max {error.max():.4f} px over {len(error)} pixels")
    assert error.max() < 0.01


def test_built_fisheye_cameras_render_the_calibrations_rays(tmp_path):
    """Build Scene from a 200 degree fisheye calibration, then render each pixel's ray through a view
    camera it built: they are the calibration's rays, within the polynomial's reported fit error."""
    obs, _, _ = fisheye_scene(12, 9, 6, np.random.default_rng(31), fov_deg=200.0, image_size=(320, 240))
    cal = calibrate(obs, CalibrationOptions(model="fisheye"))
    scene = bpy.context.scene
    report = build_scene(scene, "fe", cal, {}, sensor_mm=36.0, store=False)
    assert scene.render.engine == "CYCLES"
    cam = report.cameras[0]
    assert cam.data.type == "PANO" and cam.data.panorama_type == "FISHEYE_LENS_POLYNOMIAL"
    assert report.animated.data.panorama_type == "FISHEYE_LENS_POLYNOMIAL"
    assert any("Cycles fisheye cameras" in w for w in report.warnings), report.warnings
    fit = fit_polynomial(cal, sensor_mm=36.0)
    seen = render_ray_directions(scene, cam, str(tmp_path / "rays.exr"))
    uv = pixel_grid(320, 240)
    expected, ok = rays_from_pixels(cal.K, full_vector(cal.model, cal.distortion), uv, cal.model)
    error = angle_px(seen, expected, cal.fx)
    trusted = observed_hull_mask(cal) & ok
    print(f"Blender {bpy.app.version_string}: built camera vs calibration: trusted max {error[trusted].max():.4f} px "
          f"(fit says {fit.trusted_max_px:.4f}), frame max {error[ok].max():.3f} px (fit says {fit.frame_max_px:.3f})")
    assert error[trusted].max() < fit.trusted_max_px + 0.01
    assert error[trusted].max() < 0.1
    assert error[ok].max() < fit.frame_max_px + 0.05
