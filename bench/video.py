"""A clip to a calibration: tracking and frame choice against full detection on every frame, side by side.

    .venv/bin/python bench/video.py [--seconds 60] [--size 1920x1080] [--clip DIR]
    .venv/bin/python bench/video.py --clip DIR --full-detection   # one full detection's cost, alone

1. **The clip.** A synthetic 1080p30 clip of a 9 x 6 chessboard along a smooth camera path with
   motion blur, noise and MPEG-4 compression (zhang_calib/detect/synthetic_clip.py), made here, at run
   time, and never committed. ``--clip DIR`` keeps it (and its truth) there and reuses it next time.
2. **Ours.** ``detect_clip`` (tracking, full detection on key frames and where tracking fails, frame
   choice) and ``calibrate`` on the chosen frames, timed from the file to the calibration.
3. **Every frame.** The same sequential decoding, ``detect_in_gray`` (detect/chessboard.py: the
   classic detector, then findChessboardCornersSB on a 1600 px copy, cornerSubPix at full resolution)
   on every frame, and ``calibrate`` on every frame that showed the board; timed the same way.
4. **Figures.** The time ratio (the goal is at most 1/8); each parameter of ours against the
   every-frame calibration in units of our standard deviation (the goal is within 1), against the
   same with a robust loss and outlier rejection, and against the calibration of every frame that
   frame choice did not find blurred; all against the truth; tracking against full detection on the frames both found; the chosen frames' corner
   projection std against evenly spaced frames at the same count; our peak memory.
5. **One full detection** (``--full-detection``): ``detect_in_gray`` on one frame a second, timed
   alone; the medians of its processor and wall time where it found the board and where it did not.
How calibration itself scales with many views is bench/quality.py --full's.

About 10 minutes on 2 cores for the 1-minute clip (generating it: 3-7 more the first time).
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.solve.calibrate import calibrate  # noqa: E402
from zhang_calib.core.lens.distortion import POLYNOMIAL_ORDER, full_vector  # noqa: E402
from zhang_calib.core.lens.projection import project  # noqa: E402
from zhang_calib.core.types import Observations, View  # noqa: E402
from zhang_calib.core.views import NOT_DETECTED  # noqa: E402
from zhang_calib.detect import detect_clip, detect_in_gray, open_clip  # noqa: E402
from zhang_calib.detect.errors import BoardNotFoundError  # noqa: E402
from zhang_calib.detect.frame_choice import BLURRED, CHOSEN, DUPLICATE, NOT_CHOSEN, evenly_spaced  # noqa: E402
from zhang_calib.detect.synthetic_clip import SPEC, write_clip, write_truth  # noqa: E402
from zhang_calib.detect.video import TRACKED  # noqa: E402
from zhang_calib.detect.view_information import (calibration_corner_std, frame_corners, rms,  # noqa: E402
                                                 undistort_normalised)

PARAMETERS = ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3")


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # kilobytes on Linux


def make_clip(folder: Path, seconds: float, size: tuple[int, int]) -> tuple[Path, dict]:
    clip, truth_file = folder / f"bench-{int(seconds)}s-{size[1]}p.mp4", folder / f"bench-{int(seconds)}s-{size[1]}p.truth.json"
    if clip.exists() and truth_file.exists():
        print(f"clip: {clip} (reused)")
        return clip, json.loads(truth_file.read_text())
    started = time.perf_counter()
    truth = write_clip(clip, seconds, size, cycles=1.5 * seconds / 60, supersample=1)
    write_truth(truth_file, truth)
    print(f"clip: {clip}, {len(truth['frames'])} frames, {clip.stat().st_size / 1e6:.1f} MB, made in "
          f"{time.perf_counter() - started:.0f} s")
    return clip, truth


def every_frame(clip_path: Path):
    """Full detection on every frame: (observations, {frame: points}, seconds to the detections)."""
    clip = open_clip(clip_path)
    started = time.perf_counter()
    views, points = [], {}
    for frame in clip.frames(clip.frame_numbers()):
        try:
            p, ids = detect_in_gray(frame.gray, SPEC, symmetry=False)
        except BoardNotFoundError:
            continue
        points[frame.number] = p
        views.append(View(f"{clip.info.name}#{frame.number:0{clip.info.digits}d}", p, ids))
    return Observations(clip.info.image_size, SPEC.board(), views), points, time.perf_counter() - started


def values(cal) -> dict[str, float]:
    return {"fx": cal.fx, "fy": cal.fy, "cx": cal.cx, "cy": cal.cy, **cal.distortion}


def truth_values(truth: dict) -> dict[str, float]:
    K = np.array(truth["K"])
    return {"fx": K[0, 0], "fy": K[1, 1], "cx": K[0, 2], "cy": K[1, 2], **truth["distortion"]}


def corner_error_px(cal, truth: dict) -> float:
    """RMS over the frame's four corners of how far the calibration sends the true corner rays, pixels."""
    K = np.array(truth["K"])
    full = np.array([truth["distortion"][n] for n in POLYNOMIAL_ORDER])
    corners = frame_corners(cal.image_size)
    y = (corners[:, 1] - K[1, 2]) / K[1, 1]
    x = (corners[:, 0] - K[0, 2]) / K[0, 0]
    rays = undistort_normalised(np.column_stack([x, y]), full)
    uv = project(cal.K, full_vector(cal.model, cal.distortion), np.zeros(3), np.array([0.0, 0.0, 1.0]), rays)
    return rms(np.linalg.norm(uv - corners, axis=1))


