"""The lens grid on rendered photos: `calibrate --grid` on a Cycles render of the chart through a known
lens, against a 20-view board calibration of renders through the same lens (docs/lens-grid.md).

    .venv/bin/python bench/grid_renders.py [--out DIR] [--lens brown|anamorphic|all]

Needs Blender as a Python module (bpy 5.0.1). What it does:

1. The chart: `pattern chessboard --fill-frame --focal-mm 30 --sensor-mm 36 --distance 2m
   --image-size 1280x960` (38 x 29 inner corners of 80 mm, marker dots), written to DIR/<lens>/chart.json;
   for the anamorphic lens `--focal-mm 22.56`, the focal length whose view across is the lens's (its
   squeeze widens it: 38 x 29 corners of 106.4 mm). The board: `pattern chessboard --cols 11 --rows 8
   --square 20mm`, DIR/board.json.
2. Pinhole renders (Cycles, CPU, 16 samples, 16-bit grey PNG, an emission plane over a grey world: the
   Blender layer's board plane, blender/scene/board_plane.py): the chart straight-on at 2 m (tilted
   1 degree, rolled 1.5), the chart tilted 30 degrees at 1.8 m, and 20 views of an ordinary board (an
   11 x 8 chessboard of 20 mm squares, an A4 sheet) tilted 15 to 45 degrees, 0.3 to 0.65 m away, its
   centre anywhere in the frame and all of its corners 16 px inside it. The pinhole frame is larger than
   the 1280 x 960 photo (the same focal length in pixels), so that it holds every ray the distorted
   photo sees.
3. The lens: each photo is the pinhole render resampled through the true lens (cv2.remap, bilinear):
   the photo's pixel p shows the pinhole render at the pinhole pixel of p's ray, which the true lens's
   inverse gives (core/lens/undistort.py: rays_from_pixels). Then a 0.7 px Gaussian blur (a lens's
   softness), photon and read noise (sqrt(0.5^2 + 0.045 I) grey levels, seeded), 8-bit JPEG at quality 90
   (DIR/<lens>/grid.jpg, tilted.jpg, board/view01.jpg ..., and truth.json: the lens, every photo's pose
   and the true pixel of every board corner in it).
   The lenses (LENSES): `brown` k1 -0.15, k2 0.04, p1 3e-4, p2 -2e-4, the principal point (6.3, -4.2) px
   off centre, f 1066.67 px (30 mm on 36 mm across 1280 px); `anamorphic`: 3DE's Anamorphic Standard,
   Degree 4, with a 1.33 squeeze (fx = fy / 1.33) and unequal x and y distortion.
4. The calibrations, run as a user would, by the CLI (`python -m zhang_calib calibrate`), each with the
   true lens's model and again with `--model auto` where said: the straight-on shot with `--grid
   --focal-mm 30 --sensor-mm 36` (the anamorphic: `--focal-px`, fy), and with a focal length 1% long (a
   lens's marking is its nominal focal length); the straight-on and the tilted shot with the focal length
   given and with it measured (`--grid` alone); the 20 board views.
5. Each against the truth: how far the lens puts a ray from where the true lens puts it, over a 16 px grid
   on the whole frame, after the camera rotation that best re-aligns the two (core/synthetic.py:
   aligned_error, as bench/grid.py), its RMS, 95th percentile and maximum; the focal length's error
   (fy, and fx for the anamorphic); the principal point's. A check of the renders themselves: the
   detected corners of each photo against the true lens's projection of the board (their RMS).

Renders already in DIR are reused (the random numbers are drawn in the same order either way). With
`--draws N` the same renders are given N - 1 more draws of the noise (DIR/<lens>/draw1 ...), and a summary
over them follows each lens's table.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import cv2  # noqa: E402

from zhang_calib.core.io import load_calibration, load_observations  # noqa: E402
from zhang_calib.core.lens.distortion import full_vector  # noqa: E402
from zhang_calib.core.lens.undistort import pixels_from_rays, rays_from_pixels  # noqa: E402
from zhang_calib.core.patterns import BoardSpec, load_board_json  # noqa: E402
from zhang_calib.core.rotation import matrix_to_rodrigues, rodrigues_to_matrix  # noqa: E402
from zhang_calib.core.synthetic import aligned_error  # noqa: E402

W, H = 1280, 960
FOCAL_MM, SENSOR_MM, DISTANCE_M = 30.0, 36.0, 2.0
F_PX = FOCAL_MM / SENSOR_MM * W
BOARD = BoardSpec("chessboard", 11, 8, 0.02)
BOARD_VIEWS = 20
SAMPLES = 16
BLUR_PX = 0.7
JPEG_QUALITY = 90
READ_NOISE, PHOTON_GAIN = 0.5, 0.045
WORLD_GREY = 0.18
SEED = 2041
CX, CY = (W - 1) / 2 + 6.3, (H - 1) / 2 - 4.2

#: name: (model, K, {coefficient: value}).
LENSES = {
    "brown": ("brown", np.array([[F_PX, 0.0, CX], [0.0, F_PX, CY], [0.0, 0.0, 1.0]]),
              {"k1": -0.15, "k2": 0.04, "p1": 3e-4, "p2": -2e-4}),
    "anamorphic": ("anamorphic4", np.array([[F_PX / 1.33, 0.0, CX], [0.0, F_PX, CY], [0.0, 0.0, 1.0]]),
                   {"cx02": 0.08, "cy02": 0.12, "cx22": 0.01, "cy22": 0.015, "cx04": 0.01, "cy04": 0.02,
                    "squeeze": 1.33}),
}


def cli(*args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run([sys.executable, "-m", "zhang_calib", *args], capture_output=True, text=True, env=env)


def checked(run: subprocess.CompletedProcess) -> subprocess.CompletedProcess:
    if run.returncode != 0:
        raise SystemExit(f"{' '.join(run.args[2:])} failed ({run.returncode}):\n{run.stderr}")
    return run


def truth_of(name: str):
    model, K, coefficients = LENSES[name]
    return model, K, full_vector(model, coefficients)


def chart_focal_mm(name: str) -> float:
    """The focal length `pattern --fill-frame` is given for lens `name`: the one whose view across is the
    lens's (36 fx / W mm on the 36 mm sensor; an anamorphic's view across is its squeeze times wider)."""
    return SENSOR_MM * LENSES[name][1][0, 0] / W


def pinhole_frame(lenses) -> tuple[int, int]:
    """The pinhole render's (W0, H0): its centre on the lens's axis, large enough for every ray of the
    photo's border, through any of `lenses`, with 8 px to spare."""
    border = np.concatenate([np.stack([np.arange(W), np.full(W, y)], -1) for y in (-0.5, H - 0.5)]
                            + [np.stack([np.full(H, x), np.arange(H)], -1) for x in (-0.5, W - 0.5)]).astype(float)
    half = np.zeros(2)
    for name in lenses:
        model, K, full = truth_of(name)
        rays, ok = rays_from_pixels(K, full, border, model)
        assert ok.all()
        half = np.maximum(half, np.abs(rays[:, :2] / rays[:, 2:] * F_PX).max(axis=0))
    return tuple(int(2 * math.ceil(h + 8)) for h in half)


