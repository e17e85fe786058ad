"""The lens library's goals on a synthetic 18-55 mm kit zoom (docs/library.md), measured.

    .venv/bin/python bench/library.py [--model brown|auto] [--views 60]

1. Five stations (18, 24, 35, 45, 55 mm at 2 m; 60 views of a 12 x 9 board filling 80% of the frame's
   height and pushed into its corners, 0.3 px noise) of the
   lens of core/library/synthetic.py: focal-dependent distortion (3% barrel to 0.5% pincushion at the
   frame corner), principal-point drift and breathing. Each station's own error against the truth.
2. Leave one inner station out: the library of the other four, evaluated at the station left out,
   against the true lens (after the best re-aligning rotation, over a grid on the whole frame): the RMS
   over the frame, over its best 95%, the 95th percentile, and the share of the frame within twice the
   stated (aligned) uncertainty. Goal: the RMS over 95% of the frame within 0.3 px, and within the
   stated uncertainty.
3. The .ulens tables evaluated independently (Unreal's importer's parsing and its spherical model's
   formula, tests/test_library_exchange.py) against our interpolation, at the stations and between
   them. Goal: within 0.01 px.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.test_library_exchange import frame_rays, our_pixels, unreal_pixels  # noqa: E402
from zhang_calib.core.library.build import StationInput, build_library, leave_one_out  # noqa: E402
from zhang_calib.core.library.compare import aligned_difference  # noqa: E402
from zhang_calib.core.library.evaluate import calibration_at  # noqa: E402
from zhang_calib.core.library.record import LensLibrary  # noqa: E402
from zhang_calib.core.library.synthetic import truth_calibration, zoom_station  # noqa: E402
from zhang_calib.core.options import CalibrationOptions  # noqa: E402
from zhang_calib.core.trust import quality  # noqa: E402
from zhang_calib.exchange.ulens import implied_sensor_mm, ulens_json  # noqa: E402

FOCALS = (18.0, 24.0, 35.0, 45.0, 55.0)


def frame_grid(size):
    _, _, xs, ys = quality.grid(size)
    X, Y = np.meshgrid(xs, ys)
    return np.column_stack([X.ravel(), Y.ravel()])


def against_truth(cal, focal):
    """(aligned error per grid point, the stated aligned std there)."""
    truth = truth_calibration(focal)
    error = aligned_difference(truth, cal, frame_grid(cal.image_size))
    std = np.array([[np.nan if v is None else v for v in row]
                    for row in cal.quality["projection_std_aligned_px"]["values"]], float).ravel()
    return error, std


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", default="brown")
    parser.add_argument("--views", type=int, default=60)
    args = parser.parse_args()
    rng = np.random.default_rng(1)
    inputs = []
    for f in FOCALS:
        # A board filling most of the frame, pushed into the corners: how a library's stations are shot.
        settings, obs = zoom_station(f, rng, n_views=args.views, board=(12, 9), board_fraction=0.8, spread=0.35)
        inputs.append(StationInput(f"synthetic {f:g} mm", settings, {"focal": "given", "focus": "given"}, obs))
    start = time.perf_counter()
    library = build_library(inputs, CalibrationOptions(model=args.model))
    print(f"1. {len(FOCALS)} stations, {args.views} views each, model {library.model}: built in "
          f"{time.perf_counter() - start:.1f} s (provisional: the machine is shared)")
    print("   station   rms px  vs truth rms/max px  leave-one-out (vs its own calibration) rms/max px")
    for s in library.stations:
        error, _ = against_truth(s.calibration, s.settings.focal_mm)
        loo = s.leave_one_out.get("zoom")
        loo_text = f"{loo['rms_px']:.3f} / {loo['max_px']:.3f}" if loo else "end of the range"
        print(f"   {s.name:<9} {s.calibration.rms_px:6.3f}  {np.sqrt(np.nanmean(error ** 2)):.3f} / {np.nanmax(error):.3f}"
              f"        {loo_text}")
    print("2. leave one inner station out, against the truth (aligned, over the whole frame):")
    print("   left out  rms px  rms best 95%  p95 px  stated rms px  within 2 sigma  goal (<= 0.3 px, within)")
    met = True
    for k in (1, 2, 3):
        others = [s for i, s in enumerate(library.stations) if i != k]
        sub = LensLibrary(library.name, library.model, [type(s)(s.name, s.settings, s.settings_from, s.source,
                                                                s.calibration, s.held_out_rms_px) for s in others])
        leave_one_out(sub)
        focal = library.stations[k].settings.focal_mm
        cal = calibration_at(sub, focal)
        error, std = against_truth(cal, focal)
        ok = np.isfinite(error)
        best = np.sort(error[ok])[: int(0.95 * ok.sum())]
        rms95 = float(np.sqrt(np.mean(best ** 2)))
        within = float(np.mean(error[ok] <= 2 * std[ok]))
        good = rms95 <= 0.3 and within >= 0.95
        met &= good
        print(f"   {focal:5.0f} mm  {np.sqrt(np.mean(error[ok] ** 2)):6.3f}  {rms95:12.3f}  {np.percentile(error[ok], 95):6.3f}"
              f"  {np.sqrt(np.nanmean(std ** 2)):13.3f}  {100 * within:13.1f}%  {'met' if good else 'NOT met'}")
    data = ulens_json(library, implied_sensor_mm(library))
    rows = len(data["cameraParameterTables"][0]["data"].split(";"))
    worst = 0.0
    settings = sorted(set(FOCALS) | {0.5 * (a + b) for a, b in zip(FOCALS, FOCALS[1:])} | {20.0, 29.0, 50.0})
    for focal in settings:
        cal = calibration_at(library, focal)
        points = frame_rays(cal)
        worst = max(worst, float(np.abs(unreal_pixels(data, 200.0, focal, points) - our_pixels(cal, points)).max()))
    print(f"3. .ulens: {rows} rows; Unreal's formula on its tables against our interpolation at {len(settings)} settings "
          f"(stations and between): worst {worst:.4f} px  goal (< 0.01 px) {'met' if worst < 0.01 else 'NOT met'}")
    return 0 if met and worst < 0.01 else 1


if __name__ == "__main__":
    sys.exit(main())
