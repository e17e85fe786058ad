"""Our calibration against cv2.calibrateCamera on the same synthetic views, timed in one run.

    .venv/bin/python bench/solver.py            # OpenCV up to 200 views (about a minute)
    .venv/bin/python bench/solver.py --full     # also OpenCV at 400 views (about 5 minutes more)

For each size it prints both wall times (best of --repeat for ours, one run of OpenCV above 20 views),
the ratio, and the largest difference between the two results: intrinsics in pixels, coefficients,
and RMS. The views are `zhang_calib.core.synthetic.random_scene` (seeded, 5 Brown coefficients,
0.2 px noise, 1280 x 960), so both solvers see identical points.
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

import cv2  # noqa: E402

from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.solve.calibrate import calibrate  # noqa: E402
from zhang_calib.core.synthetic import random_scene  # noqa: E402

SIZES = [(5, (14, 10)), (20, (9, 6)), (100, (14, 10)), (200, (16, 12)), (400, (16, 12))]


def run_ours(obs, repeat: int):
    best = np.inf
    for _ in range(repeat):
        start = time.perf_counter()
        cal = calibrate(obs, CalibrationOptions(model="brown"))
        best = min(best, time.perf_counter() - start)
    return cal, best


def run_opencv(obs):
    board = np.column_stack([obs.board.object_points, np.zeros(len(obs.board.object_points))]).astype(np.float32)
    object_points = [board[v.point_ids] for v in obs.views]
    image_points = [v.image_points.astype(np.float32).reshape(-1, 1, 2) for v in obs.views]
    start = time.perf_counter()
    rms, K, dist, _, _ = cv2.calibrateCamera(object_points, image_points, obs.image_size, None, None, flags=0)
    return (rms, K, dist.ravel()), time.perf_counter() - start


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--full", action="store_true", help="also run OpenCV at 400 views (slow)")
    parser.add_argument("--repeat", type=int, default=3, help="runs of ours per size (best is kept)")
    args = parser.parse_args()
    max_opencv_views = 400 if args.full else 200

    print(f"numpy {np.__version__}, OpenCV {cv2.__version__}, {os.cpu_count()} cores")
    header = "| views x corners | ours (s) | OpenCV (s) | OpenCV / ours | max |d intrinsics| px | max |d coef| | |d RMS| px |"
    print(header)
    print("|" + "---|" * 7)
    for n_views, (cols, rows) in SIZES:
        obs, _, _ = random_scene(n_views, cols, rows, np.random.default_rng(n_views))
        cal, ours = run_ours(obs, args.repeat)
        if n_views <= max_opencv_views:
            (rms, K, dist), theirs = run_opencv(obs)
            d_intrinsics = np.abs(np.array([cal.fx - K[0, 0], cal.fy - K[1, 1], cal.cx - K[0, 2], cal.cy - K[1, 2]])).max()
            ours_coef = np.array([cal.distortion[n] for n in ("k1", "k2", "p1", "p2", "k3")])
            d_coef = np.abs(ours_coef - dist[:5]).max()
            print(
                f"| {n_views} x {cols * rows} | {ours:.3f} | {theirs:.3f} | {theirs / ours:.1f} | "
                f"{d_intrinsics:.1e} | {d_coef:.1e} | {abs(cal.rms_px - rms):.1e} |"
            )
        else:
            print(f"| {n_views} x {cols * rows} | {ours:.3f} | not run (--full) | | | | |")
        sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