def facing_pose(spec: BoardSpec, tilt_deg: float, axis_deg: float, roll_deg: float, distance: float,
                aim_px=(0.0, 0.0)):
    """(rvec, tvec) of a board whose centre is `distance` along the pinhole ray of `aim_px` (pixels from
    the axis), tilted `tilt_deg` about an in-plane axis at `axis_deg`, rolled `roll_deg`."""
    points = spec.object_points()
    centre = np.array([*points.mean(axis=0), 0.0])
    direction = np.array([aim_px[0] / F_PX, aim_px[1] / F_PX, 1.0])
    direction /= np.linalg.norm(direction)
    z = direction
    x = np.cross([0.0, 1.0, 0.0], z)
    x /= np.linalg.norm(x)
    R_face = np.column_stack([x, np.cross(z, x), z])
    a = math.radians(axis_deg)
    R_tilt = rodrigues_to_matrix(np.array([math.cos(a), math.sin(a), 0.0]) * math.radians(tilt_deg))
    R_roll = rodrigues_to_matrix(np.array([0.0, 0.0, math.radians(roll_deg)]))
    R = R_face @ R_tilt @ R_roll
    return matrix_to_rodrigues(R), distance * direction - R @ centre


def true_pixels(spec: BoardSpec, rvec, tvec, name: str) -> np.ndarray:
    """(N, 2) where the true lens puts each board point; NaN outside the photo."""
    model, K, full = truth_of(name)
    points = spec.object_points()
    camera = np.column_stack([points, np.zeros(len(points))]) @ rodrigues_to_matrix(rvec).T + tvec
    uv, ok = pixels_from_rays(K, full, camera, model)
    inside = ok & (uv[:, 0] > -0.5) & (uv[:, 0] < W - 0.5) & (uv[:, 1] > -0.5) & (uv[:, 1] < H - 0.5)
    uv[~inside] = np.nan
    return uv


