"""What the quality figures and --model auto cost, and how calibration scales, measured in one run.

    .venv/bin/python bench/quality.py            # the quality overhead and auto (about a minute)
    .venv/bin/python bench/quality.py --full     # also 2,000 to 20,000 views x 54 points, time and peak memory

1. The quality figures (core/quality.assess: the projection-uncertainty maps, coverage, trust) against
   the rest of a calibration, on 20 views of a 9 x 6 board: best of --repeat wall times of each.
2. `--model auto` (five candidates and the cross-validation) against `--model brown` on 400 views x
   192 corners.
3. With --full: 2,000, 5,000 and 20,000 views x 54 points (20,000 is a long clip's worth) with brown,
   each in a fresh process, its wall time and peak resident memory: memory must grow linearly.
The views are `zhang_calib.core.synthetic.random_scene` (seeded, 0.2 px noise).
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

import numpy as np

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
sys.path.insert(0, ROOT)

from zhang_calib.core.solve import stages  # noqa: E402
from zhang_calib.core.solve.calibrate import calibrate  # noqa: E402
from zhang_calib.core.trust import quality  # noqa: E402
from zhang_calib.core.options import CalibrationOptions  # noqa: E402
from zhang_calib.core.synthetic import random_scene  # noqa: E402


def best_of(repeat: int, work) -> float:
    best = np.inf
    for _ in range(repeat):
        start = time.perf_counter()
        work()
        best = min(best, time.perf_counter() - start)
    return best


def quality_overhead(repeat: int) -> tuple[float, float]:
    """(seconds for a brown calibration without the quality figures, seconds for the figures)."""
    obs, _, _ = random_scene(20, 9, 6, np.random.default_rng(3))
    options = CalibrationOptions(model="brown")
    state = {}

    def without_quality():
        problem = stages.prepare(obs, options)
        start = stages.seed(problem)
        fit = stages.outlier_pass(problem, stages.robust_pass(problem, stages.refine(problem, start)))
        stats = stages.measure_uncertainty(problem, fit)
        state["cal"], state["cov"] = stages.pack(problem, fit, stats, start), stats.covariance

    base = best_of(repeat, without_quality)
    figures = best_of(repeat, lambda: quality.assess(state["cal"], state["cov"]))
    return base, figures


def auto_against_brown(repeat: int) -> tuple[float, float, str]:
    obs, _, _ = random_scene(400, 16, 12, np.random.default_rng(0), image_size=(1920, 1080))
    brown = best_of(repeat, lambda: calibrate(obs, CalibrationOptions(model="brown")))
    chosen = {}
    auto = best_of(repeat, lambda: chosen.setdefault("model", calibrate(obs).model))
    return brown, auto, chosen["model"]


MANY = """
import resource, sys, time
import numpy as np
sys.path.insert(0, sys.argv[1])
from zhang_calib.core.solve.calibrate import calibrate
from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.synthetic import random_scene
obs, _, _ = random_scene(int(sys.argv[2]), 9, 6, np.random.default_rng(0))
start = time.perf_counter()
cal = calibrate(obs, CalibrationOptions(model="brown"))
print(time.perf_counter() - start, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, cal.fx)
"""


#: the view counts of --full
MANY_VIEWS = (2000, 5000, 20000)


def many_views(views: int) -> tuple[float, float]:
    out = subprocess.run([sys.executable, "-c", MANY, ROOT, str(views)], capture_output=True, text=True,
                         check=True).stdout.split()
    return float(out[0]), float(out[1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--full", action="store_true", help="also 2,000 to 20,000 views x 54 points")
    args = parser.parse_args()
    base, figures = quality_overhead(args.repeat)
    print("| measurement | seconds | ratio |")
    print("|---|---|---|")
    print(f"| 20 views x 54: calibration without the quality figures | {base:.3f} | |")
    print(f"| 20 views x 54: the quality figures | {figures:.3f} | {100 * figures / base:.0f}% of the rest |")
    brown, auto, model = auto_against_brown(args.repeat)
    print(f"| 400 views x 192: --model brown | {brown:.2f} | |")
    print(f"| 400 views x 192: --model auto (chose {model}) | {auto:.2f} | {auto / brown:.1f}x brown |")
    if args.full:
        for views in MANY_VIEWS:
            seconds, megabytes = many_views(views)
            print(f"| {views:,} views x 54: --model brown | {seconds:.1f} | peak memory {megabytes:.0f} MB |")


if __name__ == "__main__":
    main()
