"""The anamorphic figures in docs/anamorphic.md: lenses made by 3DE's own code, calibrated.

    .venv/bin/python bench/anamorphic.py [--views 20] [--noise 0.3]

For each squeeze (1.33, 1.5, 2), views of an 11 x 8 board (3 cm squares) through LDPK's
tde4_ldp_anamorphic_deg_4_rotate_squeeze_xy (tests/anamorphic_scene.py: a 1600 x 1200 frame, fy 1500 px,
fx = fy / squeeze, the lens's Cx02 -0.055, Cy02 -0.025, Cx22 0.012, Cy22 -0.018, degree-4 terms to 0.006
and a lens rotation of 0.2 degrees), with Gaussian noise per coordinate, are calibrated with --model brown,
anamorphic4 and auto. Printed per model: the RMS, the squeeze fy / fx against the truth, and the undistort
ST map against LDPK's: made for the calibration's own camera (its ideal image, as the map is used), and
for the true camera (a fixed ray), each its 95th percentile over the frame, with our own stated fixed-ray
uncertainty's beside it. The same without noise shows the model itself: LDPK's lens, exactly.
Times are provisional on a loaded machine.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from anamorphic_scene import SIZE, ldpk_distort, ldpk_scene, map_error  # noqa: E402
from zhang_calib.core.lens.distortion import full_vector  # noqa: E402
from zhang_calib.core.lens.undistort import distort_pixels  # noqa: E402
from zhang_calib.core.options import CalibrationOptions  # noqa: E402
from zhang_calib.core.solve.calibrate import calibrate  # noqa: E402


def own_map_error(cal, K_true, step: int = 8) -> np.ndarray:
    """The undistort map of `cal` for its own camera against LDPK's for the true one, at the same pixels."""
    xs, ys = np.arange(0, SIZE[0], step, dtype=float), np.arange(0, SIZE[1], step, dtype=float)
    ideal = np.stack(np.meshgrid(xs, ys), -1).reshape(-1, 2)
    truth = ldpk_distort(K_true, ideal)
    ours, ok = distort_pixels(cal.K, full_vector(cal.model, cal.distortion), ideal, model=cal.model)
    inside = (truth[:, 0] >= -0.5) & (truth[:, 0] <= SIZE[0] - 0.5) & (truth[:, 1] >= -0.5) & (truth[:, 1] <= SIZE[1] - 0.5)
    return np.where(ok, np.linalg.norm(ours - truth, axis=1), np.nan)[inside]


def stated_p95(cal) -> float:
    values = [x for row in cal.quality["projection_std_px"]["values"] for x in row if x is not None]
    return float(np.percentile(values, 95))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--views", type=int, default=20)
    parser.add_argument("--noise", type=float, default=0.3)
    args = parser.parse_args()
    for noise in (args.noise, 0.0):
        print(f"{args.views} views, {noise:g} px noise per coordinate")
        print("| squeeze | model | RMS px | squeeze error | map p95, own camera | map p95, true camera | "
              "stated p95 | time |")
        print("|---|---|---|---|---|---|---|---|")
        for squeeze in (1.33, 1.5, 2.0):
            obs, K = ldpk_scene(squeeze, args.views, np.random.default_rng(int(100 * squeeze)), noise_px=noise)
            for model in ("brown", "anamorphic4", "auto"):
                t = time.perf_counter()
                cal = calibrate(obs, CalibrationOptions(model=model))
                seconds = time.perf_counter() - t
                name = model if model != "auto" else f"auto ({cal.options['chosen_model']})"
                print(f"| {squeeze:g} | {name} | {cal.rms_px:.3f} | {100 * (cal.fy / cal.fx / squeeze - 1):+.4f}% | "
                      f"{np.nanpercentile(own_map_error(cal, K), 95):.4f} | {np.nanpercentile(map_error(cal, K), 95):.4f} | "
                      f"{stated_p95(cal):.3f} | {seconds:.1f} s |")
        print()


if __name__ == "__main__":
    main()
