"""Detection speed, measured in one run (docs/detection.md, "Speed").

    .venv/bin/python bench/detect.py [--photos 12] [--megapixels 6]

1. Many photos: ``detect_photos`` over N synthetic photos (JPEG, 9 x 6 chessboard), sequentially
   (workers=1, OpenCV's own threads as they are) and in the process pool (workers = cores). The pool
   is timed twice: cold (its forkserver starts and imports OpenCV) and warm; and with the worker
   count left to detection (the command line's default: in this process while the photos left look
   cheap, then in the pool, warm by then).
2. One 24 MP photo (6000 x 4000): our downscaled detection + full-resolution cornerSubPix against
   plain full-resolution ``findChessboardCornersSB``: time, and how far apart the two sets of corners
   are (the brief asks for 0.1 px), and each against the exact truth.

Synthetic photos are warped at 2x and area-averaged (detect/synthetic.py), blurred by 1 px and
given 2 grey levels of noise, as a sharp real photo would be. About 1-2 minutes on 2 cores.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import cv2  # noqa: E402

from zhang_calib.core.patterns import BoardSpec  # noqa: E402
from zhang_calib.detect import detect_in_gray, detect_photos  # noqa: E402
from zhang_calib.detect.chessboard import SB_FLAGS  # noqa: E402
from zhang_calib.detect.synthetic import add_noise, apply_homography, pose_homography, render_view  # noqa: E402
from zhang_calib.targets import render_pattern  # noqa: E402

SPEC = BoardSpec("chessboard", 9, 6, "25mm")


def synthetic_photo(size: tuple[int, int], seed: int, px_per_square: int, supersample: int = 2):
    """(gray (H, W) uint8, truth (54, 2) px) of a 9 x 6 board filling about half the frame."""
    width, height = size
    rng = np.random.default_rng(seed)
    f = 1.1 * width
    K = np.array([[f, 0, (width - 1) / 2], [0, f, (height - 1) / 2], [0, 0, 1]])
    centre = SPEC.object_points().mean(axis=0)
    R, _ = cv2.Rodrigues(np.array([rng.uniform(-0.4, 0.4), rng.uniform(-0.4, 0.4), rng.uniform(-np.pi, np.pi)]))
    t = np.array([0, 0, 0.42]) - R @ np.array([centre[0], centre[1], 0])
    H = pose_homography(K, cv2.Rodrigues(R)[0].ravel(), t)
    image, ppm, origin = render_pattern(SPEC, px_per_square)
    gray = render_view(image, ppm, origin, H, size, supersample=supersample)
    return add_noise(gray, 2.0, seed, blur_sigma=1.0), apply_homography(H, SPEC.object_points())


def many_photos(count: int, megapixels: float) -> None:
    width = int(round(np.sqrt(megapixels * 1e6 * 4 / 3)))
    size = (width, width * 3 // 4)
    cores = os.cpu_count() or 1
    with tempfile.TemporaryDirectory() as folder:
        for k in range(count):
            gray, _ = synthetic_photo(size, k, px_per_square=int(width / 10 * 1.2), supersample=1)
            cv2.imencode(".jpg", gray, [cv2.IMWRITE_JPEG_QUALITY, 92])[1].tofile(os.path.join(folder, f"p{k:02d}.jpg"))
        print(f"## {count} photos, {size[0]} x {size[1]} ({size[0] * size[1] / 1e6:.1f} MP), {cores} cores")
        timings = {}
        default_threads = cv2.getNumThreads()
        runs = (("sequential, OpenCV threads on (workers=1)", 1, default_threads),
                ("sequential, OpenCV on one thread", 1, 1),
                ("pool, cold start", cores, default_threads), ("pool, warm", cores, default_threads),
                ("workers left to it (here while cheap, then the warm pool)", None, default_threads),
                ("sequential again, OpenCV threads on", 1, default_threads))
        for label, workers, threads in runs:
            cv2.setNumThreads(threads)  # only matters in this process, that is for workers=1
            start = time.perf_counter()
            report = detect_photos([folder], SPEC, workers=workers)
            timings[label] = time.perf_counter() - start
            assert len(report.observations.views) == count, report.table()
        cv2.setNumThreads(default_threads)
        threaded = min(timings[runs[0][0]], timings[runs[-1][0]])
        single = timings[runs[1][0]]
        print("| run | seconds | per photo | speed-up over sequential (threads on) | over sequential (one thread) |")
        print("|---|---|---|---|---|")
        for label, seconds in timings.items():
            print(f"| {label} | {seconds:.2f} | {seconds / count:.3f} | {threaded / seconds:.2f}x | {single / seconds:.2f}x |")
        print(f"load average while measuring: {os.getloadavg()[0]:.2f} (other work shares the cores)")


def one_large_photo() -> None:
    size = (6000, 4000)
    gray, truth = synthetic_photo(size, 7, px_per_square=700, supersample=2)
    print(f"\n## one {size[0]} x {size[1]} photo (24 MP)")
    start = time.perf_counter()
    ours, ids = detect_in_gray(gray, SPEC)
    ours_s = time.perf_counter() - start
    start = time.perf_counter()
    found, plain = cv2.findChessboardCornersSB(gray, SPEC.pattern_size, flags=SB_FLAGS)
    plain_s = time.perf_counter() - start
    assert found, "plain full-resolution SB found no board"
    start = time.perf_counter()
    found, accurate = cv2.findChessboardCornersSB(gray, SPEC.pattern_size, flags=SB_FLAGS | cv2.CALIB_CB_ACCURACY)
    accurate_s = time.perf_counter() - start
    assert found, "full-resolution SB with CALIB_CB_ACCURACY found no board"

    def matched(corners):  # SB may start its order at the other end; compare point for point
        corners = corners.reshape(-1, 2).astype(float)
        return corners if np.abs(corners - ours).max() <= np.abs(corners[::-1] - ours).max() else corners[::-1]

    plain, accurate = matched(plain), matched(accurate)
    print("| method | seconds | median error vs truth (px) | max error vs truth (px) |")
    print("|---|---|---|---|")
    for label, corners, seconds in (("downscaled detect + full-res cornerSubPix (ours)", ours, ours_s),
                                    ("plain full-resolution findChessboardCornersSB", plain, plain_s),
                                    ("full-resolution SB with CALIB_CB_ACCURACY", accurate, accurate_s)):
        err = np.linalg.norm(corners - truth, axis=1)
        print(f"| {label} | {seconds:.2f} | {np.median(err):.3f} | {err.max():.3f} |")
    apart = np.linalg.norm(ours - plain, axis=1)
    print(f"ours vs plain SB: median {np.median(apart):.3f} px, max {apart.max():.3f} px; "
          f"speed-up {plain_s / ours_s:.1f}x")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--photos", type=int, default=12)
    parser.add_argument("--megapixels", type=float, default=6.0)
    args = parser.parse_args()
    many_photos(args.photos, args.megapixels)
    one_large_photo()


if __name__ == "__main__":
    main()
