"""Does each corner the point-symmetry fit moves earn its move? (docs/detection.md, "Refinement")

    .venv/bin/python bench/corner_moves.py

Old refiner: cornerSubPix with the window scaled to the square (`detect_points(symmetry=False)`, what
detection did before); new: the point-symmetry fit from there (detect/corner_symmetry.py). A corner
"moves" when the two are more than MOVE_PX apart.

1. **Renders, where the truth is known** (tests/data/corner-renders, tests/data/fisheye): of the
   corners that move, how many land closer to the truth; and each group's median error when the
   cornerSubPix corner is kept wherever the move is under k of the fit's own std (a gate on the fit's
   own evidence, k = 0 is no gate).
2. **OpenCV's sample photos** (tests/data/opencv-left), calibrated with `brown`, every point alike, once
   on each refiner's corners: how many moved corners have a larger residual in the new calibration
   than in the old, and a larger innovation (the part of the residual that the corner's 12 board
   neighbours do not share: core/trust/outliers.py), for the symmetry fit and for two gates.
3. **An exact refiner on the same photos.** The new calibration's camera and poses give each corner's
   true place, plus the smooth misfit measured there (the residual minus its innovation: a board that
   is not flat, a lens the model does not quite fit). Old corners are that plus Gaussian noise sized
   so their calibration's RMS is the measured old one; new corners are exactly the truth plus misfit.
   How many of its moved corners' residuals still grow?
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

import cv2  # noqa: E402

from corners import render_groups  # noqa: E402
from zhang_calib.core.lens.distortion import full_vector  # noqa: E402
from zhang_calib.core.lens.projection import project  # noqa: E402
from zhang_calib.core.options import CalibrationOptions  # noqa: E402
from zhang_calib.core.patterns import BoardSpec  # noqa: E402
from zhang_calib.core.solve.calibrate import calibrate  # noqa: E402
from zhang_calib.core.solve.stages import stack  # noqa: E402
from zhang_calib.core.trust.outliers import innovations  # noqa: E402
from zhang_calib.core.types import Observations, View  # noqa: E402
from zhang_calib.detect.corner_symmetry import refine_grid  # noqa: E402
from zhang_calib.detect.photo import detect_points  # noqa: E402

MOVE_PX = 0.1
GATES = (0.0, 1.0, 2.0, 3.0)
PHOTOS = ROOT / "tests" / "data" / "opencv-left"
SPEC = BoardSpec("chessboard", 9, 6, "25mm")
OPTIONS = CalibrationOptions(model="brown", weigh_points=False)


def both_refiners(gray, spec):
    """(cornerSubPix's corners, the symmetry fit's corners, its std) of one photo."""
    old, _, _ = detect_points(gray, spec, symmetry=False)
    fit = refine_grid(gray, old, spec.rows, spec.cols)
    return old, fit.points, fit.std_px


def renders() -> None:
    print("Renders: corners moved by more than 0.1 px, and each group's median error (px) with cornerSubPix's")
    print("corner kept where the move is under k times the fit's own std")
    print("| group | corners | moved | moved closer to the truth | " + " | ".join(f"median, k = {k:g}" for k in GATES) + " |")
    print("| --- | --- | --- | --- |" + " --- |" * len(GATES))
    totals = [0, 0]
    for group, photos in render_groups().items():
        e_old, e_new, move, z = [], [], [], []
        for path, spec, truth in photos:
            old, new, std = both_refiners(cv2.imread(str(path), cv2.IMREAD_GRAYSCALE), spec)
            e_old.append(np.hypot(*(old - truth).T))
            e_new.append(np.hypot(*(new - truth).T))
            move.append(np.hypot(*(new - old).T))
            z.append(move[-1] / std)
        e_old, e_new, move, z = (np.concatenate(v) for v in (e_old, e_new, move, z))
        moved = move > MOVE_PX
        closer = int(np.sum(e_new[moved] < e_old[moved]))
        totals[0] += int(moved.sum())
        totals[1] += closer
        medians = [np.median(np.where(z < k, e_old, e_new)) for k in GATES]
        print(f"| {group} | {len(move)} | {moved.sum()} | {closer} | " + " | ".join(f"{m:.4f}" for m in medians) + " |")
    print(f"all groups: {totals[1]} of {totals[0]} moved corners closer to the truth\n")


def calibrated(obs: Observations) -> tuple[np.ndarray, np.ndarray, object]:
    """(residual norms, innovation norms, the calibration) of `obs` with OPTIONS."""
    cal = calibrate(obs, OPTIONS)
    pts = stack(obs)
    r = np.concatenate([v.residuals for v in cal.views])
    return np.linalg.norm(r, axis=1), np.linalg.norm(innovations(pts, r, pts.valid, np.arange(len(r))), axis=1), cal


def smooth_grid(obj: np.ndarray, points: np.ndarray, degree: int = 3) -> np.ndarray:
    """Where a view's corners lie on a smooth grid: the homography plus a cubic in board coordinates,
    fitted by least squares to `points`."""
    H, _ = cv2.findHomography(obj, points, 0)
    on_plane = cv2.perspectiveTransform(obj.reshape(-1, 1, 2), H).reshape(-1, 2)
    u = (obj - obj.mean(axis=0)) / np.ptp(obj, axis=0)
    design = np.column_stack([u[:, 0] ** i * u[:, 1] ** j for i in range(degree + 1) for j in range(degree + 1 - i)])
    coef, *_ = np.linalg.lstsq(design, points - on_plane, rcond=None)
    return on_plane + design @ coef


def smooth_gate(obj, old, new) -> np.ndarray:
    """The symmetry corner where it lies nearer the view's smooth grid than cornerSubPix's, else the old."""
    choice = new.copy()
    for _ in range(3):
        grid = smooth_grid(obj, choice)
        choice = np.where((np.linalg.norm(old - grid, axis=1) < np.linalg.norm(new - grid, axis=1))[:, None], old, new)
    return choice


def photos() -> None:
    board = SPEC.board()
    old_views, new_views, std = [], [], []
    for path in sorted(PHOTOS.glob("left*.jpg")):
        old, new, s = both_refiners(cv2.imread(str(path), cv2.IMREAD_GRAYSCALE), SPEC)
        ids = np.arange(len(old))
        old_views.append(View(path.name, old, ids))
        new_views.append(View(path.name, new, ids))
        std.append(s)
    std = np.concatenate(std)
    obs_old = Observations((640, 480), board, old_views)
    r_old, i_old, cal_old = calibrated(obs_old)
    old_points = np.concatenate([v.image_points for v in old_views])
    new_points = np.concatenate([v.image_points for v in new_views])
    z = np.hypot(*(new_points - old_points).T) / std
    variants = {"symmetry fit (detection's)": new_points}
    for k in (2.0, 3.0):
        variants[f"gate: move over {k:g} std"] = np.where((z < k)[:, None], old_points, new_points)
    variants["gate: nearer a smooth grid"] = np.concatenate(
        [smooth_gate(board.object_points, o.image_points, n.image_points) for o, n in zip(old_views, new_views)])
    print(f"OpenCV's sample photos, brown, every point alike; cornerSubPix's calibration RMS {cal_old.rms_px:.4f} px")
    print("| corners | RMS px | moved | residual larger | innovation larger | moved: residual RMS old -> new |")
    print("| --- | --- | --- | --- | --- | --- |")
    for name, points in variants.items():
        views = [View(v.name, points[54 * i:54 * (i + 1)], v.point_ids) for i, v in enumerate(old_views)]
        r, i, cal = calibrated(Observations((640, 480), board, views))
        moved = np.hypot(*(points - old_points).T) > MOVE_PX
        print(f"| {name} | {cal.rms_px:.4f} | {moved.sum()} | {np.sum(r[moved] >= r_old[moved])} | "
              f"{np.sum(i[moved] >= i_old[moved])} | {np.sqrt(np.mean(r_old[moved] ** 2)):.3f} -> "
              f"{np.sqrt(np.mean(r[moved] ** 2)):.3f} |")
    exact_refiner(Observations((640, 480), board, new_views), cal_old.rms_px)


def exact_refiner(obs: Observations, old_rms: float, seeds: int = 3) -> None:
    r, _, cal = calibrated(obs)
    pts = stack(obs)
    residuals = np.concatenate([v.residuals for v in cal.views])
    misfit = residuals - innovations(pts, residuals, pts.valid, np.arange(len(residuals)))
    full = full_vector(cal.model, cal.distortion)
    truth = np.concatenate([project(np.asarray(cal.K), full, v.rvec, v.tvec, obs.board.object_points[view.point_ids])
                            for v, view in zip(cal.views, obs.views)])
    exact = truth + misfit

    def views(points):
        return Observations(obs.image_size, obs.board, [View(v.name, points[54 * i:54 * (i + 1)], v.point_ids)
                                                        for i, v in enumerate(obs.views)])

    r_exact, i_exact, cal_exact = calibrated(views(exact))
    print(f"\nAn exact refiner: the truth plus the measured smooth misfit ({np.sqrt(np.mean(misfit ** 2)):.3f} px per "
          f"coordinate) calibrates to {cal_exact.rms_px:.4f} px")
    # The old corners' noise is sized so that their calibration's RMS is the measured old one.
    sigma = float(np.sqrt(max(old_rms ** 2 - cal_exact.rms_px ** 2, 0.0) / 2))
    print(f"old corners: that plus {sigma:.3f} px of Gaussian noise per coordinate")
    print("| seed | old RMS px | moved | residual larger | innovation larger |")
    print("| --- | --- | --- | --- | --- |")
    for seed in range(seeds):
        noisy = exact + np.random.default_rng(seed).normal(0.0, sigma, exact.shape)
        r_noisy, i_noisy, cal_noisy = calibrated(views(noisy))
        moved = np.hypot(*(exact - noisy).T) > MOVE_PX
        print(f"| {seed} | {cal_noisy.rms_px:.4f} | {moved.sum()} | {np.sum(r_exact[moved] >= r_noisy[moved])} | "
              f"{np.sum(i_exact[moved] >= i_noisy[moved])} |")


if __name__ == "__main__":
    print(f"numpy {np.__version__}, OpenCV {cv2.__version__}\n")
    photos()
    renders()
