"""Rigs calibrated together (core/solve/rig.py): accuracy on synthetic rigs, honesty of the reported
standard deviations against a Monte Carlo, and OpenCV's stereoCalibrate on the same detections, side by
side in one run.

    .venv/bin/python bench/rig.py               # every table
    .venv/bin/python bench/rig.py --trials 10   # a shorter Monte Carlo
    .venv/bin/python bench/rig.py --accuracy    # the accuracy table alone (2 draws: about 4 minutes)
    .venv/bin/python bench/rig.py --accuracy --seeds 8   # 8 draws per rig and shoot
    .venv/bin/python bench/rig.py --limits --seeds 3   # what each part of the rich shoot buys (about 4 minutes)
    .venv/bin/python bench/rig.py --rich-honesty --trials 20   # the Monte Carlo on the rich shoot (5 minutes)

The rigs (core/rig/synthetic.py, seeded, 0.3 px noise, 1 m scale): a toed-in stereo pair 0.5 m apart; the
same pair with one camera 1920 x 1080; three cameras in a fan, the outer two sharing no view (chained
through the middle one); four cameras, one a 170-degree fisheye; a pair of 190-degree fisheyes. Each is
shot two ways. The lean shoot: a 9 x 6 board of 80 mm squares 1 to 2.5 m away, tilted 10 to 45 degrees,
its centre within 35% of the frame, 30 to 60 instants. The rich shoot (synthetic.RICH_SHOOT): 27 x 19
corners of 28 mm (A1 paper) 0.8 to 1.8 m away, tilted 10 to 60 degrees, its centre within 80% of the frame,
every other instant midway between two neighbouring cameras, 300 instants. Errors are of each camera's pose relative
to the reference: rotation (degrees) and translation (mm), the worst camera's in the worst draw.

OpenCV: cv2.calibrateCamera on each camera, then cv2.stereoCalibrate (CALIB_USE_INTRINSIC_GUESS, the
intrinsics refined with the pose); its fisheye twin cv2.fisheye.stereoCalibrate from cv2.fisheye.calibrate
with no guess. Both answers' epipolar RMS is measured by one function (core/solve/rig.epipolar_errors).
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

import cv2  # noqa: E402

from zhang_calib.core.lens.distortion import as_dict, full_vector  # noqa: E402
from zhang_calib.core.lens.projection import project  # noqa: E402
from zhang_calib.core.options import CalibrationOptions  # noqa: E402
from zhang_calib.core.rig.record import Rig, RigCamera  # noqa: E402
from zhang_calib.core.rig.synthetic import (RICH_INSTANTS, RICH_SHOOT, fisheye, pinhole, relative_error,  # noqa: E402
                                            rig_scene)
from zhang_calib.core.rotation import matrix_to_rodrigues  # noqa: E402
from zhang_calib.core.solve.rig import calibrate_rig, epipolar_errors  # noqa: E402
from zhang_calib.core.types import Calibration, Observations, View, ViewResult  # noqa: E402

NOISE = 0.3
BOARD = {"pitch": 0.08, "distance_m": (1.0, 2.5), "spread": 0.35}
BROWN = CalibrationOptions(model="brown")
FISH = CalibrationOptions(model="fisheye")


def turned(make, name, yaw_deg, x, **kwargs):
    yaw = np.radians(yaw_deg)
    R = np.array([[np.cos(yaw), 0, np.sin(yaw)], [0, 1, 0], [-np.sin(yaw), 0, np.cos(yaw)]])
    return make(name, rvec=matrix_to_rodrigues(R), tvec=-R @ np.array([x, 0.0, 0.0]), **kwargs)


def rigs():
    pair = [pinhole("left"), turned(pinhole, "right", -12, 0.5)]  # toed in by 6 degrees each
    mixed = [pinhole("left"), turned(pinhole, "right", -12, 0.5, image_size=(1920, 1080), f=1400.0)]
    fan = [turned(pinhole, "a", 0, 0.0, f=800), turned(pinhole, "b", -30, 0.4, f=800), turned(pinhole, "c", -60, 0.8, f=800)]
    four = [turned(pinhole, "c0", 0, 0.0, f=800), turned(pinhole, "c1", -20, 0.3, f=800),
            turned(fisheye, "c2", -40, 0.6, fov_deg=170), turned(pinhole, "c3", -60, 0.9, f=800)]
    eyes = [fisheye("left", fov_deg=190), fisheye("right", fov_deg=190, rvec=(0.0, -0.05, 0.0), tvec=(-0.5, 0.0, 0.0))]
    return [("stereo pair, pinhole", pair, BROWN, 30), ("pair, 1280 x 960 and 1920 x 1080", mixed, BROWN, 30),
            ("3 cameras, chained", fan, BROWN, 45), ("4 cameras, one a fisheye", four, [BROWN, BROWN, FISH, BROWN], 60),
            ("fisheye pair, 190 degrees", eyes, FISH, 30)]


GOAL_DEG, GOAL_MM = 0.05, 0.5


def accuracy_table(seeds: int = 2):
    """Every rig shot twice over `seeds` draws: the lean shoot (BOARD, 30 to 60 instants) and the rich one
    (core/rig/synthetic.RICH_SHOOT). Per rig and shoot: the worst camera's error in the worst draw, the
    largest stated sigma (the norm of pose_std's rotation or translation part), the RMS over draws,
    cameras and the six components of error / its own std (near 1 when the std is honest), and whether
    every draw is within the goal."""
    print(f"accuracy: relative pose of each camera against the truth, {seeds} draws per row (goal: every draw "
          f"within {GOAL_DEG} deg and {GOAL_MM} mm)")
    print(f"  {'rig':<36} {'shoot':<5} {'instants':>8} {'worst deg':>10} {'(sigma)':>8} {'worst mm':>9} "
          f"{'(sigma)':>8} {'err/std':>7} {'goal':>5} {'time s':>7}")
    shoots = [("lean", lambda n: n, BOARD), ("rich", lambda n: RICH_INSTANTS, RICH_SHOOT)]
    for label, truth, options, lean_n in rigs():
        for shoot, instants, board in shoots:
            n = instants(lean_n)
            worst_rot = worst_t = sigma_rot = sigma_t = elapsed = 0.0
            ratios = []
            for seed in range(2027, 2027 + seeds):
                cameras, _ = rig_scene(truth, n, np.random.default_rng(seed), noise_px=NOISE, **board)
                start = time.perf_counter()
                rig = calibrate_rig(cameras, options)
                elapsed += time.perf_counter() - start
                for camera, true in zip(rig.cameras[1:], truth[1:]):
                    rotation, translation = relative_error(camera.rvec, camera.tvec, true)
                    worst_rot, worst_t = max(worst_rot, rotation), max(worst_t, 1000 * translation)
                    sigma_rot = max(sigma_rot, np.degrees(np.linalg.norm(camera.pose_std[:3])))
                    sigma_t = max(sigma_t, 1000 * np.linalg.norm(camera.pose_std[3:]))
                    ratios.append(_pose_error(camera, true) / camera.pose_std)
            met = "yes" if worst_rot <= GOAL_DEG and worst_t <= GOAL_MM else "no"
            honesty = float(np.sqrt(np.mean(np.square(ratios))))
            print(f"  {label:<36} {shoot:<5} {n:>8} {worst_rot:>10.4f} {sigma_rot:>8.4f} {worst_t:>9.3f} "
                  f"{sigma_t:>8.3f} {honesty:>7.2f} {met:>5} {elapsed:>7.1f}", flush=True)


def limits_table(seeds: int = 2):
    """The stereo pair shot richly, then with one thing of the shoot taken back at a time: what each buys.
    Each figure is the mean over `seeds` draws (one draw's stated sigma moves by some 10% with the shoot)."""
    print(f"what the rich shoot's parts buy: the stereo pair, one change at a time, the mean of {seeds} draws")
    print(f"  {'shoot':<44} {'sigma deg':>9} {'sigma mm':>9} {'cx std px':>9} {'fx std px':>9}")
    label, truth, options, _ = rigs()[0]
    lean = {"cols": 9, "rows": 6, "pitch": BOARD["pitch"]}
    variants = [("rich", {}, RICH_INSTANTS),
                ("tilts 10 to 45 degrees", {"tilt_deg": (10.0, 45.0)}, RICH_INSTANTS),
                ("no instants midway between the cameras", {"overlap": 0.0}, RICH_INSTANTS),
                ("centre within 35% of the frame", {"spread": 0.35}, RICH_INSTANTS),
                ("1 to 2.5 m away", {"distance_m": BOARD["distance_m"]}, RICH_INSTANTS),
                ("the 9 x 6 board of 80 mm", lean, RICH_INSTANTS),
                (f"{RICH_INSTANTS // 3} instants", {}, RICH_INSTANTS // 3)]
    for name, change, n in variants:
        figures = []
        for seed in range(2027, 2027 + seeds):
            cameras, _ = rig_scene(truth, n, np.random.default_rng(seed), noise_px=NOISE, **{**RICH_SHOOT, **change})
            rig = calibrate_rig(cameras, options)
            right = rig.cameras[1]
            figures.append([np.degrees(np.linalg.norm(right.pose_std[:3])), 1000 * np.linalg.norm(right.pose_std[3:]),
                            max(c.calibration.std["cx"] for c in rig.cameras),
                            max(c.calibration.std["fx"] for c in rig.cameras)])
        rot, t, cx, fx = np.mean(figures, axis=0)
        print(f"  {name:<44} {rot:>9.4f} {t:>9.3f} {cx:>9.2f} {fx:>9.2f}", flush=True)


def _pose_error(camera, true) -> np.ndarray:
    """(6,) the estimated T_cam_ref minus the truth, in pose_std's parameters (rotation vector, translation)."""
    return np.concatenate([camera.rvec - true.rvec, camera.tvec - true.tvec])


def monte_carlo(trials: int, rich: bool = False):
    """The pair's reported std against the spread of `trials` noisy draws of the same scene, shot lean or
    rich."""
    label, truth, options, n = rigs()[0]
    board, n = (RICH_SHOOT, RICH_INSTANTS) if rich else (BOARD, n)
    clean, _ = rig_scene(truth, n, np.random.default_rng(7), noise_px=0.0, **board)
    rng = np.random.default_rng(8)
    first = calibrate_rig(clean, options)
    singles = [c.calibration for c in first.cameras]  # the seeds: the joint optimum does not depend on them
    estimates, reported = [], []
    for _ in range(trials):
        noisy = [(name, Observations(obs.image_size, obs.board,
                                     [View(v.name, v.image_points + rng.normal(0, NOISE, v.image_points.shape),
                                           v.point_ids) for v in obs.views])) for name, obs in clean]
        rig = calibrate_rig(noisy, options, singles=singles)
        right = rig.cameras[1]
        estimates.append(np.concatenate([right.rvec, right.tvec, [right.calibration.fx, right.calibration.cx]]))
        reported.append(np.concatenate([right.pose_std, [right.calibration.std["fx"], right.calibration.std["cx"]]]))
    spread = np.std(estimates, axis=0, ddof=1)
    mean_reported = np.mean(reported, axis=0)
    names = ["rot x", "rot y", "rot z", "t x", "t y", "t z", "fx", "cx"]
    print(f"honesty: the pair's reported std / the spread of {trials} draws, {'rich' if rich else 'lean'} shoot (goal: within 25%; the spread of "
          f"{trials} draws is itself uncertain by {100 / np.sqrt(2 * trials):.0f}%)")
    print("  " + "  ".join(f"{n}: {r / s:.2f}" for n, r, s in zip(names, mean_reported, spread)))


def _opencv_points(cameras):
    out = {}
    for name, obs in cameras:
        board = np.column_stack([obs.board.object_points, np.zeros(len(obs.board.object_points))]).astype(np.float32)
        out[name] = {v.name.split("_")[-1]: (board[v.point_ids], v.image_points.astype(np.float32)) for v in obs.views}
    return out


def _as_rig(names, sizes, Ks, Ds, models, R, T, template: Rig) -> Rig:
    """OpenCV's answer as a Rig, so one function measures both answers' epipolar error."""
    cameras = []
    for k, name in enumerate(names):
        ours = template.camera(name).calibration
        distortion = as_dict(models[k], _full(models[k], Ds[k]))
        full = _full(models[k], Ds[k])
        views = []
        for v in ours.views:  # the same observed pixels: residual = observed - OpenCV's lens at our pose
            X = ours.board.object_points[v.point_ids]
            observed = project(ours.K, full_vector(ours.model, ours.distortion), v.rvec, v.tvec, X, model=ours.model) \
                + v.residuals
            views.append(ViewResult(v.name, v.rvec, v.tvec, v.rms_px, v.point_ids,
                                    observed - project(Ks[k], full, v.rvec, v.tvec, X, model=models[k]), v.inlier))
        cal = Calibration(sizes[k], models[k], Ks[k], distortion, ours.board, float("nan"), {}, views, {})
        rvec, tvec = (np.zeros(3), np.zeros(3)) if k == 0 else (cv2.Rodrigues(R)[0].ravel(), T.ravel())
        cameras.append(RigCamera(name, cal, rvec, tvec))
    return Rig(cameras, template.instants, template.pairing)


def _full(model, D):
    D = np.asarray(D, float).ravel()
    if model == "fisheye":
        full = np.zeros(6)
        full[[0, 1, 4, 5]] = D[:4]
        return full
    return np.array([D[0], D[1], D[2], D[3], D[4], 0.0])


def against_opencv():
    print("against OpenCV on the same detections (one run, provisional timings)")
    for label, truth, options, n, fish in (("stereo pair, pinhole", rigs()[0][1], BROWN, 30, False),
                                           ("fisheye pair, 190 degrees", rigs()[4][1], FISH, 30, True)):
        cameras, _ = rig_scene(truth, n, np.random.default_rng(2027), noise_px=NOISE, **BOARD)
        start = time.perf_counter()
        ours = calibrate_rig(cameras, options)
        our_time = time.perf_counter() - start
        points = _opencv_points(cameras)
        shared = sorted(set(points["left"]) & set(points["right"]))
        size = cameras[0][1].image_size
        obj = [points["left"][k][0] for k in shared]
        left = [points["left"][k][1] for k in shared]
        right = [points["right"][k][1] for k in shared]
        start = time.perf_counter()
        try:
            if fish:
                Ks, Ds = [], []
                for name in ("left", "right"):
                    every = list(points[name].values())
                    _, K, D, _, _ = cv2.fisheye.calibrate([o.reshape(-1, 1, 3) for o, _ in every],
                                                          [u.reshape(-1, 1, 2) for _, u in every], size, None, None,
                                                          flags=cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC | cv2.fisheye.CALIB_FIX_SKEW)
                    Ks.append(K)
                    Ds.append(D)
                rms, K1, D1, K2, D2, R, T, *_ = cv2.fisheye.stereoCalibrate(
                    [o.reshape(-1, 1, 3) for o in obj], [u.reshape(-1, 1, 2) for u in left],
                    [u.reshape(-1, 1, 2) for u in right], Ks[0], Ds[0], Ks[1], Ds[1], size,
                    flags=cv2.fisheye.CALIB_USE_INTRINSIC_GUESS | cv2.fisheye.CALIB_FIX_SKEW)
            else:
                Ks, Ds = [], []
                for name in ("left", "right"):
                    every = list(points[name].values())
                    _, K, D, _, _ = cv2.calibrateCamera([o for o, _ in every], [u for _, u in every], size, None, None)
                    Ks.append(K)
                    Ds.append(D)
                rms, K1, D1, K2, D2, R, T, E, F = cv2.stereoCalibrate(
                    obj, left, right, Ks[0], Ds[0], Ks[1], Ds[1], size, flags=cv2.CALIB_USE_INTRINSIC_GUESS)
            cv_time = time.perf_counter() - start
            theirs = _as_rig(["left", "right"], [size, size], [K1, K2], [D1, D2],
                             ["fisheye" if fish else "brown"] * 2, R, T, ours)
            cv_epi = epipolar_errors(theirs)[0]["rms_px"]
            cv_baseline = 1000 * float(np.linalg.norm(T))
            verdict = (f"OpenCV: epipolar RMS {cv_epi:.4f} px, baseline {cv_baseline:.2f} mm, {cv_time:.2f} s")
        except cv2.error as error:
            cv_time = time.perf_counter() - start
            verdict = f"OpenCV fails after {cv_time:.2f} s: {str(error).strip().splitlines()[-1][:120]}"
            cv_baseline = None
        right = ours.cameras[1]
        our_baseline, sigma = 1000 * right.baseline_m, 1000 * right.baseline_std_m
        print(f"  {label}: ours: epipolar RMS {ours.epipolar[0]['rms_px']:.4f} px, baseline {our_baseline:.2f} "
              f"+/- {sigma:.2f} mm, {our_time:.2f} s; {verdict}")
        if cv_baseline is not None:
            print(f"    baselines {abs(our_baseline - cv_baseline) / sigma:.2f} sigma apart; time ratio (ours / "
                  f"OpenCV) {our_time / cv_time:.2f}; truth {1000 * np.linalg.norm(truth[1].tvec):.2f} mm")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=40, help="Monte Carlo draws (default 40)")
    parser.add_argument("--accuracy", action="store_true", help="the accuracy table only")
    parser.add_argument("--limits", action="store_true", help="what each part of the rich shoot buys, on the pair")
    parser.add_argument("--rich-honesty", action="store_true",
                        help="the Monte Carlo alone, on the pair's rich shoot (--trials draws)")
    parser.add_argument("--seeds", type=int, default=2, help="draws per rig and shoot in the accuracy table, per row of --limits (default 2)")
    args = parser.parse_args()
    print(f"OpenCV {cv2.__version__}, numpy {np.__version__}")
    if args.limits:
        limits_table(args.seeds)
        return
    if args.rich_honesty:
        monte_carlo(args.trials, rich=True)
        return
    accuracy_table(args.seeds)
    if args.accuracy:
        return
    monte_carlo(args.trials)
    against_opencv()


if __name__ == "__main__":
    main()
