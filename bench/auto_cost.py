"""What `--model auto` costs against `--model brown`, on this code and (side by side) on another checkout.

    .venv/bin/python bench/auto_cost.py [--repeat 3] [--against DIR]

Sets: OpenCV's 12 sample photos (tests/data/opencv-left, detected once, by this code, in the parent
process, so both checkouts calibrate the same corners with their precisions), and two synthetic sets
of 15 views of a 13 x 9 board, 1920 x 1080, 0.1 px noise: one flat, one bowed by 0.5 mm and -0.3 mm
(tests/test_board_warp.py's scene). For each: the best of --repeat wall times of `brown` and of `auto`,
their ratio, the model auto chose and whether its `brown+warp` candidate was fitted.

--against DIR runs the same measurement on the code in DIR (a checkout or `git archive` of another
commit, e.g. the one before a change), in a fresh process, interleaved with this code's, so that both
see the same load. Timings on a busy machine are provisional; the ratios are what to compare.
"""
from __future__ import annotations

import argparse
import json
import os
import pickle
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def measure(sets_file: str, repeat: int) -> dict:
    """The worker: {set: {"brown": s, "auto": s, "chosen": model, "warp_tried": bool}} with the code on sys.path."""
    from zhang_calib.core.options import CalibrationOptions
    from zhang_calib.core.solve.calibrate import calibrate

    with open(sets_file, "rb") as f:
        sets = pickle.load(f)
    out = {}
    for name, obs in sets.items():
        times = {"brown": float("inf"), "auto": float("inf")}
        for _ in range(repeat):
            for model in ("brown", "auto"):
                start = time.perf_counter()
                cal = calibrate(obs, CalibrationOptions(model=model))
                times[model] = min(times[model], time.perf_counter() - start)
                if model == "auto":
                    table = cal.quality["model_selection"]
                    chosen = next(r["model"] for r in table if r["chosen"])
                    tried = any(r["model"] == "brown+warp" and r.get("cv_rms_px") is not None for r in table)
        out[name] = {**times, "chosen": chosen, "warp_tried": tried}
    return out


def make_sets(path: str) -> None:
    sys.path.insert(0, str(ROOT))
    sys.path.insert(0, str(ROOT / "tests"))
    from test_board_warp import bowed_scene

    from zhang_calib.core.patterns import BoardSpec
    from zhang_calib.detect import detect_photos

    photos = detect_photos([ROOT / "tests" / "data" / "opencv-left"], BoardSpec("chessboard", 9, 6, "25mm"),
                           workers=1).observations
    sets = {"sample photos (12)": photos, "synthetic flat (15)": bowed_scene((0.0, 0.0), seed=3),
            "synthetic bowed 0.5 mm (15)": bowed_scene((0.5, -0.3), seed=3)}
    with open(path, "wb") as f:
        pickle.dump(sets, f)


def run(code: Path, sets_file: str, repeat: int) -> dict:
    env = {**os.environ, "PYTHONPATH": str(code)}
    done = subprocess.run([sys.executable, __file__, "--worker", sets_file, "--repeat", str(repeat)], env=env,
                          cwd=tempfile.gettempdir(), capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--against", type=Path, help="another checkout's root, measured side by side")
    parser.add_argument("--worker", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        print(json.dumps(measure(args.worker, args.repeat)))
        return
    with tempfile.TemporaryDirectory() as tmp:
        sets_file = os.path.join(tmp, "sets.pickle")
        make_sets(sets_file)
        codes = {"this code": ROOT, **({f"{args.against}": args.against.resolve()} if args.against else {})}
        results: dict[str, dict] = {}
        for _ in range(args.repeat):  # one round of each code in turn, so both see the same load
            for label, code in codes.items():
                new = run(code, sets_file, 1)
                old = results.setdefault(label, new)
                for name, r in new.items():
                    for model in ("brown", "auto"):
                        old[name][model] = min(old[name][model], r[model])
    print(f"best of {args.repeat}, seconds; {os.cpu_count()} cores (shared: provisional)")
    print("| set | code | brown s | auto s | auto / brown | auto chose | brown+warp fitted |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for name in next(iter(results.values())):
        for label, result in results.items():
            r = result[name]
            print(f"| {name} | {label} | {r['brown']:.2f} | {r['auto']:.2f} | {r['auto'] / r['brown']:.1f}x | "
                  f"{r['chosen']} | {'yes' if r['warp_tried'] else 'no'} |")


if __name__ == "__main__":
    main()
