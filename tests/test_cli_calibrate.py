"""`python -m zhang_calib calibrate` on an observations file and on the sample photos."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from zhang_calib.cli import main
from zhang_calib.core.io import load_calibration, save_observations
from zhang_calib.core.synthetic import random_scene

ROOT = Path(__file__).resolve().parents[1]


def test_help_works_as_a_module():
    out = subprocess.run([sys.executable, "-m", "zhang_calib", "--help"], cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0 and "calibrate" in out.stdout


@pytest.mark.parametrize("given, used", [(None, "1"), ("3", "3")])
def test_the_command_runs_openblas_on_one_thread_unless_told(given, used):
    """Set before numpy loads (docs/accuracy.md, "Speed of the whole process"); a user's own setting wins."""
    import os

    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    if given is not None:
        env["OPENBLAS_NUM_THREADS"] = given
    probe = "import zhang_calib.cli, os, sys; print(os.environ['OPENBLAS_NUM_THREADS'], 'numpy' in sys.modules)"
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, env=env, check=True)
    assert done.stdout.split() == [used, "False"], done.stdout + done.stderr


def test_a_calibration_leaves_the_cycle_collector_as_it_found_it(tmp_path, capsys):
    """The command pauses Python's cycle collector while it solves and writes (cli/calibrate.py, through
    cli/__init__.py: cycle_collector_paused), and only a process of its own freezes the imports
    (cli/__init__.py: own_process): called in-process, as here, the collector is on again after, and the
    result is the one a separate `python -m zhang_calib` writes."""
    import gc

    obs, _, _ = random_scene(8, 9, 6, np.random.default_rng(3))
    save_observations(obs, tmp_path / "obs.json")
    frozen = gc.get_freeze_count()
    for state in (True, False):
        (gc.enable if state else gc.disable)()
        try:
            assert main(["calibrate", str(tmp_path / "obs.json"), "--model", "radial2", "-o", str(tmp_path / "in.json"),
                         "--force"]) == 0
            assert gc.isenabled() is state and gc.get_freeze_count() == frozen
        finally:
            gc.enable()
    capsys.readouterr()
    subprocess.run([sys.executable, "-m", "zhang_calib", "calibrate", str(tmp_path / "obs.json"), "--model", "radial2",
                    "-o", str(tmp_path / "own.json")], cwd=ROOT, check=True, capture_output=True)
    assert (tmp_path / "in.json").read_text() == (tmp_path / "own.json").read_text()


def test_calibrate_observations_file(tmp_path, capsys):
    obs, K, _ = random_scene(6, 9, 6, np.random.default_rng(8))
    save_observations(obs, tmp_path / "obs.json")
    assert main(["calibrate", str(tmp_path / "obs.json"), "--model", "radial3", "--fix-aspect", "-o", str(tmp_path / "r.json")]) == 0
    printed = capsys.readouterr().out
    cal = load_calibration(tmp_path / "r.json")
    assert cal.model == "radial3" and cal.fx == cal.fy
    assert f"fx              {cal.fx:.4f} px +/- {cal.std['fx']:.3g}" in printed
    assert "closed form -> refined" in printed


def test_calibrate_says_when_it_started_from_the_equidistant_lens(tmp_path, capsys):
    # A division k1 of 0.5 at fx = 420 px bends the boards beyond Zhang's closed form (test_fisheye_calibrate.py).
    from zhang_calib.core.lens.distortion import full_vector

    K = np.array([[420.0, 0.0, 647.3], [0.0, 421.0, 475.9], [0.0, 0.0, 1.0]])
    obs, _, _ = random_scene(20, 9, 6, np.random.default_rng(70), noise_px=0.3, K=K, spread=0.3,
                             full=full_vector("division1", {"k1": 0.5}), model="division1")
    save_observations(obs, tmp_path / "obs.json")
    assert main(["calibrate", str(tmp_path / "obs.json"), "--model", "division1", "-o", str(tmp_path / "r.json")]) == 0
    printed = capsys.readouterr().out
    assert ("equidistant lens (the boards are too bent for Zhang's closed form: a strong distortion) -> refined"
            in printed)


