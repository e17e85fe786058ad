"""The accuracy tables of docs/accuracy.md, measured: Zhang's data and OpenCV parity.

    .venv/bin/python bench/accuracy.py

1. Zhang's 1998 data (tests/data/zhang1998), model radial2, free skew: ours, Zhang's published values,
   and the difference; the closed form too.
2. OpenCV's sample photos (tests/data/opencv-left): corners from findChessboardCorners + cornerSubPix,
   then cv2.calibrateCamera(flags=0) and ours (brown, zero skew) on the same corners; then our own
   detection's corners, which carry each corner's precision: calibrateCamera on them, ours with
   --unweighted, and ours weighted (the default).
3. The Monte Carlo of Zhang's simulation (300 trials, 0.5 px): reported std against the spread.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

import cv2  # noqa: E402

from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.solve.calibrate import calibrate  # noqa: E402
from zhang_calib.core.synthetic import zhang_monte_carlo  # noqa: E402
from zhang_calib.core.types import Board, Observations, View  # noqa: E402
from zhang_data import observations, published  # noqa: E402


def zhang_table() -> None:
    cal = calibrate(observations(), CalibrationOptions(model="radial2", free_skew=True))
    K, (k1, k2), _ = published()
    ours = [cal.fx, cal.fy, cal.skew, cal.cx, cal.cy, cal.distortion["k1"], cal.distortion["k2"]]
    theirs = [K[0, 0], K[1, 1], K[0, 1], K[0, 2], K[1, 2], k1, k2]
    K0 = cal.closed_form["K"]
    closed = [K0[0, 0], K0[1, 1], K0[0, 1], K0[0, 2], K0[1, 2], np.nan, np.nan]
    print("Zhang's data, 5 views, radial2, free skew")
    print("| | alpha | beta | gamma | u0 | v0 | k1 | k2 |")
    print("|---|---|---|---|---|---|---|---|")
    print("| Zhang (published) | " + " | ".join(f"{v:.6g}" for v in theirs) + " |")
    print("| ours | " + " | ".join(f"{v:.6g}" for v in ours) + " |")
    print("| difference | " + " | ".join(f"{a - b:.1e}" for a, b in zip(ours, theirs)) + " |")
    print("| ours, std | " + " | ".join(f"{cal.std[n]:.3g}" for n in ("fx", "fy", "skew", "cx", "cy", "k1", "k2")) + " |")
    print("| ours, closed form | " + " | ".join("" if np.isnan(v) else f"{v:.6g}" for v in closed) + " |")
    print(f"RMS {cal.rms_px:.5f} px ({cal.rms_px / np.sqrt(2):.5f} per coordinate), theta {cal.theta_deg:.4f} deg, "
          f"{cal.iterations} iterations\n")


def opencv_table() -> None:
    photos = sorted((ROOT / "tests" / "data" / "opencv-left").glob("left*.jpg"))
    board = np.zeros((54, 3), np.float32)
    board[:, :2] = np.mgrid[0:9, 0:6].T.reshape(-1, 2)
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.1)
    corners = []
    for path in photos:
        gray = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        _, c = cv2.findChessboardCorners(gray, (9, 6))
        corners.append(cv2.cornerSubPix(gray, c, (5, 5), (-1, -1), criteria))
    rms, K, dist, _, _ = cv2.calibrateCamera([board] * len(corners), corners, (640, 480), None, None, flags=0)
    views = [View(p.name, c.reshape(-1, 2).astype(float), np.arange(54)) for p, c in zip(photos, corners)]
    cal = calibrate(Observations((640, 480), Board(board[:, :2].astype(float)), views), CalibrationOptions("brown"))
    names = ("RMS", "fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3")
    theirs = [rms, K[0, 0], K[1, 1], K[0, 2], K[1, 2], *dist.ravel()[:5]]
    ours = [cal.rms_px, cal.fx, cal.fy, cal.cx, cal.cy, *cal.distortion.values()]
    print(f"OpenCV {cv2.__version__} sample photos, {len(photos)} views, brown, zero skew")
    print("| | " + " | ".join(names) + " |")
    print("|---" * (len(names) + 1) + "|")
    print("| cv2.calibrateCamera | " + " | ".join(f"{v:.6g}" for v in theirs) + " |")
    print("| ours | " + " | ".join(f"{v:.6g}" for v in ours) + " |")
    print("| difference | " + " | ".join(f"{a - b:.1e}" for a, b in zip(ours, theirs)) + " |\n")


def detected_table() -> None:
    """Our detection's corners (with each corner's precision): cv2.calibrateCamera on them, ours with
    every point alike (--unweighted) and ours weighed by the precisions (the default)."""
    from zhang_calib.core.patterns import BoardSpec
    from zhang_calib.detect import detect_photos

    obs = detect_photos([ROOT / "tests" / "data" / "opencv-left"], BoardSpec("chessboard", 9, 6, "25mm"),
                        workers=1, cache_dir=None).observations
    board = np.column_stack([obs.board.object_points, np.zeros(len(obs.board.object_points))]).astype(np.float32)
    corners = [v.image_points.astype(np.float32).reshape(-1, 1, 2) for v in obs.views]
    rms, K, dist, _, _ = cv2.calibrateCamera([board] * len(corners), corners, obs.image_size, None, None, flags=0)
    unweighted = calibrate(obs, CalibrationOptions("brown", weigh_points=False))
    weighted = calibrate(obs, CalibrationOptions("brown"))
    names = ("RMS", "fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3")

    def row(cal):
        return [cal.rms_px, cal.fx, cal.fy, cal.cx, cal.cy, *cal.distortion.values()]

    theirs = [rms, K[0, 0], K[1, 1], K[0, 2], K[1, 2], *dist.ravel()[:5]]
    print(f"Our detection of the same {len(obs.views)} photos (corners with point_std_px), brown, zero skew")
    print("| | " + " | ".join(names) + " |")
    print("|---" * (len(names) + 1) + "|")
    print("| cv2.calibrateCamera | " + " | ".join(f"{v:.6g}" for v in theirs) + " |")
    print("| ours, --unweighted | " + " | ".join(f"{v:.6g}" for v in row(unweighted)) + " |")
    print("| difference | " + " | ".join(f"{a - b:.1e}" for a, b in zip(row(unweighted), theirs)) + " |")
    print("| ours, weighted (the default) | " + " | ".join(f"{v:.6g}" for v in row(weighted)) + " |")
    print("| difference | " + " | ".join(f"{a - b:.1e}" for a, b in zip(row(weighted), theirs)) + " |")
    print("| difference / ours' std | | " + " | ".join(
        f"{(a - b) / weighted.std[n]:+.2f}" for n, a, b in zip(names[1:], row(weighted)[1:], theirs[1:])) + " |")
    noise = weighted.quality["corner_noise"]
    print(f"detected precision {noise['median_px']:.4f} px (median), residuals {noise['residual_px']:.4f} px per "
          f"coordinate, unexplained {noise['unexplained_px']:.4f} px\n")


def monte_carlo_table(trials: int = 300) -> None:
    est, rep, truth = zhang_monte_carlo(trials, 0.5, seed=2000)
    print(f"Zhang's simulation, {trials} trials, 3 planes, 0.5 px noise, skew free")
    print("| | alpha | beta | gamma | u0 | v0 |")
    print("|---|---|---|---|---|---|")
    print("| spread of the estimates (std) | " + " | ".join(f"{v:.3f}" for v in est.std(0, ddof=1)) + " |")
    print("| mean reported std | " + " | ".join(f"{v:.3f}" for v in rep.mean(0)) + " |")
    print("| bias (mean - truth) | " + " | ".join(f"{v:.3f}" for v in est.mean(0) - truth) + " |")


if __name__ == "__main__":
    print(f"numpy {np.__version__}, OpenCV {cv2.__version__}, {os.cpu_count()} cores\n")
    zhang_table()
    opencv_table()
    detected_table()
    monte_carlo_table()
