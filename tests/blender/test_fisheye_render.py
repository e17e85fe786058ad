"""Render round trip through Cycles' fisheye cameras, in bpy 4.2 and 5.0.

tests/data/fisheye holds a chessboard rendered through Cycles' own FISHEYE_EQUIDISTANT (190 degrees,
circular) and FISHEYE_LENS_POLYNOMIAL (an equisolid lens of 200 degrees across the diagonal, the
principal point shifted) cameras, with blur, noise and JPEG, and their truth (SOURCE.md). Here we:

1. detect the board in those photos and calibrate with `--model fisheye`;
2. check the calibrated lens against the truth camera's rays;
3. Build Scene (every view camera becomes Cycles' polynomial fisheye), and render the board again, clean,
   through a rebuilt view camera and through that view's truth camera, in the same scene: the corners
   detected in the two renders must agree within 0.1 px, and the rebuilt render's corners must lie
   within 0.1 px of the calibration's own projection of that view plus the polynomial fit's reported
   error. FISHEYE_EQUIDISTANT is our fisheye model exactly, and does. A FISHEYE_LENS_POLYNOMIAL camera
   (theta a polynomial in the sensor radius) is not a Kannala-Brandt lens (theta_d a series in theta):
   the measured reason it cannot agree as closely is how far the best Kannala-Brandt lens is from it
   (`model_mismatch_px`, 0.22 px for this one), which the corners may add.

Renders: the view whose board is farthest out in the field (the hardest), 128 samples (at 32 the
detector alone varied by 0.15 px between renders), only the board's region (border render), so a few
seconds each.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import bpy
import cv2
import numpy as np
import pytest
from mathutils import Matrix

from zhang_calib.blender.scene.build import build_scene
from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.solve.calibrate import calibrate
from zhang_calib.core.solve.stages import measure_uncertainty, prepare, refine, seed
from zhang_calib.core.lens.camera_model import StackedPoints, residuals_and_jacobians
from zhang_calib.core.tools.cycles_fisheye import (
    CyclesFisheyeSettings,
    equidistant_intrinsics,
    fit_polynomial,
    rays_of_pixels,
)
from zhang_calib.core.lens.distortion import full_vector
from zhang_calib.core.lens.observed_hull import observed_hull_mask
from zhang_calib.core.patterns import BoardSpec
from zhang_calib.core.lens.projection import project
from zhang_calib.core.rotation import rodrigues_to_matrix
from zhang_calib.core.lens.undistort import pixels_from_rays, rays_from_pixels
from zhang_calib.detect import detect_photos
from zhang_calib.detect.chessboard import find_chessboard

pytestmark = pytest.mark.slow  # Cycles renders

SET = Path(__file__).resolve().parents[1] / "data" / "fisheye"
TRUTH = json.loads((SET / "truth.json").read_text())
SPEC = BoardSpec.from_json(TRUTH["board"])


@pytest.fixture(scope="module")
def calibrations():
    """{set name: (calibration, {view name: photo path}, {view name: (54,) predicted corner std, px})}
    from the committed photos."""
    out = {}
    for name in TRUTH["sets"]:
        report = detect_photos([SET / name], SPEC, workers=1)
        obs = report.observations
        assert len(obs.views) == len(TRUTH["sets"][name]["views"]), name
        cal = calibrate(obs, CalibrationOptions(model="fisheye"))
        out[name] = (cal, {v.name: str(SET / name / v.name) for v in obs.views}, corner_std(obs))
    return out


def corner_std(obs) -> dict:
    """{view name: (N,) worst-direction std of each board corner's projected pixel}, from the
    covariance of the free intrinsics and that view's pose at the optimum (the Schur blocks): what the
    calibration says it knows of where that view's corners land."""
    problem = prepare(obs, CalibrationOptions(model="fisheye"))
    fit = refine(problem, seed(problem))
    sigma2 = measure_uncertainty(problem, fit).sigma_px ** 2
    result, param = fit.result, fit.param
    S_inv = np.linalg.inv(result.schur)
    board = SPEC.object_points()
    out = {}
    for i, view in enumerate(obs.views):
        V_inv = np.linalg.inv(result.V[i])
        cross = -S_inv @ result.W[i] @ V_inv  # cov(c, pose_i) / sigma^2
        cov = np.block([[S_inv, cross], [cross.T, V_inv + V_inv @ result.W[i].T @ S_inv @ result.W[i] @ V_inv]])
        pts = StackedPoints.from_views([board], [np.zeros_like(board)])
        _, Jg, Jp = residuals_and_jacobians(result.g, result.poses[i:i + 1], pts, param.touched_rows, param.model)
        G = np.einsum("kp,kim->mip", param.columns[param.touched_rows], Jg[0])  # (N, 2, p)
        J = np.concatenate([G, np.transpose(Jp[0], (2, 1, 0))], axis=2)  # (N, 2, p + 6)
        covariance = sigma2 * J @ cov @ np.transpose(J, (0, 2, 1))
        out[view.name] = np.sqrt(np.linalg.eigvalsh(covariance)[:, -1])
    return out


def truth_rays(name: str, pixels: np.ndarray):
    """The truth camera's rays at (..., 2) pixels, and where it renders them."""
    data = TRUTH["sets"][name]
    s = CyclesFisheyeSettings(**data["settings"])
    if data["panorama_type"] == "FISHEYE_EQUIDISTANT":
        K = equidistant_intrinsics(s.resolution_x, s.resolution_y, s.fisheye_fov, s.shift_x, s.shift_y)
        rays, ok = rays_from_pixels(K, np.zeros(6), pixels, "fisheye")
        return rays, ok & (np.arccos(np.clip(rays[..., 2], -1, 1)) < s.fisheye_fov / 2)
    return rays_of_pixels(s, pixels)


def test_equidistant_truth_is_recovered_within_3_sigma(calibrations):
    """The equidistant camera is our model with k = 0 exactly (equidistant_intrinsics)."""
    cal, _, _ = calibrations["equidistant"]
    s = CyclesFisheyeSettings(**TRUTH["sets"]["equidistant"]["settings"])
    K = equidistant_intrinsics(s.resolution_x, s.resolution_y, s.fisheye_fov, s.shift_x, s.shift_y)
    truth = {"fx": K[0, 0], "fy": K[1, 1], "cx": K[0, 2], "cy": K[1, 2], "k1": 0.0, "k2": 0.0, "k3": 0.0, "k4": 0.0}
    estimate = {"fx": cal.fx, "fy": cal.fy, "cx": cal.cx, "cy": cal.cy, **cal.distortion}
    scores = {n: (estimate[n] - truth[n]) / cal.std[n] for n in truth}
    print("equidistant: (estimate - truth) / std:", {n: round(z, 2) for n, z in scores.items()})
    assert max(abs(z) for z in scores.values()) < 3.0


@pytest.mark.parametrize("name", list(TRUTH["sets"]))
def test_calibrated_lens_is_the_truth_camera(calibrations, name):
    """Over the region the board covered, the truth's rays land within 1 px of their pixel through the
    calibrated lens, and within 0.5 px at the median: a fixed ray carries the principal point's and the
    focal length's own uncertainty (0.1-0.2 px, 1-2 sigma here), which a pose absorbs in a render."""
    cal, _, _ = calibrations[name]
    W, H = cal.image_size
    u, v = np.meshgrid(np.arange(0, W, 4.0), np.arange(0, H, 4.0))
    pixels = np.stack([u, v], axis=-1)
    rays, ok = truth_rays(name, pixels)
    uv, ok_cal = pixels_from_rays(cal.K, full_vector(cal.model, cal.distortion), rays, cal.model)
    inside = observed_hull_mask(cal)[::4, ::4] & ok & ok_cal
    error = np.hypot(*(uv - pixels)[inside].T)
    print(f"{name}: {len(cal.views)} views, RMS {cal.rms_px:.3f} px; truth rays through the calibration over the "
          f"covered region: median {np.median(error):.3f}, max {error.max():.3f} px; fx {cal.fx:.3f} +/- "
          f"{cal.std['fx']:.3f}")
    assert np.median(error) < 0.5 and error.max() < 1.0


def model_mismatch_px(name: str) -> float:
    """How far the best Kannala-Brandt lens (f, k1..k4) is from the truth camera, pixels: a least-squares
    fit of f theta_d(theta) to the truth's image radius over the angles its corners reach. 0 for
    FISHEYE_EQUIDISTANT (theta_d = theta, exactly our model)."""
    from scipy.optimize import least_squares

    data = TRUTH["sets"][name]
    if data["panorama_type"] == "FISHEYE_EQUIDISTANT":
        return 0.0
    s = CyclesFisheyeSettings(**data["settings"])
    corners = np.concatenate([np.array(v["corners_px"]) for v in data["views"]])
    rays, _ = truth_rays(name, corners)
    theta_top = float(np.arccos(np.clip(rays[:, 2], -1, 1)).max())
    r = np.linspace(0.0, s.sensor_width, 4000)  # mm, far enough out
    theta = -(s.polynomial[0] + r * (s.polynomial[1] + r * (s.polynomial[2] + r * (s.polynomial[3] + r * s.polynomial[4]))))
    keep = theta <= theta_top
    rho = r[keep] / (s.sensor_width / s.resolution_x)  # pixels
    t = theta[keep]

    def residual(p):
        t2 = t * t
        return p[0] * t * (1 + t2 * (p[1] + t2 * (p[2] + t2 * (p[3] + t2 * p[4])))) - rho

    fit = least_squares(residual, [rho[-1] / t[-1], 0, 0, 0, 0], xtol=1e-15, ftol=1e-15, gtol=1e-15)
    return float(np.abs(fit.fun).max())


def _truth_camera(scene, name: str, matrix_world):
    data = TRUTH["sets"][name]
    s = CyclesFisheyeSettings(**data["settings"])
    cam = bpy.data.cameras.new(f"truth {name}")
    cam.type = "PANO"
    cam.panorama_type = data["panorama_type"]
    for i, value in enumerate(s.polynomial):
        setattr(cam, f"fisheye_polynomial_k{i}", value)
    cam.fisheye_fov, cam.lens = s.fisheye_fov, s.lens
    cam.sensor_fit, cam.sensor_width, cam.sensor_height = "HORIZONTAL", s.sensor_width, s.sensor_height
    cam.shift_x, cam.shift_y = s.shift_x, s.shift_y
    cam.clip_start = 0.01
    obj = bpy.data.objects.new(f"truth {name}", cam)
    scene.collection.objects.link(obj)
    obj.matrix_world = Matrix(matrix_world)
    return obj


def _render(scene, camera, box, path) -> np.ndarray:
    """8-bit grey render of `box` (x0, y0, x1, y1 pixels, y down) through `camera`, over the set's grey
    world (as the photos were); black outside the box."""
    W, H = scene.render.resolution_x, scene.render.resolution_y
    world = bpy.data.worlds.new("grey room")
    if not world.node_tree:  # 5.0 gives new worlds a node tree (and deprecates use_nodes)
        world.use_nodes = True
    grey = TRUTH["world_grey"]
    world.node_tree.nodes["Background"].inputs["Color"].default_value = (grey, grey, grey, 1.0)
    scene.world = world
    render = scene.render
    render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 128
    scene.cycles.use_adaptive_sampling = False
    scene.cycles.use_denoising = False
    scene.cycles.max_bounces = 0
    render.threads_mode, render.threads = "FIXED", 2
    render.use_border, render.use_crop_to_border = True, False
    render.use_compositing = False  # Build Scene's compositor set-ups would distort the render again
    x0, y0, x1, y1 = box
    render.border_min_x, render.border_max_x = max(0.0, x0 / W), min(1.0, x1 / W)
    render.border_min_y, render.border_max_y = max(0.0, 1 - y1 / H), min(1.0, 1 - y0 / H)
    render.image_settings.file_format = "PNG"
    render.image_settings.color_mode = "BW"
    render.image_settings.color_depth = "16"
    scene.view_settings.view_transform = "Standard"
    scene.camera = camera
    render.filepath = str(path)
    bpy.ops.render.render(write_still=True)
    return (cv2.imread(str(path), cv2.IMREAD_UNCHANGED) / 257.0).round().astype(np.uint8)


def _far_view(name: str) -> dict:
    """The view whose board centre is farthest from the axis: where a fisheye is hardest."""
    centre = np.r_[SPEC.object_points().mean(axis=0), 0.0]

    def angle(view):
        c = rodrigues_to_matrix(np.array(view["rvec"])) @ centre + np.array(view["tvec"])
        return math.atan2(math.hypot(c[0], c[1]), c[2])

    return max(TRUTH["sets"][name]["views"], key=angle)


@pytest.mark.parametrize("name", list(TRUTH["sets"]))
def test_rebuilt_fisheye_camera_renders_the_board_where_the_truth_did(calibrations, name, tmp_path):
    cal, photos, predicted = calibrations[name]
    scene = bpy.context.scene
    report = build_scene(scene, "rebuilt", cal, photos, sensor_mm=36.0, store=False)
    view = _far_view(name)
    rebuilt = next(obj for obj in report.cameras if obj["zhang_calib_view"] == view["name"])
    assert rebuilt.data.panorama_type == "FISHEYE_LENS_POLYNOMIAL"
    truth_cam = _truth_camera(scene, name, view["matrix_world"])
    for obj in scene.objects:  # the board only: no photo planes or other helpers in the render
        obj.hide_render = obj.type != "MESH"
    corners = np.array(view["corners_px"])
    margin = 0.15 * np.ptp(corners, axis=0).max()
    box = (*(corners.min(axis=0) - margin), *(corners.max(axis=0) + margin))
    seen_truth = find_chessboard(_render(scene, truth_cam, box, tmp_path / "truth.png"), SPEC)
    seen_rebuilt = find_chessboard(_render(scene, rebuilt, box, tmp_path / "rebuilt.png"), SPEC)
    difference = np.hypot(*(seen_rebuilt - seen_truth).T)
    result = next(v for v in cal.views if v.name == view["name"])
    ours = project(cal.K, full_vector(cal.model, cal.distortion), result.rvec, result.tvec,
                   SPEC.object_points(), model=cal.model)
    detector = np.hypot(*(seen_truth - corners).T)
    mismatch = model_mismatch_px(name)
    print(f"{name}: the best fisheye (Kannala-Brandt) lens for the truth camera is off by up to {mismatch:.3f} px")
    print(f"Blender {bpy.app.version_string}, {name} {view['name']}: rebuilt vs truth render corners: RMS "
          f"{np.sqrt(np.mean(difference ** 2)):.3f}, max {difference.max():.3f} px (calibration's predicted std "
          f"there: up to {predicted[view['name']].max():.3f} px); rebuilt render vs the calibration's projection: "
          f"max {np.hypot(*(seen_rebuilt - ours).T).max():.3f} px; the detector on the clean truth render vs "
          f"the true corners: max {detector.max():.3f} px")
    assert np.sqrt(np.mean(difference ** 2)) < 0.1
    assert difference.max() < 0.1 + mismatch
    assert np.hypot(*(seen_rebuilt - ours).T).max() < 0.1 + fit_polynomial(cal).trusted_max_px
