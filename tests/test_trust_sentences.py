"""Every sentence about a calibration says numbers, never nan or inf, and its words match its numbers.

The sweep: the summary, the warnings, the advice, the notes, the trust lines, the untrusted corners,
the report page and the `stmap` command's output of every calibration of tests/trust_cases.py
(pinhole, polynomial, auto, fisheye past 180 degrees, circular fisheye, division, a folding lens,
nothing trusted, an imported lens, an older file). The panel's lines are swept in
tests/blender/test_trust_panel.py.
"""
from __future__ import annotations

import re

import numpy as np
import pytest

from trust_cases import cases
from zhang_calib.cli import main
from zhang_calib.core.io import save_calibration
from zhang_calib.core.trust.advice import notes
from zhang_calib.core.trust.quality import trusted_mask, untrusted_corners_sentence
from zhang_calib.core.trust.trust_lines import trust_lines
from zhang_calib.exchange.report import write_report
from zhang_calib.exchange.summary import summary_text

NOT_A_NUMBER = re.compile(r"\b(nan|inf|infinity)\b", re.IGNORECASE)


@pytest.fixture(scope="module")
def calibrations():
    return cases()


def sentences(cal, folder) -> list[str]:
    out = [summary_text(cal), *cal.warnings, *notes(cal), *(text for _, text in trust_lines(cal))]
    out += list((cal.quality or {}).get("advice") or [])
    out.append(untrusted_corners_sentence(cal) or "")
    page = write_report(cal, folder / "report").read_text()
    out.append(re.sub(r"<[^>]+>", " ", page))
    return out


@pytest.mark.slow
def test_no_sentence_holds_nan_or_inf(calibrations, tmp_path, capsys):
    assert len(calibrations) == 10
    for name, cal in calibrations.items():
        folder = tmp_path / re.sub(r"\W+", "-", name)
        folder.mkdir()
        said = sentences(cal, folder)
        save_calibration(cal, folder / "cal.json")
        for direction in ("undistort", "redistort"):
            fov = ["--fov", "120"] if cal.model == "fisheye" else []
            code = main(["stmap", str(folder / "cal.json"), "--direction", direction, *fov, "-o",
                         str(folder / f"{direction}.exr")])
            captured = capsys.readouterr()
            said += [captured.out, captured.err]
            assert code == 0, (name, captured.err)
        for text in said:
            found = NOT_A_NUMBER.search(text)
            assert found is None, (name, text[max(0, found.start() - 200): found.end() + 100])


def test_the_trusted_line_says_where_the_trusted_pixels_end(calibrations):
    for name in ("auto", "brown, boards in the middle", "circular fisheye"):
        cal = calibrations[name]
        mask = trusted_mask(cal)
        v, u = np.nonzero(mask)
        farthest = np.hypot(u - cal.cx, v - cal.cy).max()
        line = dict(trust_lines(cal))["trusted"]
        share, radius = re.match(r"(\d+)% of the frame, out to (\d+) px from the principal point", line).groups()
        assert abs(int(radius) - farthest) <= 2, (name, line, farthest)
        assert abs(int(share) - 100 * mask.mean()) <= 1, (name, line)


def test_advice_holds_advice_and_a_difference_is_printed_with_its_sigma(calibrations):
    for cal in calibrations.values():
        for sentence in (cal.quality or {}).get("advice") or []:
            assert "fix-aspect" not in sentence and "agree within" not in sentence
    cal = calibrations["pinhole"]  # its fx and fy are equal in truth
    said = notes(cal)
    assert len(said) == 1
    difference, sigma = map(float, re.match(r"fx - fy = ([+-]\d+\.\d+) px \+/- (\d+\.\d+) px \(1 sigma\)", said[0]).groups())
    assert difference == pytest.approx(cal.fx - cal.fy, abs=0.006) and abs(difference) <= 2 * sigma + 0.01
    summary = summary_text(cal)
    assert "notes:\n  fx - fy" in summary
    assert "fx - fy" not in summary.split("what to shoot next:")[-1].split("notes:")[0]


def test_model_doubt_is_in_the_summary_and_the_report(calibrations, tmp_path):
    cal = calibrations["auto"]
    rivals = cal.quality["model_doubt"]["models"]
    summary = summary_text(cal)
    line = next(line for line in summary.splitlines() if line.startswith("  model doubt"))
    if rivals:
        assert all(r in line for r in rivals) and "frame corners" in line
    page = write_report(cal, tmp_path / "report").read_text()
    assert "<b>model doubt</b>" in page and "Where the lens is trusted" in page
    given = summary_text(calibrations["brown, boards in the middle"])
    assert "model doubt     not measured: the model was given" in given


def test_fields_of_view_come_from_the_trusted_region_and_say_when_they_are_extrapolated(calibrations):
    cal = calibrations["pinhole"]  # a lens that never folds, known only where the boards were
    fields = [text for label, text in trust_lines(cal) if label == "field of view"]
    assert fields[0].startswith("the trusted region sees") and "extrapolated" in fields[1]
    folded = [text for label, text in trust_lines(calibrations["folding radial2"]) if label == "field of view"]
    assert "unknown, the lens model folds back before the frame's edge" in folded[1]
    circle = [text for label, text in trust_lines(calibrations["circular fisheye"]) if label == "field of view"]
    assert circle[1].startswith("the image circle spans")
