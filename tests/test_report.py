"""The report page (exchange/report.py): its files, and what a real browser shows of it.

The browser is Debian's Chromium, headless (.ci/run installs it, so CI never skips this): it
screenshots the page, and every figure must be found in the screenshot at full size (normalised
cross-correlation above 0.9): a broken image, a wrong path or a figure that did not decode fails.
The screenshot goes to docs/img/report.png.
"""
from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import cv2
import pytest

from zhang_calib.cli import main
from zhang_calib.exchange.load import load_any

ROOT = Path(__file__).resolve().parents[1]
PHOTOS = ROOT / "tests" / "data" / "opencv-left"
FIGURES = ("coverage.png", "uncertainty.png", "rms.png", "residuals.png")


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    folder = tmp_path_factory.mktemp("report")
    result = folder / "cal.json"
    assert main(["calibrate", str(PHOTOS), "--pattern", "chessboard", "--cols", "9", "--rows", "6", "--square",
                 "25mm", "--no-cache", "-o", str(result)]) == 0
    assert main(["report", str(result), "-o", str(folder / "report")]) == 0
    return result, folder / "report"


def test_the_report_holds_every_figure_and_the_advice(report):
    result, folder = report
    page = (folder / "index.html").read_text()
    cal = load_any(result)
    for name in FIGURES:
        assert f"src='{name}'" in page and cv2.imread(str(folder / name)) is not None
    views = sorted(folder.glob("view-*.png"))
    assert len(views) == len(cal.views) == 12 and "photo not found" not in page
    for sentence in cal.quality["advice"]:
        assert sentence in page
    assert "radial2 (chosen)" in page and "held-out RMS" in page


def test_the_report_of_a_file_without_quality_figures_still_opens(tmp_path, report):
    result, _ = report
    cal_json = result.read_text().replace('"quality"', '"quality_of_another_version"')
    old = tmp_path / "old.json"
    old.write_text(cal_json)
    assert main(["report", str(old), "-o", str(tmp_path / "out")]) == 0
    page = (tmp_path / "out" / "index.html").read_text()
    assert "the lens is trusted on" not in page and "as asked (no model choice)" in page
    assert cv2.imread(str(tmp_path / "out" / "uncertainty.png")) is not None


def chromium() -> str:
    found = shutil.which("chromium") or shutil.which("chromium-browser")
    if not found:
        if os.environ.get("CI") == "true":
            pytest.fail("CI needs Debian's chromium for the report screenshot (.ci/run installs it)")
        pytest.skip("chromium is not installed (apt-get install chromium): the report screenshot was SKIPPED")
    return found


def test_a_browser_shows_every_figure(report, tmp_path):
    _, folder = report
    shot = tmp_path / "shot.png"
    # The flags of a headless Chromium on a closed network, with an empty profile of its own.
    command = [chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
               "--disable-background-networking", "--disable-component-update", "--disable-sync",
               f"--user-data-dir={tmp_path / 'profile'}", "--hide-scrollbars", "--force-device-scale-factor=1",
               "--window-size=1000,7200", f"--screenshot={shot}", (folder / "index.html").as_uri()]
    proc = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert shot.is_file(), proc.stderr[-2000:]
    page = cv2.imread(str(shot))
    for name in FIGURES:
        figure = cv2.imread(str(folder / name))
        score = cv2.matchTemplate(page, figure, cv2.TM_CCOEFF_NORMED).max()
        assert score > 0.9, (name, score)
    docs = ROOT / "docs" / "img"
    docs.mkdir(exist_ok=True)
    top = page[:3600]
    cv2.imwrite(str(docs / "report.png"), cv2.resize(top, (top.shape[1] // 2, top.shape[0] // 2), interpolation=cv2.INTER_AREA))
