"""The lens grid's figures in docs/lens-grid.md, measured against OpenCV on the same shots.

    .venv/bin/python bench/grid.py [--trials 20]

Each trial is a synthetic lens grid (core/synthetic.py: lens_grid_scene): one straight-on shot of a
31 x 21 chart filling a 1200 x 800 frame, tilted under 2 degrees, 0.3 px noise per coordinate, a brown
lens (k1 -0.12, k2 0.08, p1 4e-4, p2 -3e-4, k3 -0.02, the principal point (6.3, -4.2) px off centre),
the focal length (1000 px) given. For each:

- ours: `calibrate --grid --model brown --focal-px 1000`, the principal point free;
- OpenCV: cv2.calibrateCamera on the same view with CALIB_USE_INTRINSIC_GUESS | CALIB_FIX_FOCAL_LENGTH
  (k1, k2, p1, p2, k3 and the principal point free, the same parameters);
- the error: how far each lens puts a ray from where the true lens puts it, over a 16 px grid on the
  whole frame, after the camera rotation that best re-aligns the two (core/synthetic.py: aligned_error),
  its 95th percentile; and ours' stated aligned uncertainty (the quality map), its 95th percentile;
- then a second shot, tilted 30 degrees, at 0.9 times the distance: ours with the focal length given, and
  with it measured by that shot.

The times are the solve alone, each side, in this process; they are provisional on a loaded machine.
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

from zhang_calib.core.lens.distortion import full_vector  # noqa: E402
from zhang_calib.core.options import CalibrationOptions  # noqa: E402
from zhang_calib.core.solve.calibrate import calibrate  # noqa: E402
from zhang_calib.core.synthetic import aligned_error, lens_grid_scene  # noqa: E402


def _p95(error: np.ndarray) -> float:
    return float(np.nanpercentile(error, 95))


def _stated_p95(cal) -> float:
    values = [x for row in cal.quality["projection_std_aligned_px"]["values"] for x in row if x is not None]
    return float(np.percentile(values, 95))


def opencv_grid(obs, focal: float):
    """cv2.calibrateCamera on the one view, the focal length fixed: (K, (5,) distortion)."""
    view = obs.views[0]
    W, H = obs.image_size
    board = np.column_stack([obs.board.object_points[view.point_ids], np.zeros(len(view.point_ids))])
    K0 = np.array([[focal, 0.0, (W - 1) / 2], [0.0, focal, (H - 1) / 2], [0.0, 0.0, 1.0]])
    _, K, d, _, _ = cv2.calibrateCamera([board.astype(np.float32)], [view.image_points.astype(np.float32)], (W, H),
                                        K0, None, flags=cv2.CALIB_USE_INTRINSIC_GUESS | cv2.CALIB_FIX_FOCAL_LENGTH)
    return K, d.ravel()[:5]


def trial(seed: int) -> dict:
    obs, K, full = lens_grid_scene(np.random.default_rng(seed))
    size = obs.image_size
    focal = float(K[0, 0])

    def error(cal):
        return _p95(aligned_error(cal.K, full_vector(cal.model, cal.distortion), cal.model, K, full, "brown", size))

    t = time.perf_counter()
    ours = calibrate(obs, CalibrationOptions(model="brown", grid=True, focal_px=focal))
    t_ours = time.perf_counter() - t
    t = time.perf_counter()
    K_cv, d_cv = opencv_grid(obs, focal)
    t_cv = time.perf_counter() - t
    error_cv = _p95(aligned_error(K_cv, np.append(d_cv, 0.0), "brown", K, full, "brown", size))
    two, _, _ = lens_grid_scene(np.random.default_rng(seed), tilted_deg=30.0, tilted_distance=0.9)
    given = calibrate(two, CalibrationOptions(model="brown", grid=True, focal_px=focal))
    measured = calibrate(two, CalibrationOptions(model="brown", grid=True))
    return {"ours": error(ours), "stated": _stated_p95(ours), "opencv": error_cv, "t_ours": t_ours, "t_cv": t_cv,
            "tilted": error(given), "tilted_stated": _stated_p95(given), "measured": error(measured),
            "focal_error": measured.fy - focal, "focal_std": measured.std["fy"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=20)
    args = parser.parse_args()
    rows = [trial(seed) for seed in range(args.trials)]
    print(f"{args.trials} synthetic lens grids, 31 x 21 corners, 1200 x 800, 0.3 px, focal length given")
    print("| seed | one shot: ours p95 | its stated p95 | OpenCV p95 | + tilted shot: ours p95 | its stated p95 "
          "| + tilted, focal measured: p95 | focal error / std |")
    print("|---|---|---|---|---|---|---|---|")
    for seed, r in enumerate(rows):
        print(f"| {seed} | {r['ours']:.3f} | {r['stated']:.3f} | {r['opencv']:.3f} | {r['tilted']:.3f} | "
              f"{r['tilted_stated']:.3f} | {r['measured']:.3f} | {r['focal_error']:+.2f} / {r['focal_std']:.2f} px |")

    def column(key):
        return np.array([r[key] for r in rows])
    print(f"one shot: ours p95 median {np.median(column('ours')):.3f} px, worst {column('ours').max():.3f}; "
          f"OpenCV median {np.median(column('opencv')):.3f}, worst {column('opencv').max():.3f}; ours minus "
          f"OpenCV at most {np.max(column('ours') - column('opencv')):+.4f} px")
    print(f"one shot: ours' error over its stated p95: median {np.median(column('ours') / column('stated')):.2f}, "
          f"worst {np.max(column('ours') / column('stated')):.2f}")
    print(f"with the tilted shot: p95 median {np.median(column('tilted')):.3f} px, worst {column('tilted').max():.3f}; "
          f"{int(np.sum(column('tilted') <= 0.1))} of {len(rows)} within 0.1 px; stated p95 median "
          f"{np.median(column('tilted_stated')):.3f}")
    z = column("focal_error") / column("focal_std")
    print(f"focal length measured by the tilted shot: |error| / std median {np.median(np.abs(z)):.2f}, "
          f"worst {np.abs(z).max():.2f}")
    print(f"time (provisional): ours {np.median(column('t_ours')) * 1000:.0f} ms, OpenCV "
          f"{np.median(column('t_cv')) * 1000:.1f} ms a shot (median), ours with the trust map and the uncertainty")


if __name__ == "__main__":
    main()
