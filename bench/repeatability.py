"""How honest the standard deviations are, and what that costs: the figures of docs/theory.md ("How
sure: the views against each other" and the trust threshold's table), measured in one run.

    .venv/bin/python bench/repeatability.py                       # everything on the sample photos (minutes)
    .venv/bin/python bench/repeatability.py --sets tests/data/gesma-webcam/observations.json \
        tests/data/udacity-camera-cal/observations.json          # also other sets' observations (theory.md's table)
    .venv/bin/python bench/repeatability.py --only cost --baseline ae7477d

1. **Split halves of real photos, as a new user would test them**: the even and the odd photos of a
   set, each calibrated with the default options (`auto` chooses each half's model), compared: every
   intrinsic's difference in the halves' combined sigmas, reported and of pixel noise alone, and the
   halves' aligned projection difference over the region both covered beside what their covariances
   predict. Then the full set's own check (the result's `repeatability`, the chosen model for both
   halves). The sets: tests/data/opencv-left, and any observations file given with --sets.
2. **Monte Carlo with errors the views share** (core/synthetic.py: correlated_scene): 20 views of a
   9 x 6 board, 0.2 px noise, a new scene each trial: clean, a board bowed 0.5 and 2 mm, a per-view
   corner bias of 0.5 px, a board moved 0.5 mm between two exposures; model brown. Each parameter's
   spread over the trials against the RMS of the std reported, today's (pixel noise alone) and ours;
   the RMS error against the truth too (a bias every view shares is in it, not in the spread).
3. **The cost**: `python -m zhang_calib calibrate OBS.json` as a whole process on 30 synthetic views
   (no detection: the strictest case), this tree against --baseline REV (its files exported with git
   archive) and with --no-split-half, alternating runs, best of --repeat; then calibrate() in this
   process on those views and on the sample photos, with and without the split-half check, and what
   the views' jackknife and the split-half check take inside it.
4. **The trust threshold's table** (docs/theory.md): the trusted share of the sample photos with
   radial2, and of a 15-view synthetic set with brown, at 0.5, 1 and 2 px.
"""
from __future__ import annotations

import argparse
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from zhang_calib.core.io import load_observations, save_observations  # noqa: E402
from zhang_calib.core.options import CalibrationOptions  # noqa: E402
from zhang_calib.core.solve.calibrate import calibrate  # noqa: E402
from zhang_calib.core.synthetic import CORRELATED_ERRORS, correlated_monte_carlo, random_scene  # noqa: E402
from zhang_calib.core.trust.repeatability import projection_difference, split_halves  # noqa: E402
from zhang_calib.core.lens.camera_model import GLOBAL_NAMES, global_vector  # noqa: E402
from zhang_calib.core.lens.distortion import full_vector  # noqa: E402
from zhang_calib.core.types import Observations  # noqa: E402

SAMPLE = ROOT / "tests" / "data" / "opencv-left"
INTRINSICS = ("fx", "fy", "cx", "cy")


def sample_observations() -> Observations:
    from zhang_calib.core.patterns import BoardSpec
    from zhang_calib.detect import detect_photos

    return detect_photos([SAMPLE], BoardSpec("chessboard", 9, 6, "25mm"), workers=1).observations


def _covariance(cal, key: str) -> np.ndarray:
    """(11, 11) a calibration's covariance in GLOBAL_NAMES order: the reported one, or pixel noise's
    (its std with the reported correlations, as the quality object keeps only the reported matrix)."""
    block = cal.quality["covariance"]
    matrix = np.zeros((len(GLOBAL_NAMES),) * 2)
    index = [GLOBAL_NAMES.index(n) for n in block["names"]]
    matrix[np.ix_(index, index)] = block["matrix"]
    if key == "pixel noise":
        noise = cal.quality["view_agreement"]["std_pixel_noise"]
        scale = np.array([noise.get(n, 0.0) / cal.std[n] if cal.std.get(n) else 0.0 for n in GLOBAL_NAMES])
        matrix = matrix * np.outer(scale, scale)
    return matrix