def compare(ours, references: dict, truth) -> None:
    """Each parameter of ours against each reference calibration, in units of our std.

    The calibrations choose their own models (`--model auto`), so a parameter one of them lacks (no p1
    or p2 in radial3, no k3 in radial2) or holds fixed (no std) is shown as "-" there and left out of
    the largest difference; the truth's model is brown."""
    exact = truth_values(truth)
    mine = values(ours)
    labels = list(references)
    others = {label: values(references[label]) for label in labels}
    names = [n for n in PARAMETERS if n in mine or any(n in o for o in others.values())]
    print(f"\nmodels: ours {ours.model}, " + ", ".join(f"{label} {references[label].model}" for label in labels))
    print("\n| parameter | truth | ours (chosen frames) | std (ours) | "
          + " | ".join(f"{label} | ours - it, in std" for label in labels) + " | ours - truth, in std |")
    print("|---" * (5 + 2 * len(labels)) + "|")

    def in_std(a, b, name):
        std = ours.std.get(name)
        return "-" if a is None or b is None or not std else f"{(a - b) / std:+.2f}"

    def shown(value, digits="6g"):
        return "-" if value is None else f"{value:.{digits}}"

    for name in names:
        cells = [shown(exact.get(name)), shown(mine.get(name)), shown(ours.std.get(name), "3g")]
        for label in labels:
            other = others[label].get(name)
            cells += [shown(other), in_std(mine.get(name), other, name)]
        cells.append(in_std(mine.get(name), exact.get(name), name))
        print(f"| {name} | " + " | ".join(cells) + " |")
    for label in labels:
        common = [n for n in names if n in mine and n in others[label] and ours.std.get(n)]
        worst = max(abs(mine[n] - others[label][n]) / ours.std[n] for n in common)
        print(f"largest difference from {label}: {worst:.2f} sigma over {', '.join(common)} (goal: within 1)")
    print("corner error against the truth, RMS of the 4 corners: "
          + ", ".join(f"{label} {corner_error_px(c, truth):.3f} px" for label, c in
                      [("ours", ours)] + list(references.items())))


def choice_against_even(report, truth) -> None:
    placed = report.observations
    count = len(placed.views)
    # every set at the scan's corners (observations_of), as frame choice compared them; and the chosen
    # set as calibrated, its corners placed by the symmetry fit
    chosen = report.observations_of([v.name for v in placed.views])
    rows = [("chosen", calibrate(chosen), chosen), ("chosen, corners placed by the symmetry fit", calibrate(placed), placed)]
    pools = {"evenly spaced, frames with the board": [p.view_name for p in report.photos if p.status != NOT_DETECTED],
             "evenly spaced, sharp frames": [p.view_name for p in report.photos
                                             if p.status in (CHOSEN, DUPLICATE, NOT_CHOSEN)]}
    for label, pool in pools.items():
        obs = report.observations_of([pool[i] for i in evenly_spaced(count, len(pool))])
        rows.append((label, calibrate(obs), obs))
    print(f"\n| {count} frames | corner projection std (px) | corner error vs truth (px) | RMS (px) |")
    print("|---|---|---|---|")
    for label, c, obs in rows:
        print(f"| {label} | {rms(calibration_corner_std(c, obs)):.3f} | {corner_error_px(c, truth):.3f} | "
              f"{c.rms_px:.3f} |")


def tracking_against_detection(report, points: dict) -> None:
    status = {p.view_name: p.status for p in report.photos}
    groups = {"sharp (may be chosen)": [], "blurred": []}
    for r in report.frames:
        if r.how == TRACKED and r.number in points and np.array_equal(r.ids, np.arange(SPEC.point_count)):
            worst = float(np.abs(r.points - points[r.number]).max())
            groups["blurred" if status[r.name] == BLURRED else "sharp (may be chosen)"].append(worst)
    print("\n| tracked frames also found by full detection | frames | median max (px) | 99th percentile | max |")
    print("|---|---|---|---|---|")
    for label, d in groups.items():
        if d:
            print(f"| {label} | {len(d)} | {np.median(d):.4f} | {np.percentile(d, 99):.3f} | {max(d):.3f} |")


