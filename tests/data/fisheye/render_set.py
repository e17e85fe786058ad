"""Render the fisheye test set: a chessboard through Cycles' own fisheye cameras, with known truth.

Run once, from the repository root, with Blender as a Python module (bpy 5.0.1):

    .venv/bin/python tests/data/fisheye/render_set.py

It writes, next to this file:
- equidistant/view01.jpg ...: FISHEYE_EQUIDISTANT, 190 degrees, 1200 x 1200 (a circular fisheye);
- polynomial/view01.jpg ...: FISHEYE_LENS_POLYNOMIAL fitted to an equisolid lens that sees 200 degrees
  across the diagonal of a 1280 x 960 frame (a full-frame fisheye), with a principal-point shift;
- truth.json: each camera's Blender settings, every view's pose (matrix_world and T_cam_board) and the
  true pixel of every board corner, computed from the camera's formula (core/tools/cycles_fisheye.py), which
  tests/blender/test_fisheye_camera_model.py measures Cycles against to 0.002 px.

"Realistic": 64 samples of Cycles' 1.5 px Blackman-Harris filter, then a Gaussian blur of 0.7 px (a
lens's softness), photon and read noise (a standard deviation of sqrt(0.5^2 + 0.045 I) grey levels for a
level I of 0-255, seeded: 3 levels at 200), and JPEG at quality 85, over a grey world. Details in
SOURCE.md. The clean 16-bit renders go to a temporary folder, or to --keep-clean DIR; a render already
there is reused (the random numbers are drawn in the same order, so the set comes out the same).
"""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[2]))

import bpy  # noqa: E402
import cv2  # noqa: E402
import numpy as np  # noqa: E402
from mathutils import Matrix  # noqa: E402

from zhang_calib.core.tools.blender_camera import matrix_world_from_pose  # noqa: E402
from zhang_calib.core.tools.cycles_fisheye import CyclesFisheyeSettings, equidistant_intrinsics, pixels_of_rays  # noqa: E402
from zhang_calib.core.patterns import BoardSpec  # noqa: E402
from zhang_calib.core.rotation import matrix_to_rodrigues, rodrigues_to_matrix  # noqa: E402
from zhang_calib.core.lens.undistort import pixels_from_rays  # noqa: E402
from tests.cycles_board import board_in_grey_room  # noqa: E402

SPEC = BoardSpec("chessboard", 9, 6, 0.03)
VIEWS = 14
SAMPLES = 64
BLUR_PX = 0.7
READ_NOISE = 0.5  # grey levels
PHOTON_GAIN = 0.045  # variance per grey level of signal: 3 levels of noise at 200, a clean daylight photo
JPEG_QUALITY = 85
SEED = 2027
WORLD_GREY = 0.18  # linear: about 118 of 255 through the Standard view transform


def equisolid_polynomial(f_mm: float, r_max_mm: float) -> tuple[float, ...]:
    """Cycles' (k0..k4) for an equisolid lens, r = 2 f sin(theta / 2), fitted over 0..r_max (k0 = 0)."""
    r = np.linspace(0.0, r_max_mm, 400)
    theta = 2.0 * np.arcsin(np.clip(r / (2.0 * f_mm), -1.0, 1.0))
    design = np.stack([r ** p for p in range(1, 5)], axis=-1)
    k = np.linalg.lstsq(design, -theta, rcond=None)[0]
    return (0.0,) + tuple(float(c) for c in k)