def halves_as_a_user(name: str, obs: Observations) -> None:
    """Section 1 for one set."""
    first, second = split_halves(len(obs.views))
    halves = [Observations(obs.image_size, obs.board, [obs.views[i] for i in h]) for h in (first, second)]
    full = calibrate(obs)
    cals = [calibrate(h, CalibrationOptions(split_half=False)) for h in halves]
    W, H = obs.image_size
    print(f"\n### {name}: {len(obs.views)} views, {W} x {H}; the halves chose {cals[0].model} and {cals[1].model}")
    print("| | even photos | odd photos | difference / combined sigma, reported | ..., pixel noise alone |")
    print("| --- | --- | --- | --- | --- |")
    worst = {"reported": 0.0, "pixel noise": 0.0}
    for n in INTRINSICS:
        a, b = (getattr(c, n) for c in cals)
        s = [c.std[n] for c in cals]
        s0 = [c.quality["view_agreement"]["std_pixel_noise"][n] for c in cals]
        z, z0 = abs(a - b) / np.hypot(*s), abs(a - b) / np.hypot(*s0)
        worst["reported"], worst["pixel noise"] = max(worst["reported"], z), max(worst["pixel noise"], z0)
        print(f"| {n} | {a:.1f} +/- {s[0]:.1f} | {b:.1f} +/- {s[1]:.1f} | {z:.1f} | {z0:.1f} |")
    corners = [np.concatenate([v.image_points for v in h.views]) for h in halves]
    lenses = [(global_vector(np.asarray(c.K, float), full_vector(c.model, c.distortion)), c.model,
               _covariance(c, "reported"), _covariance(c, "pixel noise")) for c in cals]
    diff = projection_difference(full, corners, lenses)
    if diff:
        print(f"aligned projection difference over the {100 * diff['region_fraction']:.0f}% both covered: median "
              f"{diff['median_px']:.2f} px; predicted {diff['predicted_median_px']:.2f} px (ratio {diff['ratio']:.2f}), "
              f"by pixel noise alone {diff['predicted_median_px_pixel_noise']:.2f} px (ratio "
              f"{diff['ratio_pixel_noise']:.2f}); worst intrinsic {worst['reported']:.1f} sigma "
              f"(pixel noise alone {worst['pixel noise']:.1f})")
    check = full.quality["repeatability"]
    agreement = full.quality["view_agreement"]
    times = agreement["times"]
    print(f"the full set ({full.model}): std from {agreement['reported']}"
          + (f", up to {max(times[w] for w in agreement['widened']):.1f} times pixel noise's" if agreement["widened"] else "")
          + f"; trusted {100 * full.quality['trusted']['fraction']:.0f}%; its own check: "
          + (check["note"] or f"ratio {check['ratio']:.2f} (by chance up to {check['projection']['chance_ratio']:.1f}), "
             f"worst {check['worst']['name']} {check['worst']['sigmas']:.1f} sigma, warning {check['warning']}"))


def monte_carlo(trials: int) -> None:
    """Section 2."""
    names = ["fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"]
    cases = [("clean", None, 0.0), ("bowed board 0.5 mm", "bowed board", 0.0005),
             ("bowed board 2 mm", "bowed board", 0.002), ("view bias 0.5 px", "view bias", 0.5),
             ("moved board 0.5 mm", "moved board", 0.0005)]
    assert {c[1] for c in cases[1:]} == set(CORRELATED_ERRORS)
    print(f"\n{trials} trials each, 20 views, model brown: spread over the trials / RMS of the std stated "
          "(1 is honest; over 1.25 is optimistic)")
    print("| errors | std | " + " | ".join(names) + " |")
    print("| --- | --- | " + " | ".join("---" for _ in names) + " |")
    for label, error, size in cases:
        run = correlated_monte_carlo(error, size, trials, names)
        noise, reported = run["pixel_noise"], run["reported"]
        spread = run["estimates"].std(axis=0, ddof=1)
        rms = lambda a: np.sqrt(np.mean(np.asarray(a) ** 2, axis=0))  # noqa: E731
        bias = np.sqrt(np.mean((run["estimates"] - run["truth"]) ** 2, axis=0))
        print(f"| {label} | today's (pixel noise) | " + " | ".join(f"{x:.2f}" for x in spread / rms(noise)) + " |")
        print("| | reported | " + " | ".join(f"{x:.2f}" for x in spread / rms(reported)) + " |")
        print("| | RMS error / reported | " + " | ".join(f"{x:.2f}" for x in bias / rms(reported)) + " |")
        if error is None:
            ratio = np.asarray(reported) / np.asarray(noise)
            print(f"clean: reported / today's, mean {ratio.mean():.3f}, median {np.median(ratio):.3f}, "
                  f"{100 * np.mean(ratio > 1.0001):.1f}% of the parameters widened")


