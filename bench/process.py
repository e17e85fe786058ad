"""The whole `python -m zhang_calib calibrate` process against cv2.calibrateCamera, timed in one run.

    .venv/bin/python bench/process.py            # 150 x 140 against OpenCV, 400 x 192 ours only (about a minute)
    .venv/bin/python bench/process.py --full     # also OpenCV at 400 x 192 (about 3 minutes more)

Users time the command, not the solver: start-up, reading the observations, the solve with its quality
figures, writing the result and the summary all count. For each size the observations are written by
`detect`'s own writer (core/io.py), then:
- ours: `python -m zhang_calib calibrate OBS.json --model brown -o RESULT.json`, a fresh process each
  time, best of --repeat wall times (and that run's processor time, user + system);
- OpenCV: `cv2.calibrateCamera(flags=0)` on the same points in this process, the call alone, one run
  (it takes seconds to minutes, so one run is plenty), which the ratios divide by: of wall times (what
  users see, on a quiet machine) and of processor times (steadier on a busy one).
The result file is then read back (core/io.py) and checked to be complete: every view with its
residuals and inlier flags.

Python's compiled bytecode is cached, as after any first run: each process may write it (into the
temporary folder, PYTHONPYCACHEPREFIX), and one untimed run goes first. An environment that forbids
writing it (PYTHONDONTWRITEBYTECODE) would have every run compile the package's modules again, which
is no cost of ours users pay; --no-bytecode-cache measures that way.

Start-up, the same way (best of --repeat, fresh processes): `--help`, a command's `--help`, and a
refusal of a bad argument, beside `python -c pass`, the interpreter alone.
The views are `zhang_calib.core.synthetic.random_scene` (seeded, 5 Brown coefficients, 0.2 px noise,
1280 x 960), as in bench/solver.py.
"""
from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
sys.path.insert(0, ROOT)

import cv2  # noqa: E402

from zhang_calib.core.io import load_calibration, save_observations  # noqa: E402
from zhang_calib.core.synthetic import random_scene  # noqa: E402

#: (views, (columns, rows) of corners), whether OpenCV runs without --full.
SIZES = [(150, (14, 10), True), (400, (16, 12), False)]
ENV = dict(os.environ, PYTHONPATH=ROOT)


def timed_process(argv: list[str], repeat: int, expect: int = 0) -> tuple[float, float]:
    """(best wall time, that run's processor time) of a fresh process running `argv`, after one untimed run."""
    best = (np.inf, np.inf)
    subprocess.run(argv, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    for _ in range(repeat):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        done = subprocess.run(argv, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        wall = time.perf_counter() - start
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if done.returncode != expect:
            raise SystemExit(f"{' '.join(argv)} exited {done.returncode}: {done.stderr[-2000:]}")
        cpu = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
        best = min(best, (wall, cpu))
    return best


def run_opencv(obs) -> tuple[float, float]:
    """(wall time, processor time) of cv2.calibrateCamera on the views' points."""
    board = np.column_stack([obs.board.object_points, np.zeros(len(obs.board.object_points))]).astype(np.float32)
    object_points = [board[v.point_ids] for v in obs.views]
    image_points = [v.image_points.astype(np.float32).reshape(-1, 1, 2) for v in obs.views]
    start, start_cpu = time.perf_counter(), time.process_time()
    cv2.calibrateCamera(object_points, image_points, obs.image_size, None, None, flags=0)
    return time.perf_counter() - start, time.process_time() - start_cpu


def check_complete(path: str, obs) -> None:
    cal = load_calibration(path)
    assert len(cal.views) == len(obs.views), "a view is missing from the result"
    for view, seen in zip(cal.views, obs.views):
        assert len(view.residuals) == len(seen.point_ids) == len(view.inlier), f"{view.name}: residuals incomplete"
        assert np.any(view.residuals != 0.0), f"{view.name}: residuals not written"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--full", action="store_true", help="also run OpenCV at 400 x 192 (about 3 minutes)")
    parser.add_argument("--repeat", type=int, default=3, help="runs of each of our processes (best is kept)")
    parser.add_argument("--no-bytecode-cache", action="store_true",
                        help="leave PYTHONDONTWRITEBYTECODE as it is (if set, every run compiles the modules)")
    args = parser.parse_args()
    python = sys.executable
    cached = args.no_bytecode_cache is False or "PYTHONDONTWRITEBYTECODE" not in os.environ
    print(f"numpy {np.__version__}, OpenCV {cv2.__version__}, {os.cpu_count()} cores, load average "
          f"{os.getloadavg()[0]:.1f}, bytecode {'cached' if cached else 'compiled in every run'}")
    print("| views x corners | ours, whole process (s) | its processor time (s) | OpenCV calibrateCamera (s) | its "
          "processor time (s) | ours / OpenCV, wall | ours / OpenCV, processor |")
    print("|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as folder:
        if not args.no_bytecode_cache:
            ENV.pop("PYTHONDONTWRITEBYTECODE", None)
            ENV["PYTHONPYCACHEPREFIX"] = os.path.join(folder, "bytecode")
        for n_views, (cols, rows), with_opencv in SIZES:
            obs, _, _ = random_scene(n_views, cols, rows, np.random.default_rng(n_views))
            source, result = os.path.join(folder, f"obs{n_views}.json"), os.path.join(folder, f"cal{n_views}.json")
            save_observations(obs, source)
            wall, cpu = timed_process([python, "-m", "zhang_calib", "calibrate", source, "--model", "brown", "-o", result],
                                      args.repeat)
            check_complete(result, obs)
            if with_opencv or args.full:
                theirs, theirs_cpu = run_opencv(obs)
                print(f"| {n_views} x {cols * rows} | {wall:.3f} | {cpu:.3f} | {theirs:.3f} | {theirs_cpu:.3f} | "
                      f"{wall / theirs:.3f} | {cpu / theirs_cpu:.3f} |")
            else:
                print(f"| {n_views} x {cols * rows} | {wall:.3f} | {cpu:.3f} | not run (--full) | | | |")
            sys.stdout.flush()

        print()
        print("| start-up | wall (s) | processor time (s) |")
        print("|---|---|---|")
        obs_file, photo = os.path.join(folder, "obs150.json"), os.path.join(ROOT, "tests", "data", "opencv-left", "left01.jpg")
        out = os.path.join(folder, "refused.json")
        for label, argv, expect in (
            ("`python -c pass` (the interpreter alone)", [python, "-c", "pass"], 0),
            ("`--help`", [python, "-m", "zhang_calib", "--help"], 0),
            ("`calibrate --help`", [python, "-m", "zhang_calib", "calibrate", "--help"], 0),
            ("a refusal: `calibrate OBS.json --model fisheye9 -o R.json`",
             [python, "-m", "zhang_calib", "calibrate", obs_file, "--model", "fisheye9", "-o", out], 2),
            ("a refusal: `detect PHOTO --square 25 ...` (no unit)",
             [python, "-m", "zhang_calib", "detect", photo, "--pattern", "chessboard", "--cols", "9", "--rows", "6",
              "--square", "25", "-o", out], 2),
        ):
            wall, cpu = timed_process(argv, max(args.repeat, 5), expect)
            print(f"| {label} | {wall:.3f} | {cpu:.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
