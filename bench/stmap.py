"""A 12-megapixel ST map, ours against OpenCV's initUndistortRectifyMap, timed side by side in one run.

    .venv/bin/python bench/stmap.py             # 3024 x 4032 (a phone's 12 MP), best of 2 (a few minutes)
    .venv/bin/python bench/stmap.py --size 1512x2016 --repeat 1

The lens is OpenCV's sample camera scaled to the frame (k1 -0.28, k2 0.037, p1 0.0013, p2 -0.00017,
k3 0.14), with its focal length 1.5 times longer so the frame's corners stay inside the fold.
For each row it prints the wall time of computing the map and of writing it (the same EXR writer for
both: exchange/exr.write_exr, ZIP-compressed float32) and the file's size:

- OpenCV: cv2.initUndistortRectifyMap (CV_32FC1, the plate's K kept) turned into the same RGBA ST map;
  it computes the undistort direction only (each ideal pixel's plate pixel);
- ours, undistort: build_stmap(cal, "undistort") at overscan 1, the same map (the largest difference
  from OpenCV's map is printed, in plate pixels);
- ours, redistort: build_stmap(cal, "redistort"): each plate pixel's ideal pixel, an inverse OpenCV's
  initUndistortRectifyMap does not compute.

The ratios are ours over OpenCV's whole time (map + write). docs/stmaps.md quotes them.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

import cv2  # noqa: E402

from zhang_calib.core.tools.stmap import build_stmap, pixels_from_st  # noqa: E402
from zhang_calib.exchange.exr import write_exr  # noqa: E402
from zhang_calib.exchange.opencv_files import calibration_from_intrinsics  # noqa: E402

BROWN = {"k1": -0.2824, "k2": 0.0366, "p1": 0.00126, "p2": -0.000165, "k3": 0.143}


def phone_calibration(size):
    w, h = size
    f = 266.4 * 1.5 * w / 320  # the sample camera's focal length on a 320-wide frame, 1.5 times longer
    K = np.array([[f, 0.0, (w - 1) / 2 + 0.004 * w], [0.0, f * 1.0004, (h - 1) / 2 - 0.003 * h], [0.0, 0.0, 1.0]])
    return calibration_from_intrinsics(K, (w, h), "brown", BROWN)


def opencv_map(cal):
    """OpenCV's undistort map as our RGBA ST map (R = s, G = t, B = A = 1)."""
    w, h = cal.image_size
    dist = np.array([BROWN[n] for n in ("k1", "k2", "p1", "p2", "k3")])
    map_x, map_y = cv2.initUndistortRectifyMap(cal.K, dist, None, cal.K, (w, h), cv2.CV_32FC1)
    rgba = np.empty((h, w, 4), np.float32)
    rgba[..., 0] = (map_x + 0.5) / w
    rgba[..., 1] = 1.0 - (map_y + 0.5) / h
    rgba[..., 2:] = 1.0
    return rgba


def timed(make, path: Path, repeat: int):
    """(best map seconds, best write seconds, the image, the file's bytes)."""
    best_map = best_write = np.inf
    for _ in range(repeat):
        start = time.perf_counter()
        image = make()
        mid = time.perf_counter()
        write_exr(path, image)
        best_map, best_write = min(best_map, mid - start), min(best_write, time.perf_counter() - mid)
    return best_map, best_write, image, path.stat().st_size


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", default="3024x4032", help="W x H (default 3024x4032, 12 MP)")
    parser.add_argument("--repeat", type=int, default=2)
    args = parser.parse_args(argv)
    size = tuple(int(x) for x in args.size.lower().split("x"))
    cal = phone_calibration(size)
    print(f"{size[0]} x {size[1]} ({size[0] * size[1] / 1e6:.1f} MP), {os.cpu_count()} cores, best of {args.repeat}")
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "map.exr"
        rows = [("OpenCV initUndistortRectifyMap", timed(lambda: opencv_map(cal), out, args.repeat))]
        reference = rows[0][1][2]
        rows.append(("ours, undistort", timed(lambda: build_stmap(cal, "undistort").rgba(), out, args.repeat)))
        rows.append(("ours, redistort", timed(lambda: build_stmap(cal, "redistort").rgba(), out, args.repeat)))
    peer = rows[0][1][0] + rows[0][1][1]
    raw = size[0] * size[1] * 16
    print(f"{'':32} {'map s':>7} {'write s':>8} {'total s':>8} {'/ OpenCV':>9} {'file MB':>8} {'of raw':>7}")
    for name, (t_map, t_write, _, nbytes) in rows:
        total = t_map + t_write
        print(f"{name:32} {t_map:7.2f} {t_write:8.2f} {total:8.2f} {total / peer:9.2f} {nbytes / 1e6:8.1f} "
              f"{nbytes / raw:7.0%}")
    ours = rows[1][1][2]
    gap = np.abs(pixels_from_st(ours[..., :2], size) - pixels_from_st(reference[..., :2], size)).max()
    print(f"largest difference between the two undistort maps: {gap:.2g} px (OpenCV's map is float32 pixels)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