def board_poses(rng, name: str, count: int):
    """`count` board poses whose every corner is 16 px inside the photo through lens `name`."""
    out = []
    while len(out) < count:
        aim = (rng.uniform(-0.4, 0.4) * W, rng.uniform(-0.4, 0.4) * H)
        pose = facing_pose(BOARD, rng.uniform(15, 45), rng.uniform(0, 360), rng.uniform(-30, 30),
                           rng.uniform(0.3, 0.65), aim)
        uv = true_pixels(BOARD, *pose, name)
        if np.isfinite(uv).all() and uv.min() > 16 and uv[:, 0].max() < W - 17 and uv[:, 1].max() < H - 17:
            out.append(pose)
    return out


def render(spec: BoardSpec, rvec, tvec, size: tuple[int, int], path: Path, pixels_per_square: int) -> None:
    """A pinhole Cycles render of the board at pose (rvec, tvec), `size` pixels, f = F_PX, its
    principal point at the frame's centre; 16-bit grey PNG."""
    import bpy
    from mathutils import Matrix

    from zhang_calib.core.tools.blender_camera import matrix_world_from_pose

    from tests.cycles_board import board_in_grey_room

    scene = board_in_grey_room(spec.board(), pixels_per_square=pixels_per_square, samples=SAMPLES, grey=WORLD_GREY)
    r = scene.render
    r.resolution_x, r.resolution_y, r.resolution_percentage = size[0], size[1], 100
    cam = bpy.data.cameras.new("pinhole")
    cam.sensor_fit, cam.sensor_width = "HORIZONTAL", SENSOR_MM
    cam.lens = F_PX * SENSOR_MM / size[0]
    cam.clip_start = 0.01
    obj = bpy.data.objects.new("pinhole", cam)
    scene.collection.objects.link(obj)
    scene.camera = obj
    obj.matrix_world = Matrix(matrix_world_from_pose(rvec, tvec).tolist())
    r.filepath = str(path)
    bpy.ops.render.render(write_still=True)


def through_lens(pinhole_png: Path, name: str, rng) -> np.ndarray:
    """The 8-bit photo through lens `name` of a pinhole render (module docstring, 3)."""
    model, K, full = truth_of(name)
    picture = cv2.imread(str(pinhole_png), cv2.IMREAD_UNCHANGED).astype(np.float32) / 257.0
    H0, W0 = picture.shape
    pixels = np.stack(np.meshgrid(np.arange(W), np.arange(H)), -1).reshape(-1, 2).astype(float)
    rays, ok = rays_from_pixels(K, full, pixels, model)
    assert ok.all()
    source = rays[:, :2] / rays[:, 2:] * F_PX + np.array([(W0 - 1) / 2, (H0 - 1) / 2])
    assert source.min() > 0 and source[:, 0].max() < W0 - 1 and source[:, 1].max() < H0 - 1
    map_x = source[:, 0].reshape(H, W).astype(np.float32)
    map_y = source[:, 1].reshape(H, W).astype(np.float32)
    grey = cv2.remap(picture, map_x, map_y, cv2.INTER_LINEAR).astype(float)
    grey = cv2.GaussianBlur(grey, (0, 0), BLUR_PX)
    noisy = grey + rng.normal(size=grey.shape) * np.sqrt(READ_NOISE ** 2 + PHOTON_GAIN * np.maximum(grey, 0.0))
    return np.clip(np.rint(noisy), 0, 255).astype(np.uint8)


def draw_folder(out: Path, name: str, draw: int) -> Path:
    return out / name if draw == 0 else out / name / f"draw{draw}"


