"""Chessboard corner accuracy of each refiner against rendered truth (docs/detection.md, "Refinement").

    .venv/bin/python bench/corners.py [--pre-blur S] [--share F]

On every Cycles render group of tests/data/corner-renders (blur 0, 1 and 2 px, bloom, defocus; a
pinhole lens) and of tests/data/fisheye (two fisheye lenses, 0.7 px blur), the same found board (on the
detection copy, as zhang_calib.detect finds it: chessboard.find_whole_board) is refined by each method, and its corners are
compared with the true pixels:

- ``SB own``: findChessboardCornersSB with CALIB_CB_ACCURACY at full resolution, its own corners;
- ``classic + cornerSubPix``: OpenCV's classic detector and cornerSubPix with the (5, 5) window of
  OpenCV's calibration sample, on the full picture;
- ``cornerSubPix (ours before)``: the window scaled to the square (detect/refine.py), as detection
  placed corners before the symmetry fit;
- ``symmetry (ours)``: that, then the point-symmetry fit (detect/corner_symmetry.py), what
  detection reports now.

It prints, per group and method, the median and the RMS corner error (px), and for the symmetry fit
the median estimated standard deviation against the measured RMS error per coordinate.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import cv2  # noqa: E402

from zhang_calib.core.patterns import BoardSpec  # noqa: E402
from zhang_calib.detect import corner_symmetry  # noqa: E402
from zhang_calib.detect.chessboard import SB_FLAGS, chessboard_half_window, find_whole_board  # noqa: E402
from zhang_calib.detect.errors import BoardNotFoundError  # noqa: E402
from zhang_calib.detect.ordering import canonical_order  # noqa: E402
from zhang_calib.detect.refine import refine_corners, square_size_px  # noqa: E402

CLASSIC_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.001)
METHODS = ("SB own", "classic + cornerSubPix", "cornerSubPix (ours before)", "symmetry (ours)")


def render_groups() -> dict[str, list[tuple[Path, BoardSpec, np.ndarray]]]:
    """{group: [(photo, spec, true corners (N, 2))]} of both render sets."""
    groups: dict[str, list] = {}
    corner_dir = ROOT / "tests" / "data" / "corner-renders"
    truth = json.loads((corner_dir / "truth.json").read_text())
    spec = BoardSpec.from_json(truth["spec"])
    for name, photo in truth["photos"].items():
        groups.setdefault(f"pinhole {photo['group']}", []).append((corner_dir / name, spec, np.array(photo["corners"])))
    fisheye_dir = ROOT / "tests" / "data" / "fisheye"
    truth = json.loads((fisheye_dir / "truth.json").read_text())
    spec = BoardSpec.from_json(truth["board"])
    for set_name, data in truth["sets"].items():
        for view in data["views"]:
            groups.setdefault(f"fisheye {set_name}", []).append(
                (fisheye_dir / set_name / view["name"], spec, np.array(view["corners_px"])))
    return groups


def ordered(gray, spec, corners) -> np.ndarray:
    return canonical_order(np.asarray(corners, float).reshape(-1, 2), "chessboard", spec.cols, spec.rows, gray)


def corners_by_method(gray: np.ndarray, spec: BoardSpec) -> dict[str, np.ndarray | None]:
    out: dict[str, np.ndarray | None] = dict.fromkeys(METHODS)
    found, sb = cv2.findChessboardCornersSB(gray, spec.pattern_size, flags=SB_FLAGS | cv2.CALIB_CB_ACCURACY)
    if found:
        out["SB own"] = ordered(gray, spec, sb)
    found, classic = cv2.findChessboardCorners(gray, spec.pattern_size,
                                               flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
    if found:
        classic = cv2.cornerSubPix(gray, classic.astype(np.float32), (5, 5), (-1, -1), CLASSIC_CRITERIA)
        out["classic + cornerSubPix"] = ordered(gray, spec, classic)
    try:
        found = find_whole_board(gray, spec)
    except BoardNotFoundError:
        found = None
    if found is not None:
        points = ordered(gray, spec, found)
        half = chessboard_half_window(square_size_px(spec.object_points(), points, spec.square))
        points = refine_corners(gray, points, half)
        out["cornerSubPix (ours before)"] = points
        fit = corner_symmetry.refine_grid(gray, points, spec.rows, spec.cols)
        out["symmetry (ours)"] = fit.points
        out["std"] = fit.std_px
    return out


def measure(groups) -> dict[str, dict]:
    """{group: {method: errors (M,) | None, "std": (M,), "xy": (M, 2) symmetry errors}}."""
    results = {}
    for group, photos in groups.items():
        errors: dict[str, list] = {m: [] for m in METHODS}
        stds, xy = [], []
        for path, spec, truth in photos:
            gray = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
            corners = corners_by_method(gray, spec)
            for method in METHODS:
                if corners[method] is not None:
                    errors[method].append(np.hypot(*(corners[method] - truth).T))
            if corners["symmetry (ours)"] is not None:
                stds.append(corners["std"])
                xy.append(corners["symmetry (ours)"] - truth)
        results[group] = {m: (np.concatenate(e) if e else None) for m, e in errors.items()}
        results[group]["found"] = {m: len(e) for m, e in errors.items()}
        results[group]["views"] = len(photos)
        results[group]["std"] = np.concatenate(stds) if stds else np.array([np.nan])
        results[group]["xy"] = np.concatenate(xy) if xy else np.zeros((0, 2))
    return results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pre-blur", type=float, default=corner_symmetry.PRE_BLUR_SIGMA)
    parser.add_argument("--share", type=float, default=corner_symmetry.WINDOW_SHARE)
    args = parser.parse_args()
    corner_symmetry.PRE_BLUR_SIGMA, corner_symmetry.WINDOW_SHARE = args.pre_blur, args.share
    print(f"symmetry fit: pre-blur {args.pre_blur:g} px, window radius {args.share:g} of the square")
    print(f"| group | views | {' | '.join(METHODS)} | symmetry: estimated std / measured, px |")
    print("| --- | --- |" + " --- |" * (len(METHODS) + 1))
    for group, result in measure(render_groups()).items():
        cells = []
        for method in METHODS:
            e = result[method]
            cells.append("not found" if e is None else f"{np.median(e):.4f} / {np.sqrt(np.mean(e ** 2)):.4f}")
        xy = result["xy"]
        measured = np.sqrt(np.mean(xy ** 2)) if len(xy) else np.nan
        print(f"| {group} | {result['views']} | {' | '.join(cells)} | {np.nanmedian(result['std']):.4f} / {measured:.4f} |")
    print("cells: median / RMS corner error, px")


if __name__ == "__main__":
    main()