def cameras(scale: int = 1):
    """{name: (panorama_type, CyclesFisheyeSettings, a function rays (N, 3) -> pixels (N, 2) and ok)};
    `scale` multiplies the resolutions (the fields of view stay)."""
    eq_fov = math.radians(190.0)
    side = 1200 * scale
    equidistant = CyclesFisheyeSettings((0.0,) * 5, eq_fov, 36.0, 36.0, 0.012, -0.008, side, side, 1.0, 1.0, 12.0)
    K_eq = equidistant_intrinsics(side, side, eq_fov, equidistant.shift_x, equidistant.shift_y)

    def eq_pixels(rays):
        uv, ok = pixels_from_rays(K_eq, np.zeros(6), rays, "fisheye")
        radius = np.hypot((uv[:, 0] - K_eq[0, 2]) / K_eq[0, 0], (uv[:, 1] - K_eq[1, 2]) / K_eq[1, 1])
        return uv, ok & (radius < eq_fov / 2)

    # 200 degrees across the diagonal of a 4:3 frame 36 mm wide: its corner, 22.5 mm out, at 100 degrees.
    f_mm = 22.5 / (2 * math.sin(math.radians(50.0)))
    polynomial = CyclesFisheyeSettings(equisolid_polynomial(f_mm, 23.0), math.radians(220.0), 36.0, 27.0,
                                       -0.011, 0.016, 1280 * scale, 960 * scale, 1.0, 1.0, f_mm)

    def poly_pixels(rays):
        uv = pixels_of_rays(polynomial, rays)
        return uv, np.all(np.isfinite(uv), axis=1)

    return {"equidistant": ("FISHEYE_EQUIDISTANT", equidistant, eq_pixels),
            "polynomial": ("FISHEYE_LENS_POLYNOMIAL", polynomial, poly_pixels)}


def poses(rng, to_pixels, size, max_deg, count):
    """`count` board poses (rvec, tvec) whose corners are all inside the image (8 px margin) and within
    max_deg of the axis; half of them far out in the field, facing the camera, tilted up to 45 degrees."""
    board = SPEC.object_points()
    centre = board.mean(axis=0)
    span = np.ptp(board, axis=0).max()
    out = []
    while len(out) < count:
        far = len(out) % 2 == 1
        theta = math.radians(rng.uniform(0.55, 0.95) * max_deg if far else rng.uniform(0.0, 0.55) * max_deg)
        phi = rng.uniform(-math.pi, math.pi)
        direction = np.array([math.sin(theta) * math.cos(phi), math.sin(theta) * math.sin(phi), math.cos(theta)])
        distance = 0.5 * span / math.tan(math.radians(rng.uniform(22, 40)) / 2)
        z = direction
        x = np.cross([0.0, 1.0, 0.0] if abs(z[1]) < 0.9 else [1.0, 0.0, 0.0], z)
        x /= np.linalg.norm(x)
        R_face = np.column_stack([x, np.cross(z, x), z])
        axis = rng.normal(size=2)
        axis /= np.linalg.norm(axis)
        R_tilt = rodrigues_to_matrix(np.array([axis[0], axis[1], 0.0]) * math.radians(rng.uniform(0, 45)))
        R_spin = rodrigues_to_matrix(np.array([0.0, 0.0, rng.uniform(-math.pi, math.pi)]))
        R = R_face @ R_tilt @ R_spin
        t = distance * direction - R @ np.array([centre[0], centre[1], 0.0])
        camera_points = board @ R[:, :2].T + t
        angles = np.degrees(np.arctan2(np.hypot(camera_points[:, 0], camera_points[:, 1]), camera_points[:, 2]))
        uv, ok = to_pixels(camera_points)
        w, h = size
        margin = 16
        if (not ok.all() or angles.max() > max_deg or uv.min() < margin or uv[:, 0].max() > w - 1 - margin
                or uv[:, 1].max() > h - 1 - margin):
            continue
        out.append((matrix_to_rodrigues(R), t, uv))
    return out


def set_up_scene():
    return board_in_grey_room(SPEC.board(), pixels_per_square=64, samples=SAMPLES, grey=WORLD_GREY)