def make_set(out: Path, name: str, draw: int = 0) -> dict:
    """Render (or reuse) lens `name`'s photos in draw_folder(); return their truth (also written as
    truth.json). Every draw has the same poses and renders; a draw past the first its own noise."""
    folder = draw_folder(out, name, draw)
    (folder / "board").mkdir(parents=True, exist_ok=True)
    (out / "pinhole").mkdir(parents=True, exist_ok=True)
    chart = load_board_json(out / name / "chart.json")
    size = pinhole_frame([name])
    rng = np.random.default_rng([SEED, list(LENSES).index(name)])
    chart_shots = {"grid": facing_pose(chart, 1.0, 35.0, 1.5, DISTANCE_M),
                   "tilted": facing_pose(chart, 30.0, 20.0, 0.0, 0.9 * DISTANCE_M)}
    board = board_poses(rng, name, BOARD_VIEWS)
    if draw:
        rng = np.random.default_rng([SEED, list(LENSES).index(name), draw])
    shots = [(chart, f"{k}.jpg", pose, 64) for k, pose in chart_shots.items()]
    shots += [(BOARD, f"board/view{i:02d}.jpg", pose, 96) for i, pose in enumerate(board, start=1)]
    truth = {"lens": name, "model": LENSES[name][0], "K": LENSES[name][1].tolist(), "distortion": LENSES[name][2],
             "image_size": [W, H], "pinhole_size": list(size), "photos": {}}
    seconds = []
    for spec, photo, (rvec, tvec), pps in shots:
        # The pinhole render depends on the board, the frame and the pose only.
        key = f"{json.dumps(spec.to_json())} {size} {rvec.round(8).tolist()} {tvec.round(8).tolist()}"
        pinhole = out / "pinhole" / f"{hashlib.sha1(key.encode()).hexdigest()[:12]}.png"
        if not pinhole.is_file():
            t = time.perf_counter()
            render(spec, rvec, tvec, size, pinhole, pps)
            seconds.append(time.perf_counter() - t)
        picture = through_lens(pinhole, name, rng)
        cv2.imwrite(str(folder / photo), picture, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
        truth["photos"][photo] = {"rvec": rvec.tolist(), "tvec": tvec.tolist(),
                                  "corners_px": [None if not np.isfinite(p).all() else p.tolist()
                                                 for p in true_pixels(spec, rvec, tvec, name)]}
    if seconds:
        print(f"{name}: {len(seconds)} renders of {size[0]} x {size[1]}, median {np.median(seconds):.1f} s")
    (folder / "truth.json").write_text(json.dumps(truth) + "\n")
    return truth


def _stats(error: np.ndarray) -> dict:
    e = error[np.isfinite(error)]
    return {"rms": float(np.sqrt(np.mean(e ** 2))), "p95": float(np.percentile(e, 95)), "max": float(e.max())}


def detection_rms(obs_path: Path, truth: dict) -> float:
    """RMS px of the detected corners against the true lens's projection, over every photo."""
    obs = load_observations(obs_path)
    residuals = []
    for view in obs.views:
        corners = truth["photos"][next(p for p in truth["photos"] if Path(p).name == Path(view.name).name)]
        true = np.array([corners["corners_px"][i] for i in view.point_ids], dtype=float)
        residuals.append(view.image_points - true)
    r = np.concatenate(residuals)
    return float(np.sqrt(np.mean(np.sum(r ** 2, axis=1))))


def measure(out: Path, name: str, truth: dict, draw: int = 0) -> list[dict]:
    model, K, full = truth_of(name)
    folder = draw_folder(out, name, draw)
    if model == "brown":
        focal = ["--focal-mm", f"{FOCAL_MM:g}", "--sensor-mm", f"{SENSOR_MM:g}"]
        long = ["--focal-mm", f"{1.01 * FOCAL_MM:g}", "--sensor-mm", f"{SENSOR_MM:g}"]
    else:
        focal, long = ["--focal-px", f"{K[1, 1]:.4f}"], ["--focal-px", f"{1.01 * K[1, 1]:.4f}"]
    chart = str(out / name / "chart.json")
    grid = ["--board", chart, "--grid"]
    board = ["board", "--board", str(out / "board.json")]
    runs = [("grid, 1 shot, focal length given", ["grid.jpg", *grid, *focal], model),
            ("grid, 1 shot, focal length given 1% long", ["grid.jpg", *grid, *long], model),
            ("grid, 1 shot, focal length given, --model auto", ["grid.jpg", *grid, *focal], "auto"),
            ("grid + tilted shot, focal length given", ["grid.jpg", "tilted.jpg", *grid, *focal], model),
            ("grid + tilted shot, focal length measured", ["grid.jpg", "tilted.jpg", *grid], model),
            (f"board, {BOARD_VIEWS} tilted views", board, model),
            (f"board, {BOARD_VIEWS} tilted views, --model auto", board, "auto")]
    rows = []
    for i, (label, args, asked) in enumerate(runs):
        result, obs = folder / f"lens{i}.json", folder / f"lens{i}-observations.json"
        t = time.perf_counter()
        checked(cli("calibrate", *[str(folder / a) if a.endswith(".jpg") or a == "board" else a for a in args],
                    "--model", asked, "-o", str(result), "--observations-out", str(obs),
                    "--cache-dir", str(out / "cache"), "--force"))
        seconds = time.perf_counter() - t
        cal = load_calibration(result)
        error = aligned_error(cal.K, full_vector(cal.model, cal.distortion), cal.model, K, full, model, (W, H))
        rows.append({"label": label, "model": cal.model, **_stats(error), "fy": cal.K[1, 1] - K[1, 1],
                     "fy_std": cal.std.get("fy"), "fx": cal.K[0, 0] - K[0, 0],
                     "pp": (cal.K[:2, 2] - K[:2, 2]).tolist(), "pp_std": [cal.std.get("cx"), cal.std.get("cy")],
                     "rms_px": cal.rms_px, "detected": detection_rms(obs, truth), "seconds": seconds,
                     "corners": sum(len(v.point_ids) for v in load_observations(obs).views)})
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="/tmp/zhang-calib-grid-renders", help="where the renders and the "
                        "results go (default /tmp/zhang-calib-grid-renders); renders there are reused")
    parser.add_argument("--lens", choices=[*LENSES, "all"], default="all")
    parser.add_argument("--draws", type=int, default=1, help="draws of the noise on the same renders (default 1); "
                        "past the first, a summary over them")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    checked(cli("pattern", "chessboard", "--cols", str(BOARD.cols), "--rows", str(BOARD.rows), "--square",
                f"{BOARD.square * 1000:g}mm", "-o", str(out / "board.svg"), "--force"))
    names = list(LENSES) if args.lens == "all" else [args.lens]
    for name in names:
        (out / name).mkdir(exist_ok=True)
        checked(cli("pattern", "chessboard", "--fill-frame", "--focal-mm", f"{chart_focal_mm(name):.2f}", "--sensor-mm",
                    f"{SENSOR_MM:g}", "--distance", f"{DISTANCE_M:g}m", "--image-size", f"{W}x{H}",
                    "-o", str(out / name / "chart.svg"), "--force"))
        truth = make_set(out, name)
        rows = measure(out, name, truth)
        model, K, full = truth_of(name)
        draws = [rows] + [measure(out, name, make_set(out, name, d), d) for d in range(1, args.draws)]
        print(f"\n{name} lens ({model}), {W} x {H}, f {K[1, 1]:.2f} px; the error over the frame, aligned, px")
        print("| calibration | model | corners | detected vs true, RMS | RMS | p95 | max | fy error (its std) | "
              + ("fx error | " if model != "brown" else "") + "principal point error (its std) |")
        print("|---|---|---|---|---|---|---|---|" + ("---|" if model != "brown" else "") + "---|")
        for r in rows:
            std = "/".join("-" if s is None else f"{s:.2f}" for s in r["pp_std"])
            fy_std = "given" if r["fy_std"] is None else f"{r['fy_std']:.2f}"
            print(f"| {r['label']} | {r['model']} | {r['corners']} | {r['detected']:.3f} | {r['rms']:.3f} | "
                  f"{r['p95']:.3f} | {r['max']:.3f} | {r['fy']:+.2f} ({fy_std}) | "
                  + (f"{r['fx']:+.2f} | " if model != "brown" else "")
                  + f"{r['pp'][0]:+.2f}, {r['pp'][1]:+.2f} ({std}) |")
        print("calibrate times (s, shared machine): " + ", ".join(f"{r['seconds']:.1f}" for r in rows))
        if args.draws > 1:
            summary(name, draws)


def summary(name: str, draws: list[list[dict]]) -> None:
    """Each calibration's figures over the draws of the noise: median and worst."""
    print(f"\n{name} lens over {len(draws)} draws of the noise: median (worst), px")
    print("| calibration | RMS | p95 | max | fy error, size | principal point error, size |")
    print("|---|---|---|---|---|---|")
    for i, first in enumerate(draws[0]):
        def figure(value):
            v = np.array([value(rows[i]) for rows in draws])
            return f"{np.median(v):.3f} ({v.max():.3f})"
        print(f"| {first['label']} | {figure(lambda r: r['rms'])} | {figure(lambda r: r['p95'])} | "
              f"{figure(lambda r: r['max'])} | {figure(lambda r: abs(r['fy']))} | "
              f"{figure(lambda r: float(np.hypot(*r['pp'])))} |")


if __name__ == "__main__":
    main()
