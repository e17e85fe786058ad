"""Corners on public real photo sets, judged by the calibrations they give (docs/detection.md, "Real photos").

    .venv/bin/python bench/public_sets.py [--folds 5] [--sets NAME ...] [--share F] [--max-radius PX] [--pre-blur S]

``--share``, ``--max-radius`` and ``--pre-blur`` set the point-symmetry fit's window radius (a share of
the local square), its largest radius and its pre-blur (detect/corner_symmetry.py) for this run.

Real photos have no truth, so each detector's corners are judged by how well one lens model fits
them (calibration RMS) and by how well a lens fitted without a view predicts it (held-out RMS: the
views are split into FOLDS folds, the lens refitted on the others, and each held-out view's pose alone
fitted through it, starting from its pose in the full fit, by least squares on its pixel error). The
held-out error is the one that counts: a detector whose errors a model can bend to has a lower
calibration RMS but not a lower held-out one.

Sets (all in the repository, SOURCE.md in each folder):

- ``opencv-left``: OpenCV's 12 sample photos (tests/data/opencv-left), 640 x 480, 9 x 6 corners; a
  mildly distorted pinhole lens, fitted with ``brown`` (OpenCV's k1, k2, p1, p2, k3);
- ``gopro-fisheye``: 24 photos from a GoPro Hero3+ Black's fisheye lens (tests/data/gopro-fisheye),
  1000 x 750, 15 x 9 corners; fitted with ``fisheye`` (OpenCV's fisheye model, k1..k4);
- ``udacity-camera-cal``: 18 photos from a car's dash camera (tests/data/udacity-camera-cal/photos),
  1280 x 720, 9 x 6 corners, a strong barrel; fitted with ``brown``.

Detectors, each on the views every detector finds (so the same views are compared):

- ``ours``: ``zhang_calib.detect.detect_photos``, as the CLI's ``detect`` runs it (SB on the detection
  copy, cornerSubPix, the point-symmetry fit);
- ``classic + cornerSubPix (11, 11)``: ``findChessboardCorners`` (adaptive threshold, normalised) and
  ``cornerSubPix`` with OpenCV's tutorial window (11, 11), 30 iterations, eps 0.001;
- ``classic + cornerSubPix (5, 5)``: the same with the (5, 5) window of OpenCV's calibration sample,
  which suits small squares (an (11, 11) window reaches past the 23-39 px squares of opencv-left);
- ``SB (CALIB_CB_ACCURACY)``: ``findChessboardCornersSB`` at full resolution with
  ``CALIB_CB_NORMALIZE_IMAGE | CALIB_CB_EXHAUSTIVE | CALIB_CB_ACCURACY``, its own corners.

Solvers, each fed every detector's corners: ours (``core.solve.calibrate``, the set's model, every
point weighed alike, no outlier rejection), and OpenCV's (``cv2.calibrateCamera`` flags 0, or
``cv2.fisheye.calibrate`` with CALIB_RECOMPUTE_EXTRINSIC | CALIB_FIX_SKEW). For ours, the CLI's own
calibration (points weighed by their detected precision) of our corners is printed too. Per view, the
held-out RMS of each detector with our solver shows where one detector's corners are worse; where
ours trails the best OpenCV detector by more than SWAP_PX, those views' corners are swapped for that
detector's in our set and predicted again: a view's held-out error depends on the lens the other views
give as much as on its own corners.

About 2 minutes on 2 idle cores, 4 on busy ones. tests/test_detect_fisheye_photos.py checks the fisheye set's detection and
that our corners' calibration RMS stays below OpenCV's best detectors'.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import cv2  # noqa: E402
from scipy.optimize import least_squares  # noqa: E402

from zhang_calib.core.lens.distortion import full_vector  # noqa: E402
from zhang_calib.core.lens.projection import project  # noqa: E402
from zhang_calib.core.options import CalibrationOptions  # noqa: E402
from zhang_calib.core.patterns import BoardSpec  # noqa: E402
from zhang_calib.core.solve.calibrate import calibrate  # noqa: E402
from zhang_calib.core.types import Observations, View  # noqa: E402
from zhang_calib.detect import corner_symmetry, detect_photos  # noqa: E402
from zhang_calib.detect.ordering import canonical_order  # noqa: E402

DATA = ROOT / "tests" / "data"
SETS = {  # name: (folder, board, our model, fisheye for OpenCV)
    "opencv-left": (DATA / "opencv-left", BoardSpec("chessboard", 9, 6, "25mm"), "brown", False),
    "gopro-fisheye": (DATA / "gopro-fisheye", BoardSpec("chessboard", 15, 9, "26mm"), "fisheye", True),
    "udacity-camera-cal": (DATA / "udacity-camera-cal" / "photos", BoardSpec("chessboard", 9, 6, "25mm"), "brown",
                           False),
}
DETECTORS = ("ours", "classic + cornerSubPix (11, 11)", "classic + cornerSubPix (5, 5)", "SB (CALIB_CB_ACCURACY)")
SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.001)
#: A view whose held-out RMS with our corners exceeds the best OpenCV detector's by more than this (px)
#: is predicted again with that detector's corners in our set (`run_set`).
SWAP_PX = 0.005
FISHEYE_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-10)


def opencv_corners(gray: np.ndarray, spec: BoardSpec) -> dict[str, np.ndarray | None]:
    """{detector: (N, 2) corners in our canonical order, or None} for OpenCV's two detectors."""
    out: dict[str, np.ndarray | None] = {}
    found, classic = cv2.findChessboardCorners(gray, spec.pattern_size,
                                               flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
    for detector, window in ((DETECTORS[1], (11, 11)), (DETECTORS[2], (5, 5))):
        out[detector] = None
        if found:
            refined = cv2.cornerSubPix(gray, classic.astype(np.float32), window, (-1, -1), SUBPIX_CRITERIA)
            out[detector] = canonical_order(refined.reshape(-1, 2).astype(float), "chessboard", spec.cols, spec.rows,
                                            gray)
    found, sb = cv2.findChessboardCornersSB(gray, spec.pattern_size, flags=cv2.CALIB_CB_NORMALIZE_IMAGE
                                            | cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY)
    out[DETECTORS[3]] = canonical_order(sb.reshape(-1, 2).astype(float), "chessboard", spec.cols, spec.rows,
                                        gray) if found else None
    return out


def detections(folder: Path, spec: BoardSpec):
    """(image size, names, {detector: [points (N, 2) per name]}, our Observations on those names)."""
    report = detect_photos([folder], spec, workers=1)
    ours = {v.name: v for v in report.observations.views}
    found: dict[str, dict[str, np.ndarray]] = {d: {} for d in DETECTORS}
    for name, view in ours.items():
        if len(view.point_ids) != spec.cols * spec.rows:
            continue
        found[DETECTORS[0]][name] = view.image_points
        for detector, points in opencv_corners(cv2.imread(str(folder / name), cv2.IMREAD_GRAYSCALE), spec).items():
            if points is not None:
                found[detector][name] = points
    names = sorted(set.intersection(*(set(f) for f in found.values())))
    obs = report.observations
    ours_obs = Observations(obs.image_size, obs.board, [ours[n] for n in names])
    return obs.image_size, names, {d: [found[d][n] for n in names] for d in DETECTORS}, ours_obs, len(report.photos)


def fit_pose(project_view, image_points: np.ndarray, rvec0, tvec0):
    """The pose minimising the view's pixel error through a held lens, from (rvec0, tvec0)."""
    def residual(p):
        return (project_view(p[:3], p[3:]) - image_points).ravel()
    result = least_squares(residual, np.concatenate([np.ravel(rvec0), np.ravel(tvec0)]), method="lm")
    return result.fun.reshape(-1, 2)


class OurSolver:
    def __init__(self, model: str):
        self.options = CalibrationOptions(model=model, weigh_points=False, split_half=False)
        self.model = model

    def calibrate(self, size, board, views: list[View], options=None):
        cal = calibrate(Observations(size, board, views), options or self.options)
        poses = [(v.rvec, v.tvec) for v in cal.views]
        return cal.rms_px, poses, cal

    def predict(self, cal, board, view: View, pose):
        K, full = np.asarray(cal.K, float), full_vector(cal.model, cal.distortion)
        X = board.object_points[view.point_ids]
        return fit_pose(lambda r, t: project(K, full, r, t, X, cal.model), view.image_points, *pose)


def board_xyz(board, view: View) -> np.ndarray:
    """(N, 1, 3) the view's board points with z = 0, as OpenCV takes them."""
    xy = np.asarray(board.object_points, np.float64)[view.point_ids, :2]
    return np.column_stack([xy, np.zeros(len(xy))]).reshape(-1, 1, 3)


class OpenCVSolver:
    def __init__(self, fisheye: bool):
        self.fisheye = fisheye

    def calibrate(self, size, board, views: list[View], options=None):
        obj = [board_xyz(board, v) for v in views]
        img = [v.image_points.astype(np.float64).reshape(-1, 1, 2) for v in views]
        if self.fisheye:
            flags = cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC | cv2.fisheye.CALIB_FIX_SKEW
            rms, K, D, rvecs, tvecs = cv2.fisheye.calibrate(obj, img, tuple(size), np.eye(3), np.zeros(4), flags=flags,
                                                            criteria=FISHEYE_CRITERIA)
            # cv2.fisheye.calibrate's rms is not an RMS over points: recompute it as ours is.
            errors = [self._project((K, D), o, r, t) - i.reshape(-1, 2) for o, i, r, t in zip(obj, img, rvecs, tvecs)]
            rms = float(np.sqrt(np.mean(np.concatenate(errors) ** 2) * 2))
        else:
            rms, K, D, rvecs, tvecs = cv2.calibrateCamera([o.astype(np.float32) for o in obj],
                                                          [i.astype(np.float32) for i in img], tuple(size), None, None)
        return float(rms), list(zip(rvecs, tvecs)), (K, D)

    def _project(self, cal, obj, rvec, tvec):
        K, D = cal
        obj = np.asarray(obj, np.float64).reshape(-1, 1, 3)
        rvec, tvec = np.asarray(rvec, np.float64).reshape(3, 1), np.asarray(tvec, np.float64).reshape(3, 1)
        if self.fisheye:
            return cv2.fisheye.projectPoints(obj, rvec, tvec, K, D)[0].reshape(-1, 2)
        return cv2.projectPoints(obj, rvec, tvec, K, D)[0].reshape(-1, 2)

    def predict(self, cal, board, view: View, pose):
        X = board_xyz(board, view)
        return fit_pose(lambda r, t: self._project(cal, X, r, t), view.image_points, *pose)


def held_out(solver, size, board, views: list[View], poses, folds: int) -> np.ndarray:
    """(len(views),) each view's held-out RMS, px: the lens refitted without its fold, its pose alone fitted."""
    rms = np.empty(len(views))
    for fold in np.array_split(np.arange(len(views)), folds):
        train = [views[i] for i in range(len(views)) if i not in fold]
        _, _, cal = solver.calibrate(size, board, train)
        for i in fold:
            e = solver.predict(cal, board, views[i], poses[i])
            rms[i] = np.sqrt(np.mean(np.sum(e ** 2, axis=1)))
    return rms


def run_set(name: str, folds: int) -> None:
    folder, spec, model, fisheye = SETS[name]
    size, names, points, ours_obs, photos = detections(folder, spec)
    board = ours_obs.board
    print(f"\n## {name}: {len(names)} of {photos} photos found by every detector, {spec.cols} x {spec.rows} "
          f"corners, {size[0]} x {size[1]}; our model {model}, OpenCV's {'fisheye' if fisheye else 'calibrateCamera'}")
    print("| detector | ours: RMS | ours: held-out RMS | OpenCV: RMS | OpenCV: held-out RMS |")
    print("| --- | --- | --- | --- | --- |")
    ids = np.arange(spec.cols * spec.rows)
    per_view = {}
    solvers = (OurSolver(model), OpenCVSolver(fisheye))
    for detector in DETECTORS:
        views = [View(n, p, ids) for n, p in zip(names, points[detector])]
        cells = []
        for k, solver in enumerate(solvers):
            rms, poses, _ = solver.calibrate(size, board, views)
            h = held_out(solver, size, board, views, poses, folds)
            if k == 0:
                per_view[detector] = h
            cells += [f"{rms:.5f}", f"{np.sqrt(np.mean(h ** 2)):.5f}"]
        print(f"| {detector} | {' | '.join(cells)} |")
    cli = CalibrationOptions(model=model, split_half=False)
    cal = calibrate(ours_obs, cli)
    print(f"ours calibrated as the CLI does (points weighed by their detected precision): RMS {cal.rms_px:.4f} px")
    print("\nheld-out RMS per view, our solver (px); last column: ours minus the best OpenCV detector")
    print("| view | " + " | ".join(DETECTORS) + " | ours - best OpenCV |")
    print("| --- |" + " --- |" * (len(DETECTORS) + 1))
    trailing = []
    for i, n in enumerate(names):
        row = [per_view[d][i] for d in DETECTORS]
        print(f"| {n} | " + " | ".join(f"{r:.4f}" for r in row) + f" | {row[0] - min(row[1:]):+.4f} |")
        if row[0] - min(row[1:]) > SWAP_PX:
            trailing.append((i, DETECTORS[1 + int(np.argmin(row[1:]))]))
    if trailing:
        # A view's held-out error depends on the lens the other views' corners give as much as on its own
        # corners: put the better detector's corners of those views into our set, and predict them again.
        swapped = list(points["ours"])
        for i, detector in trailing:
            swapped[i] = points[detector][i]
        views = [View(n, p, ids) for n, p in zip(names, swapped)]
        solver = solvers[0]
        _, poses, _ = solver.calibrate(size, board, views)
        h = held_out(solver, size, board, views, poses, folds)
        print(f"\nviews where ours trails by more than {SWAP_PX} px, their corners swapped for that detector's "
              "in our set (held-out RMS, our solver):")
        for i, detector in trailing:
            print(f"- {names[i]}: ours {per_view['ours'][i]:.4f} px; with {detector}'s corners {h[i]:.4f} px")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--folds", type=int, default=5)
    parser.add_argument("--sets", nargs="*", default=list(SETS), choices=list(SETS))
    parser.add_argument("--share", type=float, default=corner_symmetry.WINDOW_SHARE)
    parser.add_argument("--max-radius", type=float, default=corner_symmetry.MAX_RADIUS)
    parser.add_argument("--pre-blur", type=float, default=corner_symmetry.PRE_BLUR_SIGMA)
    args = parser.parse_args()
    # detect_photos(workers=1) runs in this process, so the fit reads these
    corner_symmetry.WINDOW_SHARE, corner_symmetry.MAX_RADIUS = args.share, args.max_radius
    corner_symmetry.PRE_BLUR_SIGMA = args.pre_blur
    print(f"symmetry fit: window {args.share:g} of the square, at most {args.max_radius:g} px; pre-blur {args.pre_blur:g} px")
    for name in args.sets:
        run_set(name, args.folds)


if __name__ == "__main__":
    main()