def fisheye_camera(scene, panorama_type: str, s: CyclesFisheyeSettings):
    cam = bpy.data.cameras.new(panorama_type)
    cam.type = "PANO"
    cam.panorama_type = panorama_type
    for i, value in enumerate(s.polynomial):
        setattr(cam, f"fisheye_polynomial_k{i}", value)
    cam.fisheye_fov, cam.lens = s.fisheye_fov, s.lens
    cam.sensor_fit, cam.sensor_width, cam.sensor_height = "HORIZONTAL", s.sensor_width, s.sensor_height
    cam.shift_x, cam.shift_y = s.shift_x, s.shift_y
    cam.clip_start = 0.01
    obj = bpy.data.objects.new(panorama_type, cam)
    scene.collection.objects.link(obj)
    scene.camera = obj
    render = scene.render
    render.resolution_x, render.resolution_y, render.resolution_percentage = s.resolution_x, s.resolution_y, 100
    render.pixel_aspect_x, render.pixel_aspect_y = s.pixel_aspect_x, s.pixel_aspect_y
    return obj


def realistic(png16: Path, rng) -> np.ndarray:
    """8-bit grey picture: blurred, with photon and read noise."""
    grey = cv2.imread(str(png16), cv2.IMREAD_UNCHANGED).astype(float) / 257.0
    grey = cv2.GaussianBlur(grey, (0, 0), BLUR_PX)
    noisy = grey + rng.normal(size=grey.shape) * np.sqrt(READ_NOISE ** 2 + PHOTON_GAIN * np.maximum(grey, 0.0))
    return np.clip(np.rint(noisy), 0, 255).astype(np.uint8)


def main() -> None:
    import argparse
    import tempfile

    parser = argparse.ArgumentParser(description="render the fisheye test set")
    parser.add_argument("--keep-clean", metavar="DIR", help="keep the clean 16-bit renders here")
    parser.add_argument("--scale", type=int, default=1, help="multiply the resolutions (default 1)")
    parser.add_argument("--views", type=int, default=VIEWS, help=f"views per camera (default {VIEWS})")
    parser.add_argument("--out", default=str(HERE), help="where to write the set (default: beside this script)")
    args = parser.parse_args()
    out_dir = Path(args.out)
    rng = np.random.default_rng(SEED)
    truth = {"board": SPEC.to_json(), "samples": SAMPLES, "world_grey": WORLD_GREY, "blur_px": BLUR_PX,
             "read_noise": READ_NOISE,
             "photon_gain": PHOTON_GAIN, "jpeg_quality": JPEG_QUALITY, "seed": SEED,
             "blender": bpy.app.version_string, "sets": {}}
    scratch = Path(args.keep_clean or tempfile.mkdtemp(prefix="fisheye-set-"))
    scratch.mkdir(parents=True, exist_ok=True)
    for name, (panorama_type, settings, to_pixels) in cameras(args.scale).items():
        folder = out_dir / name
        folder.mkdir(parents=True, exist_ok=True)
        size = (settings.resolution_x, settings.resolution_y)
        max_deg = 88.0 if name == "equidistant" else 96.0
        views = []
        for i, (rvec, tvec, uv) in enumerate(poses(rng, to_pixels, size, max_deg, args.views), start=1):
            scene = set_up_scene()
            obj = fisheye_camera(scene, panorama_type, settings)
            obj.matrix_world = Matrix(matrix_world_from_pose(rvec, tvec).tolist())
            png = scratch / f"{name}{i:02d}.png"
            if not png.is_file():
                scene.render.filepath = str(png)
                bpy.ops.render.render(write_still=True)
            picture = realistic(png, rng)
            out = folder / f"view{i:02d}.jpg"
            cv2.imwrite(str(out), picture, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
            views.append({"name": out.name, "rvec": rvec.tolist(), "tvec": tvec.tolist(),
                          "matrix_world": matrix_world_from_pose(rvec, tvec).tolist(), "corners_px": uv.tolist()})
            print(f"{name} {out.name}: corners {uv.min(axis=0).round(1)} .. {uv.max(axis=0).round(1)}")
        truth["sets"][name] = {"panorama_type": panorama_type, "settings": settings.as_dict(), "views": views}
    (out_dir / "truth.json").write_text(json.dumps(truth, indent=1) + "\n")


if __name__ == "__main__":
    main()
