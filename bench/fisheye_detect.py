"""Chessboard detection on fisheye photos: findChessboardCornersSB against the classic detector
(docs/wide-lenses.md, "Detection").

    .venv/bin/python bench/fisheye_detect.py [SET_FOLDER]

On every photo of the fisheye set (tests/data/fisheye, or another folder written by its
render_set.py), each detector runs alone, as zhang_calib.detect runs it (the same flags, the same
downscaled search, then the same cornerSubPix at full resolution and the same point order), and its
corners are compared with the true pixels in truth.json. It reports how many boards each finds and how
far its corners are from the truth, and the same for the photos past 60 degrees from the axis.
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import cv2  # noqa: E402

from zhang_calib.core.patterns import BoardSpec  # noqa: E402
from zhang_calib.core.rotation import rodrigues_to_matrix  # noqa: E402
from zhang_calib.detect.chessboard import CLASSIC_FLAGS, SB_FLAGS, chessboard_half_window  # noqa: E402
from zhang_calib.detect.ordering import canonical_order  # noqa: E402
from zhang_calib.detect.refine import downscale, refine_corners, square_size_px, to_full_resolution  # noqa: E402


def detect_with(gray: np.ndarray, spec: BoardSpec, detector: str) -> np.ndarray | None:
    """The corners one detector finds, refined and ordered as zhang_calib.detect does; None if not found."""
    small, factors = downscale(gray)
    if detector == "SB":
        found, corners = cv2.findChessboardCornersSB(small, spec.pattern_size, flags=SB_FLAGS)
    else:
        found, corners = cv2.findChessboardCorners(small, spec.pattern_size, flags=CLASSIC_FLAGS)
    if not found or corners is None or len(corners) != spec.point_count:
        return None
    points = to_full_resolution(corners.reshape(-1, 2), factors)
    points = canonical_order(points, "chessboard", spec.cols, spec.rows, gray)
    half = chessboard_half_window(square_size_px(spec.object_points(), points, spec.square))
    return refine_corners(gray, points, half)


def main(folder: Path) -> None:
    truth = json.loads((folder / "truth.json").read_text())
    spec = BoardSpec.from_json(truth["board"])
    print(f"{folder}: {spec.describe()}")
    for name, data in truth["sets"].items():
        settings = data["settings"]
        far_limit = 60.0
        rows = {"SB": [], "classic": []}
        for view in data["views"]:
            gray = cv2.imread(str(folder / name / view["name"]), cv2.IMREAD_GRAYSCALE)
            true = np.array(view["corners_px"])
            centre = np.r_[spec.object_points().mean(axis=0), 0.0]
            camera = rodrigues_to_matrix(np.array(view["rvec"])) @ centre + np.array(view["tvec"])
            far = np.degrees(np.arctan2(np.hypot(camera[0], camera[1]), camera[2])) > far_limit
            for detector in rows:
                start = time.perf_counter()
                points = detect_with(gray, spec, detector)
                seconds = time.perf_counter() - start
                error = None if points is None else np.hypot(*(points - true).T)
                rows[detector].append((far, error, seconds))
        print(f"\n{name} ({data['panorama_type']}, {settings['resolution_x']} x {settings['resolution_y']}, "
              f"{len(data['views'])} photos, {sum(r[0] for r in rows['SB'])} with the board past {far_limit:g} deg):")
        print(f"  {'detector':<8} {'found':>7} {'found far':>10} {'RMS px':>8} {'max px':>8} {'ms/photo':>9}")
        for detector, results in rows.items():
            found = [r for r in results if r[1] is not None]
            far_found = sum(1 for r in found if r[0])
            errors = np.concatenate([r[1] for r in found]) if found else np.array([np.nan])
            print(f"  {detector:<8} {len(found):>3}/{len(results):<3} {far_found:>4}/{sum(r[0] for r in results):<5} "
                  f"{np.sqrt(np.mean(errors ** 2)):>8.3f} {errors.max():>8.3f} "
                  f"{1000 * np.mean([r[2] for r in results]):>9.1f}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "tests" / "data" / "fisheye")