def test_calibrate_photos_in_one_go(tmp_path, capsys):
    photos = ROOT / "tests" / "data" / "opencv-left"
    args = ["calibrate", str(photos), "--pattern", "chessboard", "--cols", "9", "--rows", "6", "--square", "25mm",
            "--robust", "-o", str(tmp_path / "r.json"), "--observations-out", str(tmp_path / "obs.json"),
            "--cache-dir", str(tmp_path / "cache")]
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert "left01.jpg  detected  " in printed
    # A rerun detects nothing again: every photo comes from the cache.
    assert main(args) == 0
    assert capsys.readouterr().out.count("detected (cached)") == 12
    cal = load_calibration(tmp_path / "r.json")
    assert len(cal.views) == 12 and cal.views[0].name == "left01.jpg"
    assert cal.rms_px < 0.3 and 520 < cal.fx < 545
    assert json.loads((tmp_path / "obs.json").read_text())["format"] == "zhang_calib.observations/1"


def test_bad_fix_option(tmp_path, capsys):
    obs, _, _ = random_scene(3, 9, 6, np.random.default_rng(8))
    save_observations(obs, tmp_path / "obs.json")
    assert main(["calibrate", str(tmp_path / "obs.json"), "--fix", "k3", "-o", str(tmp_path / "r.json")]) == 2
    assert "fix parameters as NAME=VALUE, e.g. k3=0; got 'k3'" in capsys.readouterr().err


def test_parse_fixed_reads_the_cli_and_panel_forms():
    from zhang_calib.core.options import parse_fixed
    from zhang_calib.core.errors import InputError

    assert parse_fixed(["k3=0", "p1=0.5"]) == parse_fixed("k3=0, p1=0.5") == {"k3": 0.0, "p1": 0.5}
    assert parse_fixed("") == {}
    with pytest.raises(InputError, match="got 'k3=zero'"):
        parse_fixed("k3=zero")


def test_debug_dir_shows_detections_and_residuals(tmp_path, capsys):
    photos = ROOT / "tests" / "data" / "opencv-left"
    debug = tmp_path / "debug"
    assert main(["calibrate", str(photos / "left01.jpg"), str(photos / "left02.jpg"), str(photos / "left03.jpg"),
                 "--pattern", "chessboard", "--cols", "9", "--rows", "6", "--square", "25mm", "--no-cache",
                 "--model", "radial2", "-o", str(tmp_path / "r.json"), "--debug-dir", str(debug)]) == 0
    import cv2

    names = sorted(p.name for p in debug.iterdir())
    assert names == sorted([f"left0{i}.jpg.debug.jpg" for i in (1, 2, 3)] + [f"left0{i}.jpg.residuals.jpg" for i in (1, 2, 3)])
    picture = cv2.imread(str(debug / "left01.jpg.residuals.jpg"))
    assert picture.shape[1] == 640 and picture.std() > 20  # the photo under the arrows, not a blank page


def test_warnings_are_printed_once_on_stderr(tmp_path, capsys):
    obs, _, _ = random_scene(1, 9, 6, np.random.default_rng(8))
    save_observations(obs, tmp_path / "obs.json")
    assert main(["calibrate", str(tmp_path / "obs.json"), "--model", "none", "-o", str(tmp_path / "r.json")]) == 0
    captured = capsys.readouterr()
    warning = "warning: one view cannot fix the principal point: it was held at the image centre; add photos"
    assert warning not in captured.out and captured.err.count(warning) == 1
    # The written summary (export --format text) keeps them.
    assert main(["export", str(tmp_path / "r.json"), "--format", "text", "-o", str(tmp_path / "s.txt")]) == 0
    assert warning in (tmp_path / "s.txt").read_text()
