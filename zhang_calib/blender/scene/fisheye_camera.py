"""Cycles' fisheye camera for a fisheye calibration: the cameras Build Scene made become
FISHEYE_LENS_POLYNOMIAL panoramic cameras, so CG renders distorted like the plate, directly.

The polynomial is fitted to the calibrated lens over the region the board covered
(core/tools/cycles_fisheye.py, which also states Cycles' formula, its units and how the shift works for a
panoramic camera). Measured on Blender 4.2 and 5.0 by rendering each pixel's ray direction, Cycles
places rays where that module says to 0.004 px (tests/blender/test_fisheye_camera_model.py).

Only Cycles renders panoramic cameras; EEVEE and Workbench render them as pinholes. Build Scene
therefore switches the scene to Cycles, and turns compositing off: the render is distorted like the plate
already, and the compositor's set-ups (scene/compositor.py) distort a pinhole render, so they would bend
it a second time (measured: 48 px at a 190 degree lens's edge). They stay built, as the way to distort
an EEVEE render of the overscan scene, within the field of view a pinhole render holds.
"""
from __future__ import annotations

import bpy

from ...core.tools.cycles_fisheye import CyclesFisheyeSettings, PolynomialFit, fit_polynomial
from ...core.types import Calibration
from .movie_clip import LENS_NOTE


def fill_fisheye_camera_data(cam: bpy.types.Camera, settings: CyclesFisheyeSettings) -> None:
    """Make `cam` Cycles' polynomial fisheye with `settings` (the scene's resolution and pixel aspect
    must be the settings' too: `apply_fisheye_render_settings`)."""
    cam.type = "PANO"
    cam.panorama_type = "FISHEYE_LENS_POLYNOMIAL"
    for i, value in enumerate(settings.polynomial):
        setattr(cam, f"fisheye_polynomial_k{i}", value)
    cam.fisheye_fov = settings.fisheye_fov
    cam.lens_unit = "MILLIMETERS"
    cam.lens = settings.lens  # not read by the polynomial; the focal length at the axis, for the UI
    cam.sensor_fit = "HORIZONTAL"
    cam.sensor_width = settings.sensor_width
    cam.sensor_height = settings.sensor_height
    cam.shift_x = settings.shift_x
    cam.shift_y = settings.shift_y


def apply_fisheye_render_settings(scene, settings: CyclesFisheyeSettings) -> None:
    """Resolution and pixel aspect, which the polynomial's sensor depends on, Cycles to render it, and
    no compositing (module docstring)."""
    render = scene.render
    render.resolution_x, render.resolution_y = settings.resolution_x, settings.resolution_y
    render.resolution_percentage = 100
    render.pixel_aspect_x, render.pixel_aspect_y = settings.pixel_aspect_x, settings.pixel_aspect_y
    render.engine = "CYCLES"
    render.use_compositing = False


def fit_summary(fit: PolynomialFit) -> str:
    """One sentence on the fit's pixels, for the build report."""
    where = ("" if fit.trusted_max_px is None else
             f"within {fit.trusted_max_px:.3f} px of the calibration where the board was seen (RMS "
             f"{fit.trusted_rms_px:.3f} px) and ")
    return (f"the cameras are Cycles fisheye cameras (FISHEYE_LENS_POLYNOMIAL, fitted out to "
            f"{fit.theta_max * 57.29577951308232:.0f} degrees from the axis), {where}up to {fit.frame_max_px:.2f} px "
            f"off at the frame's edge ({fit.frame_theta_deg:.0f} degrees from the axis, where the lens is "
            "extrapolated); the scene now renders with Cycles, as EEVEE and Workbench have no fisheye camera")


def make_fisheye_cameras(scene, cal: Calibration, camera_objects, sensor_mm: float = 36.0,
                         region=None, clip=None) -> tuple[PolynomialFit, list[str]]:
    """Turn the built cameras of a fisheye calibration into Cycles' fisheye cameras.

    Args:
        scene: the scene Build Scene built in.
        cal: the fisheye calibration (skew 0).
        camera_objects: the camera objects to convert (the views' and the animated one); None entries
            are skipped.
        sensor_mm: the sensor width, millimetres.
        region: (H, W) trusted mask for the fit, or None (the observed corners' hull).
        clip: the movie clip Build Scene made, whose lens note (scene/movie_clip.py) joins the report.
    Returns:
        (the polynomial fit, [the sentences for the report]).
    """
    fit = fit_polynomial(cal, region, sensor_mm)
    apply_fisheye_render_settings(scene, fit.settings)
    for obj in camera_objects:
        if obj is not None:
            fill_fisheye_camera_data(obj.data, fit.settings)
            obj["zhang_calib_fisheye_fit_px"] = float(fit.trusted_max_px if fit.trusted_max_px is not None
                                                      else fit.frame_max_px)
    notes = [fit_summary(fit)]
    if clip is not None and LENS_NOTE in clip:
        notes.append(str(clip[LENS_NOTE]))
    return fit, notes