def cost(repeat: int, baseline: str | None) -> None:
    """Section 3."""
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        obs, _, _ = random_scene(30, 9, 6, np.random.default_rng(30), noise_px=0.2, image_size=(640, 480))
        save_observations(obs, folder / "obs.json")
        runs = {"this tree": [ROOT, []], "this tree, --no-split-half": [ROOT, ["--no-split-half"]]}
        if baseline:
            base = folder / "baseline"
            base.mkdir()
            archive = subprocess.run(["git", "-C", str(ROOT), "archive", baseline, "zhang_calib"],
                                     capture_output=True, check=True).stdout
            subprocess.run(["tar", "-x", "-C", str(base)], input=archive, check=True)
            runs = {f"baseline {baseline}": [base, []], **runs}
        wall = {name: np.inf for name in runs}
        cpu = {name: np.inf for name in runs}
        for _ in range(repeat):
            for name, (tree, extra) in runs.items():
                before, start = resource.getrusage(resource.RUSAGE_CHILDREN), time.perf_counter()
                subprocess.run([sys.executable, "-c", "import sys; sys.path.insert(0, sys.argv[1]); "
                                "from zhang_calib.cli import main; sys.exit(main(sys.argv[2:]))", str(tree),
                                "calibrate", str(folder / "obs.json"), "-o", str(folder / "out.json"), *extra],
                               capture_output=True, check=True)
                after = resource.getrusage(resource.RUSAGE_CHILDREN)
                wall[name] = min(wall[name], time.perf_counter() - start)
                cpu[name] = min(cpu[name], after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime)
        parts(obs, "the same 30 views", repeat)
    parts(sample_observations(), "the sample photos (12 views, detection not timed)", repeat)
    first = next(iter(runs))
    print(f"\n`calibrate OBS.json` (30 views, 640 x 480, --model auto), whole process, best of {repeat} "
          "alternating runs; processor time (user + system) is what a busy machine disturbs least")
    print("| run | wall seconds | processor seconds | processor time against the first |")
    print("| --- | --- | --- | --- |")
    for name in runs:
        print(f"| {name} | {wall[name]:.2f} | {cpu[name]:.2f} | {100 * (cpu[name] / cpu[first] - 1):+.0f}% |")


def parts(obs: Observations, label: str, repeat: int) -> None:
    """Section 3, in one process: calibrate()'s processor time with and without the split-half check, and
    what the views' jackknife (every candidate model's) and the split-half check take inside it."""
    from zhang_calib.core.trust import repeatability, view_jackknife

    spent = {"jackknife": 0.0, "split half": 0.0}
    originals = {"jackknife": (view_jackknife, "jackknife"), "split half": (repeatability, "add_to")}

    def timed(key, function):
        def run(*args, **kwargs):
            start = time.process_time()
            try:
                return function(*args, **kwargs)
            finally:
                spent[key] += time.process_time() - start
        return run

    functions = {key: getattr(module, name) for key, (module, name) in originals.items()}
    for key, (module, name) in originals.items():
        setattr(module, name, timed(key, functions[key]))
    try:
        best = {}
        for _ in range(repeat):
            for split in (True, False):
                spent.update(jackknife=0.0, **{"split half": 0.0})
                start = time.process_time()
                calibrate(obs, CalibrationOptions(split_half=split))
                total = time.process_time() - start
                if total < best.get(split, (np.inf,))[0]:
                    best[split] = (total, spent["jackknife"], spent["split half"])
    finally:
        for key, (module, name) in originals.items():
            setattr(module, name, functions[key])
    (on, jack, split_time), (off, _, _) = best[True], best[False]
    print(f"\ncalibrate() in one process on {label}, --model auto, processor seconds, best of {repeat}: "
          f"{on:.3f} with the split-half check, {off:.3f} without; inside the first the views' jackknife "
          f"(every candidate's) took {jack:.3f} and the split-half check {split_time:.3f}")


def thresholds() -> None:
    """Section 4."""
    sample = sample_observations()
    shares = {t: calibrate(sample, CalibrationOptions(model="radial2", trust_px=t, split_half=False))
              .quality["trusted"]["fraction"] for t in (0.5, 1.0, 2.0)}
    synthetic = {t: [] for t in shares}
    for seed in (1, 2, 3):
        obs, _, _ = random_scene(15, 9, 6, np.random.default_rng(seed), noise_px=0.3)
        for t in synthetic:
            synthetic[t].append(calibrate(obs, CalibrationOptions(model="brown", trust_px=t, split_half=False))
                                .quality["trusted"]["fraction"])
    print("\n| threshold | sample photos, radial2 | synthetic 15 views, brown (3 seeds) |")
    print("| --- | --- | --- |")
    for t in shares:
        print(f"| {t:g} px | {100 * shares[t]:.1f}% | {100 * min(synthetic[t]):.0f}-{100 * max(synthetic[t]):.0f}% |")


SECTIONS = ("halves", "monte-carlo", "cost", "thresholds")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sets", nargs="*", default=[], metavar="OBS.json", help="more sets' observations")
    parser.add_argument("--only", choices=SECTIONS, action="append", help="run only these sections")
    parser.add_argument("--trials", type=int, default=100)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--baseline", metavar="REV", help="a git revision to time against, side by side")
    args = parser.parse_args()
    only = set(args.only or SECTIONS)
    if "halves" in only:
        halves_as_a_user("tests/data/opencv-left", sample_observations())
        for path in args.sets:
            halves_as_a_user(str(Path(path).parent) if Path(path).stem == "observations" else Path(path).stem,
                             load_observations(path))
    if "monte-carlo" in only:
        monte_carlo(args.trials)
    if "cost" in only:
        cost(args.repeat, args.baseline)
    if "thresholds" in only:
        thresholds()


if __name__ == "__main__":
    main()
