"""How often a fisheye calibration converges: ours against cv2.fisheye.calibrate, on synthetic sets of
150-200 degree lenses (docs/wide-lenses.md, "Convergence").

    .venv/bin/python bench/fisheye_convergence.py [--trials 50] [--views 20]

Each set is core/synthetic.py's fisheye_scene: a 9 x 6 board in `--views` poses, half of them far out in
the field where the frame's corners are, 0.3 px of noise, 1280 x 960. A calibration has converged when
its RMS is at most 0.5 px (0.42 is the noise's) and fx is within 1% of the truth. OpenCV runs with
CALIB_RECOMPUTE_EXTRINSIC | CALIB_FIX_SKEW, and again with CALIB_CHECK_COND added, as its tutorial
recommends; an exception (its "Ill-conditioned matrix" and the like) counts as a failure. Also printed:
the parity of the two where both converge (largest K and k differences), and the time of each.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import cv2  # noqa: E402

from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.solve.calibrate import calibrate  # noqa: E402
from zhang_calib.core.errors import CalibrationError  # noqa: E402
from zhang_calib.core.synthetic import fisheye_scene  # noqa: E402


def opencv_fisheye(obs, check_cond: bool):
    board = obs.board.object_points
    objects = [np.column_stack([board[v.point_ids], np.zeros(len(v.point_ids))]).reshape(-1, 1, 3) for v in obs.views]
    images = [v.image_points.reshape(-1, 1, 2) for v in obs.views]
    flags = cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC | cv2.fisheye.CALIB_FIX_SKEW
    if check_cond:
        flags |= cv2.fisheye.CALIB_CHECK_COND
    criteria = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 1000, 1e-15)
    rms, K, D, _, _ = cv2.fisheye.calibrate(objects, images, obs.image_size, np.zeros((3, 3)), np.zeros(4),
                                            flags=flags, criteria=criteria)
    return rms, K, D.ravel()


def converged(rms, K, K_true) -> bool:
    return rms <= 0.5 and abs(K[0, 0] / K_true[0, 0] - 1) < 0.01


def run(fov: float, trials: int, views: int) -> None:
    counts = {"ours": 0, "opencv": 0, "opencv+CHECK_COND": 0}
    seconds = {key: 0.0 for key in counts}
    parity_K = parity_k = 0.0
    both = 0
    for i in range(trials):
        obs, K, _ = fisheye_scene(views, 9, 6, np.random.default_rng(10_000 + i), fov_deg=fov)
        start = time.perf_counter()
        try:
            cal = calibrate(obs, CalibrationOptions(model="fisheye"))
            ours = converged(cal.rms_px, cal.K, K)
        except CalibrationError:
            cal, ours = None, False
        seconds["ours"] += time.perf_counter() - start
        counts["ours"] += ours
        for key, check_cond in (("opencv", False), ("opencv+CHECK_COND", True)):
            start = time.perf_counter()
            try:
                rms, K_cv, D_cv = opencv_fisheye(obs, check_cond)
                success = converged(rms, K_cv, K)
            except cv2.error:
                success = False
            seconds[key] += time.perf_counter() - start
            counts[key] += success
            if key == "opencv" and success and ours:
                both += 1
                parity_K = max(parity_K, float(np.abs(K_cv - cal.K).max()))
                parity_k = max(parity_k, float(np.abs(D_cv - [cal.distortion[n] for n in ("k1", "k2", "k3", "k4")]).max()))
    line = ", ".join(f"{key} {counts[key]}/{trials} ({100 * counts[key] / trials:.0f}%, "
                     f"{1000 * seconds[key] / trials:.0f} ms)" for key in counts)
    print(f"{fov:.0f} deg: {line}; where both converge ({both}): |dK| <= {parity_K:.1e} px, |dk| <= {parity_k:.1e}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=50)
    parser.add_argument("--views", type=int, default=20)
    args = parser.parse_args()
    print(f"{args.trials} synthetic sets of {args.views} views per lens, 0.3 px noise:")
    for fov in (150.0, 180.0, 190.0, 200.0):
        run(fov, args.trials, args.views)


if __name__ == "__main__":
    main()
