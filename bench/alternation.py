"""What Zhang's alternation (technical report, section 3.3) adds before the full refinement, measured.

    .venv/bin/python bench/alternation.py      # about a minute

The seed of a calibration is the closed form and the linear distortion estimate; the alternation
(`CalibrationOptions.alternations` rounds of distortion estimate, then the refinement with the
distortion held) may follow, then the full maximum-likelihood refinement. For each data set and model
this prints, with 0 and 2 rounds: the full refinement's iterations, the RMS, the processor time, and
the largest difference between the two results in K (px) and in the coefficients. Data: seeded
synthetic scenes (30 views of 9 x 6, 1280 x 960, k1 from -0.45 to 0.3), bench/solver.py's 150 and 400
views, OpenCV's sample photos (tests/data/opencv-left, detected here) and Zhang's 1998 data.
"""
from __future__ import annotations

import os
import sys
import time
import warnings

import numpy as np

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, "tests"))

from zhang_calib.core.options import CalibrationOptions  # noqa: E402
from zhang_calib.core.patterns import BoardSpec  # noqa: E402
from zhang_calib.core.solve.calibrate import calibrate  # noqa: E402
from zhang_calib.core.synthetic import random_scene  # noqa: E402


def data_sets():
    K = np.array([[800.0, 0.0, 640.0], [0.0, 800.0, 480.0], [0.0, 0.0, 1.0]])
    for k1 in (-0.05, -0.3, -0.45, 0.3):
        full = np.array([k1, 0.1 * abs(k1), 0.001, -0.001, 0.0, 0.0])
        obs, _, _ = random_scene(30, 9, 6, np.random.default_rng(3), image_size=(1280, 960), K=K, full=full)
        yield f"synthetic, k1 = {k1:g}", obs, ["brown", "radial3", "division2"] if k1 < 0 else ["brown"]
    for n, (cols, rows) in ((150, (14, 10)), (400, (16, 12))):
        yield f"{n} x {cols * rows} (bench/solver.py)", random_scene(n, cols, rows, np.random.default_rng(n))[0], ["brown"]
    from zhang_calib.detect import detect_photos

    photos = detect_photos([os.path.join(ROOT, "tests", "data", "opencv-left")], BoardSpec("chessboard", 9, 6, "25mm"),
                           cache_dir=None)
    yield "OpenCV's sample photos", photos.observations, ["brown", "radial2", "radial3", "brown4"]
    import zhang_data

    yield "Zhang's 1998 data", zhang_data.observations(), ["radial2", "brown"]


def fit(obs, model: str, rounds: int):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        start = time.process_time()
        cal = calibrate(obs, CalibrationOptions(model=model, alternations=rounds))
        return cal, time.process_time() - start


def main() -> int:
    print("| data | model | iterations (0 / 2 rounds) | RMS px | processor s (0 / 2) | max |d K| px | max |d coef| |")
    print("|---|---|---|---|---|---|---|")
    for name, obs, models in data_sets():
        for model in models:
            (a, ta), (b, tb) = fit(obs, model, 0), fit(obs, model, 2)
            d_K = np.abs(np.asarray(a.K) - np.asarray(b.K)).max()
            d_coef = max(abs(a.distortion[k] - b.distortion[k]) for k in a.distortion)
            print(f"| {name} | {model} | {a.iterations} / {b.iterations} | {a.rms_px:.4f} | {ta:.2f} / {tb:.2f} | "
                  f"{d_K:.1e} | {d_coef:.1e} |")
            sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