def full_detection_cost(clip: Path) -> None:
    """Median processor and wall time of one full detection, one frame a second (module docstring, 5)."""
    import cv2

    capture = cv2.VideoCapture(str(clip), cv2.CAP_FFMPEG)
    fps = max(1, round(capture.get(cv2.CAP_PROP_FPS)))
    found, missed, number = [], [], 0
    while True:
        ok, image = capture.read()
        if not ok:
            break
        number += 1
        if number % fps:
            continue
        gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        cpu, wall = time.process_time(), time.perf_counter()
        try:
            detect_in_gray(gray, SPEC, symmetry=False)
            found.append((time.process_time() - cpu, time.perf_counter() - wall))
        except BoardNotFoundError:
            missed.append((time.process_time() - cpu, time.perf_counter() - wall))
    capture.release()
    for label, times in (("found the board", found), ("did not", missed)):
        if times:
            cpu_s, wall_s = np.median(np.array(times), axis=0)
            print(f"full detection, {label}: {len(times)} frames, median {cpu_s:.3f} s processor, {wall_s:.3f} s wall")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--size", default="1920x1080")
    parser.add_argument("--clip", type=Path, help="make (or reuse) the clip in this folder")
    parser.add_argument("--full-detection", action="store_true", help="time one full detection alone (module docstring, 5)")
    args = parser.parse_args()
    size = tuple(int(v) for v in args.size.lower().split("x"))
    with tempfile.TemporaryDirectory() as temporary:
        folder = args.clip or Path(temporary)
        folder.mkdir(parents=True, exist_ok=True)
        clip, truth = make_clip(folder, args.seconds, size)
        if args.full_detection:
            full_detection_cost(clip)
            return
        print(f"cores: {os.cpu_count()}, load average before: {os.getloadavg()[0]:.2f}")

        started, cpu = time.perf_counter(), os.times()
        report = detect_clip(clip, SPEC)
        ours = calibrate(report.observations)
        ours_s = time.perf_counter() - started
        cores_used = (sum(os.times()[:2]) - sum(cpu[:2])) / ours_s
        memory = peak_rss_mb()
        s = report.stats
        print(f"\nours: {ours_s:.1f} s from the file to the calibration ({s.seconds:.1f} s reading, tracking and "
              f"detecting {s.frames} frames: {s.tracked} tracked, {s.searches} full detections of which "
              f"{s.found_by_search} found the board, {s.quick_looks} quick looks); {cores_used:.2f} cores busy on "
              f"average; peak memory {memory:.0f} MB")
        print(report.summary())

        started, cpu = time.perf_counter(), os.times()
        all_obs, points, detect_s = every_frame(clip)
        all_cal = calibrate(all_obs)
        every_s = time.perf_counter() - started
        every_cpu = sum(os.times()[:2]) - sum(cpu[:2])
        print(f"every frame: {every_s:.1f} s ({detect_s:.1f} s detecting {len(points)} boards in "
              f"{s.frames} frames, {every_s - detect_s:.1f} s calibrating them); {every_cpu / every_s:.2f} cores "
              "busy on average")
        print(f"load average after: {os.getloadavg()[0]:.2f}")
        print(f"\n**time ratio: ours / every frame = {ours_s / every_s:.3f} = 1/{every_s / ours_s:.1f}** (goal: 1/8 or "
              f"less); in processor time {cores_used * ours_s:.0f} s / {every_cpu:.0f} s = "
              f"1/{every_cpu / (cores_used * ours_s):.1f}")

        status = {p.view_name: p.status for p in report.photos}
        sharp_views = [v for v in all_obs.views if status[v.name] in (CHOSEN, DUPLICATE, NOT_CHOSEN)]
        sharp_cal = calibrate(Observations(all_obs.image_size, all_obs.board, sharp_views))
        print(f"every sharp frame: {len(sharp_views)} of the {len(all_obs.views)} boards full detection found, "
              "those frame choice did not find blurred")
        robust_cal = calibrate(all_obs, CalibrationOptions(robust="huber", outlier_sigma=4.0))
        compare(ours, {"every frame": all_cal, "every frame, --robust": robust_cal, "every sharp frame": sharp_cal},
                truth)
        choice_against_even(report, truth)
        tracking_against_detection(report, points)


if __name__ == "__main__":
    main()
