"""The sample figures the docs quote are the program's: recomputed here, they must match the text.

Covered: the sample photos' summary in docs/batch.md (every line of its sample output that is not
elided), the overscans of docs/stmaps.md, and the trusted shares of docs/theory.md. A change in the
program that moves one of them fails here until the page is brought up to date.
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from zhang_calib.cli import main
from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.solve.calibrate import calibrate
from zhang_calib.core.tools.overscan import overscan_camera
from zhang_calib.core.patterns import BoardSpec
from zhang_calib.exchange.opencv_files import calibration_from_intrinsics

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
PHOTOS = ROOT / "tests" / "data" / "opencv-left"


@pytest.fixture(scope="module")
def sample_observations():
    from zhang_calib.detect import detect_photos

    return detect_photos([PHOTOS], BoardSpec("chessboard", 9, 6, "25mm"), workers=1).observations


def test_the_batch_page_shows_what_calibrate_prints(tmp_path, capsys):
    assert main(["calibrate", str(PHOTOS), "--pattern", "chessboard", "--cols", "9", "--rows", "6", "--square",
                 "25mm", "--no-cache", "-o", str(tmp_path / "calibration.json")]) == 0
    printed = capsys.readouterr().out.splitlines()
    page = (DOCS / "batch.md").read_text()
    block = page.split("--pattern chessboard --cols 9 --rows 6 --square 25mm -o calibration.json\n```\n\n```\n")[1]
    block = block.split("```")[0]
    quoted = [line for line in block.splitlines() if line.strip() and line.strip() != "..."
              and not line.startswith("wrote ")]
    assert len(quoted) > 15
    for line in quoted:
        assert line in printed, line


def test_the_overscans_on_the_st_map_page(sample_observations):
    page = " ".join((DOCS / "stmaps.md").read_text().split())  # line breaks do not matter
    auto = overscan_camera(calibrate(sample_observations), "auto")
    brown = overscan_camera(calibrate(sample_observations, CalibrationOptions(model="brown")), "auto")
    K = np.array([[532.8, 0.0, 342.5], [0.0, 532.9, 233.9], [0.0, 0.0, 1.0]])
    test_camera = calibration_from_intrinsics(
        K, (640, 480), "brown", {"k1": -0.2811, "k2": 0.0732, "p1": 0.00113, "p2": -0.000185, "k3": 0.0152})
    made = overscan_camera(test_camera, "auto")
    # OpenCV's calibrateCamera of the sample photos (docs/accuracy.md's table, tests/blender/conftest.py).
    opencv = overscan_camera(calibration_from_intrinsics(
        np.array([[532.784, 0.0, 342.363], [0.0, 532.907, 234.479], [0.0, 0.0, 1.0]]), (640, 480), "brown",
        {"k1": -0.283056, "k2": 0.0390089, "p1": 0.00126992, "p2": -0.000163319, "k3": 0.138631}), "auto")
    cameras = (auto, brown, opencv, made)
    for oc in cameras:
        sentence = f"{oc.factor:.4f} (render at {oc.size[0]} x {oc.size[1]}"
        assert sentence in page, sentence
    # Every overscan the page quotes for a 640 x 480 plate is one of these.
    quoted = set(re.findall(r"render at (\d+) x (\d+)", page))
    assert quoted <= {tuple(map(str, oc.size)) for oc in cameras}, quoted


def test_the_trusted_shares_on_the_theory_page(sample_observations):
    from zhang_calib.core.solve import stages
    from zhang_calib.core.trust import quality

    problem = stages.prepare(sample_observations, CalibrationOptions(model="radial2"))
    start = stages.seed(problem)
    fit = stages.refine(problem, start)
    stats = stages.measure_uncertainty(problem, fit)
    cal = stages.pack(problem, fit, stats, start)
    page = (DOCS / "theory.md").read_text()
    for threshold in (0.5, 1.0, 2.0):
        share = quality.assess(cal, stats.covariance, threshold)["trusted"]["fraction"]
        assert f"| {threshold:g} px | {100 * share:.1f}% |" in page, (threshold, share)


def test_the_reliability_page_counts_the_battery():
    import test_bad_inputs

    cases = test_bad_inputs.CASES
    counts = {kind: sum(c.name.startswith(kind) for c in cases) for kind in ("obs-", "cal-")}
    page = (DOCS / "reliability.md").read_text()
    expected = (f"| {len(cases)} ({counts['obs-']} observations files, {counts['cal-']} calibration files through "
                f"`stmap` and `export`, {len(cases) - counts['obs-'] - counts['cal-']} options, paths and photos) |")
    assert expected in page, expected
    assert f"a battery of {len(cases)} bad inputs" in " ".join((ROOT / "README.md").read_text().split())
