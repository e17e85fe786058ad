"""`calibrate` as a user times it, against OpenCV, on 30 VGA photos: whole processes, side by side.

    .venv/bin/python bench/auto_speed.py [--photos 30] [--repeat 3] [--folder DIR]

The photos: 30 synthetic 640 x 480 JPEGs of a 9 x 6 chessboard (25 mm squares) through a lens with
OpenCV's sample camera's distortion (k1 = -0.28, k2 = 0.09: a webcam's barrel), each warped at 2x and
area-averaged (detect/synthetic.py), then distorted through the lens, blurred by 0.8 px and given 2
grey levels of noise. Or --folder: any folder of 9 x 6 chessboard photos (25 mm squares).

Python's compiled bytecode is cached, as after a user's first run (bench/process.py does the same):
every process may write it, into the temporary folder (PYTHONPYCACHEPREFIX; PYTHONDONTWRITEBYTECODE is
removed from the environment), and each command runs once untimed before the timed runs.

Each run is a fresh process, timed from its start to its exit (wall) and by the processor time it
and the processes it waited for used (user + system: what load on the machine does not inflate much;
a pool's workers, forked by a forkserver, are not counted), the runs interleaved so that load on
the machine falls on all of them alike; the best of --repeat is kept. Every run must calibrate from
as many photos as OpenCV found (the same photos, the same 54 corners each):

- OpenCV: `cv2.findChessboardCorners` (adaptive threshold, normalised) + `cornerSubPix` (11 x 11)
  on every photo in turn, then `cv2.calibrateCamera` (5 coefficients), in `python -c`;
- ours: `python -m zhang_calib calibrate FOLDER ... --no-cache -o result.json` with `--model brown`
  and with `--model auto` (the default), detection included;
- ours from the saved observations (`calibrate OBS.json`), brown and auto: the calibration alone;
- `--model auto` on 150 synthetic views of a 14 x 10 board (`core.synthetic.random_scene`, 21,000
  corners: past core/trust/candidate_fits.py's POOL_MIN_POINTS) with `--workers 1` and with both cores.

It prints the seconds, processor seconds and the ratios the docs quote (docs/theory.md, "How fast `auto` is"), and the
load average while measuring (the machine may be shared: the ratios are what counts).
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import cv2  # noqa: E402

from zhang_calib.core.lens.undistort import undistort_pixels  # noqa: E402
from zhang_calib.core.patterns import BoardSpec  # noqa: E402
from zhang_calib.detect.synthetic import add_noise, pose_homography, render_view  # noqa: E402
from zhang_calib.targets import render_pattern  # noqa: E402

SPEC = BoardSpec("chessboard", 9, 6, "25mm")
SIZE = (640, 480)
K = np.array([[535.0, 0.0, 322.0], [0.0, 536.0, 245.0], [0.0, 0.0, 1.0]])
FULL = np.array([-0.28, 0.09, 1e-3, -5e-4, 0.0, 0.0])  # k1 k2 p1 p2 k3 k4

OPENCV = """
import glob, sys, cv2, numpy as np
files = sorted(glob.glob(sys.argv[1] + '/*.jpg'))
grid = np.zeros((54, 3), np.float32); grid[:, :2] = np.mgrid[0:9, 0:6].T.reshape(-1, 2) * 0.025
found_points, size = [], None
for name in files:
    gray = cv2.imread(name, cv2.IMREAD_GRAYSCALE); size = gray.shape[::-1]
    ok, corners = cv2.findChessboardCorners(gray, (9, 6), cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
    if ok:
        cv2.cornerSubPix(gray, corners, (11, 11), (-1, -1), (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 1e-3))
        found_points.append(corners)
rms, K, dist, _, _ = cv2.calibrateCamera([grid] * len(found_points), found_points, size, None, None)
print(len(found_points), rms)
"""


def distorted_photo(seed: int) -> np.ndarray:
    """One grey photo of the board through the lens: an ideal render, resampled through the distortion."""
    rng = np.random.default_rng(seed)
    centre = SPEC.object_points().mean(axis=0)
    for _ in range(100):
        R, _ = cv2.Rodrigues(np.array([rng.uniform(-0.6, 0.6), rng.uniform(-0.6, 0.6), rng.uniform(-0.4, 0.4)]))
        target = np.array([rng.uniform(-0.09, 0.09), rng.uniform(-0.06, 0.06), rng.uniform(0.33, 0.5)])
        t = target - R @ np.array([centre[0], centre[1], 0.0])
        H = pose_homography(K, cv2.Rodrigues(R)[0].ravel(), t)
        corners = np.column_stack([SPEC.object_points(), np.ones(54)]) @ H.T
        ideal = corners[:, :2] / corners[:, 2:]
        if ideal.min() > 25 and ideal[:, 0].max() < SIZE[0] - 25 and ideal[:, 1].max() < SIZE[1] - 25:
            break
    image, ppm, origin = render_pattern(SPEC, 60)
    flat = render_view(image, ppm, origin, H, SIZE, supersample=2)
    u, v = np.meshgrid(np.arange(SIZE[0], dtype=float), np.arange(SIZE[1], dtype=float))
    source, _ = undistort_pixels(K, FULL, np.stack([u, v], axis=-1))
    warped = cv2.remap(flat, source[..., 0].astype(np.float32), source[..., 1].astype(np.float32), cv2.INTER_LINEAR,
                       borderMode=cv2.BORDER_CONSTANT, borderValue=160)
    return add_noise(warped, 2.0, seed, blur_sigma=0.8)


ENV = dict(os.environ)
ENV.pop("PYTHONDONTWRITEBYTECODE", None)


def timed(command: list[str]) -> tuple[float, float, str]:
    """(wall seconds, processor seconds of the process and its waited-for children, its stdout)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(command, cwd=ROOT, env=ENV, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(command[:4])} ... failed:\n{done.stderr[-2000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return seconds, cpu, done.stdout


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--photos", type=int, default=30)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--folder", help="a folder of 9 x 6 chessboard photos instead of the synthetic ones")
    args = parser.parse_args()
    python = sys.executable
    with tempfile.TemporaryDirectory() as work:
        work = Path(work)
        ENV["PYTHONPYCACHEPREFIX"] = str(work / "bytecode")
        folder = Path(args.folder) if args.folder else work / "photos"
        if not args.folder:
            folder.mkdir()
            for k in range(args.photos):
                cv2.imwrite(str(folder / f"view{k:02d}.jpg"), distorted_photo(k), [cv2.IMWRITE_JPEG_QUALITY, 92])
        board = ["--pattern", "chessboard", "--cols", "9", "--rows", "6", "--square", "25mm"]
        obs = work / "obs.json"
        subprocess.run([python, "-m", "zhang_calib", "detect", str(folder), *board, "--no-cache", "-o", str(obs)],
                       cwd=ROOT, env=ENV, check=True, capture_output=True)
        many = work / "many.json"
        from zhang_calib.core.io import save_observations
        from zhang_calib.core.synthetic import random_scene

        save_observations(random_scene(150, 14, 10, np.random.default_rng(1), noise_px=0.3)[0], many)
        runs = {
            "OpenCV: findChessboardCorners + cornerSubPix + calibrateCamera": [python, "-c", OPENCV, str(folder)],
            "ours, photos, --model brown": [python, "-m", "zhang_calib", "calibrate", str(folder), *board,
                                            "--no-cache", "--model", "brown", "-o", str(work / "b.json")],
            "ours, photos, --model auto": [python, "-m", "zhang_calib", "calibrate", str(folder), *board,
                                           "--no-cache", "-o", str(work / "a.json")],
            "ours, observations, --model brown": [python, "-m", "zhang_calib", "calibrate", str(obs), "--model",
                                                  "brown", "-o", str(work / "ob.json")],
            "ours, observations, --model auto": [python, "-m", "zhang_calib", "calibrate", str(obs),
                                                 "-o", str(work / "oa.json")],
            "ours, 150 views, --model auto --workers 1": [python, "-m", "zhang_calib", "calibrate", str(many),
                                                         "--workers", "1", "-o", str(work / "m1.json")],
            "ours, 150 views, --model auto (both cores)": [python, "-m", "zhang_calib", "calibrate", str(many),
                                                          "-o", str(work / "m2.json")],
        }
        best = {label: float("inf") for label in runs}
        best_cpu = {label: float("inf") for label in runs}
        loads = []
        found = {}
        for command in runs.values():  # untimed: each command's bytecode written, the files in the page cache
            timed(command)
        for _ in range(args.repeat):
            for label, command in runs.items():
                seconds, cpu, out = timed(command)
                best[label] = min(best[label], seconds)
                best_cpu[label] = min(best_cpu[label], cpu)
                loads.append(os.getloadavg()[0])
                if command[1] == "-c":
                    found[label] = int(out.split()[0])
                elif "photos" in label:
                    found[label] = len(json.loads(Path(command[command.index("-o") + 1]).read_text())["views"])
        counts = set(found.values())
        if len(counts) != 1:
            raise SystemExit(f"the runs calibrated from different numbers of photos: {found}")
    opencv = best[next(iter(runs))]
    opencv_cpu = best_cpu[next(iter(runs))]
    print(f"## {args.photos if not args.folder else 'the'} photos, {os.cpu_count()} cores, OpenCV {cv2.__version__}, "
          f"best of {args.repeat} whole-process runs; every run calibrated from {counts.pop()} photos")
    print("| run | seconds | / OpenCV | processor seconds | / OpenCV |")
    print("|---|---|---|---|---|")
    for label, seconds in best.items():
        print(f"| {label} | {seconds:.2f} | {seconds / opencv:.2f}x | {best_cpu[label]:.2f} | "
              f"{best_cpu[label] / opencv_cpu:.2f}x |")

    def ratio(table, a, b):
        return table[a] / table[b]

    pa, pb = "ours, photos, --model auto", "ours, photos, --model brown"
    oa, ob = "ours, observations, --model auto", "ours, observations, --model brown"
    print(f"auto / brown: {ratio(best, pa, pb):.2f}x with detection, {ratio(best, oa, ob):.2f}x from the "
          f"observations (processor time: {ratio(best_cpu, pa, pb):.2f}x, {ratio(best_cpu, oa, ob):.2f}x)")
    m2, m1 = "ours, 150 views, --model auto (both cores)", "ours, 150 views, --model auto --workers 1"
    print(f"150 views, both cores / one: {ratio(best, m2, m1):.2f}x")
    print(f"load average while measuring: {min(loads):.1f} to {max(loads):.1f} (other work shares the cores)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
