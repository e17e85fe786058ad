"""Ctrl-C, SIGTERM and SIGKILL in the middle of long work, in real subprocesses.

The long write: an undistort ST map of a 2000 x 1500 calibration at overscan 2.2 (4400 x 3300, about
15 megapixels, some 230 MB of float32 before compression; a lens without distortion, so the map itself
is computed quickly). The EXR is written 16 rows at a time (exchange/exr.py) and a signal stops it
between two chunks: the process ends within a second of Ctrl-C, with both cores busy. Whenever the signal lands, the target is
either the old file, intact, or absent, never half-written: after Ctrl-C and SIGTERM no partial file
remains and the exit is one line; after SIGKILL a partial file may remain, and the next write into
that folder removes it.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from zhang_calib.core.files import PARTIAL_MARK

ROOT = Path(__file__).resolve().parents[1]
PHOTOS = ROOT / "tests" / "data" / "opencv-left"


def big_calibration(folder: Path) -> Path:
    """A calibration of a 2000 x 1500 camera (no views: an imported one), written as our JSON."""
    from zhang_calib.core.io import save_calibration
    from zhang_calib.exchange.opencv_files import calibration_from_intrinsics

    K = np.array([[1650.0, 0.0, 1005.0], [0.0, 1651.0, 745.0], [0.0, 0.0, 1.0]])
    # No distortion: the map is quick to compute, so the time goes into the write being interrupted.
    cal = calibration_from_intrinsics(K, (2000, 1500), "none", {})
    path = folder / "big.json"
    save_calibration(cal, path)
    return path


def start(args: list[str], cwd: Path) -> subprocess.Popen:
    """The command in a session of its own, so a signal can go to its whole process group, as a
    terminal's Ctrl-C does (workers included)."""
    return subprocess.Popen([sys.executable, "-m", "zhang_calib", *args], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=dict(os.environ, PYTHONPATH=str(ROOT)),
                            start_new_session=True)


def partials(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if PARTIAL_MARK in p.name)


def wait_for_partial(folder: Path, proc: subprocess.Popen, timeout: float = 120.0) -> None:
    """Until the writer has started its partial file (so the signal lands during the write)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        if partials(folder):
            return
        time.sleep(0.02)
    raise AssertionError(f"no partial file appeared (exit {proc.poll()}): {proc.stderr.read() if proc.poll() is not None else ''}")


@pytest.fixture(scope="module")
def busy_cores():
    """One busy-loop process per core for the whole module (each ends by itself after 10 minutes at
    most): the signal tests must hold on a loaded machine, where a slow start once broke them."""
    loop = "import time\nend = time.monotonic() + 600\nwhile time.monotonic() < end: pass"
    loops = [subprocess.Popen([sys.executable, "-c", loop]) for _ in range(os.cpu_count() or 2)]
    yield
    for process in loops:
        process.kill()
        process.wait()


@pytest.fixture(scope="module")
def big(tmp_path_factory):
    return big_calibration(tmp_path_factory.mktemp("big"))


@pytest.mark.slow
@pytest.mark.parametrize("signum, code, said", [(signal.SIGINT, 130, "cancelled"), (signal.SIGTERM, 143, "terminated")])
def test_an_interrupted_map_write_leaves_the_old_file_and_nothing_else(busy_cores, big, tmp_path, signum, code, said):
    target = tmp_path / "map.exr"
    target.write_bytes(b"the previous map")  # not a file of ours: replaced only with --force
    proc = start(["stmap", str(big), "--direction", "undistort", "--overscan", "2.2", "-o", str(target), "--force"],
                 tmp_path)
    wait_for_partial(tmp_path, proc)
    signalled = time.monotonic()
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=120)
    stopped_after = time.monotonic() - signalled
    assert proc.returncode == code, (proc.returncode, err)
    assert err.strip().splitlines()[-1] == said and "Traceback" not in err, err
    assert target.read_bytes() == b"the previous map"
    assert partials(tmp_path) == []
    # The map is written in chunks of 16 rows, and the signal is acted on between two of them.
    assert stopped_after < 1.0, f"the write took {stopped_after:.2f} s to stop"


@pytest.mark.slow
def test_a_killed_write_leaves_no_target_and_the_next_write_sweeps_the_partial(busy_cores, big, tmp_path):
    target = tmp_path / "map.exr"
    proc = start(["stmap", str(big), "--direction", "undistort", "--overscan", "2.2", "-o", str(target)], tmp_path)
    wait_for_partial(tmp_path, proc)
    proc.kill()
    proc.communicate(timeout=60)
    assert not target.exists()  # never half-written: absent until complete
    left = partials(tmp_path)
    assert left, "a SIGKILL cannot clean up: the partial stays, for the next run"
    small = tmp_path / "small.json"
    small.write_text(json.dumps({"kept": True}))
    done = start(["stmap", str(big), "--direction", "redistort", "-o", str(tmp_path / "r.exr")], tmp_path)
    out, err = done.communicate(timeout=300)
    assert done.returncode == 0, err
    assert partials(tmp_path) == []  # the dead process's partial was removed by the next write
    assert small.exists()


@pytest.fixture(scope="module")
def many_photos(tmp_path_factory) -> Path:
    """72 photos: long enough to be interrupted in the middle."""
    photos = tmp_path_factory.mktemp("photos")
    for k in range(6):
        for path in sorted(PHOTOS.glob("*.jpg")):
            (photos / f"{k}_{path.name}").write_bytes(path.read_bytes())
    return photos


def session_processes(session: int) -> list[tuple[int, int, str]]:
    """(pid, parent pid, command line) of every live process in `session` (Linux's /proc)."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:  # it ended while we looked
            continue
        fields = stat[stat.rindex(")") + 2:].split()  # after "pid (name) "
        if fields[0] != "Z" and int(fields[3]) == session:
            found.append((int(entry.name), int(fields[1]), cmdline))
    return found


def wait_for_pool(proc: subprocess.Popen, *, workers: int, timeout: float = 120.0) -> None:
    """Until the forkserver exists (workers=0: it may still be importing its preloaded modules, the
    moment a Ctrl-C once printed its traceback), or until it has forked `workers` workers."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        processes = session_processes(proc.pid)
        servers = [pid for pid, parent, cmd in processes if parent == proc.pid and "multiprocessing.forkserver" in cmd]
        if servers and sum(parent == servers[0] for _, parent, _ in processes) >= workers:
            return
        time.sleep(0.005)
    raise AssertionError(f"the pool did not start (exit {proc.poll()}): {proc.communicate()[1] if proc.poll() is not None else ''}")


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads the process tree from Linux's /proc")
@pytest.mark.parametrize("workers_up, attempt", [(0, k) for k in range(10)] + [(2, k) for k in range(3)])
def test_ctrl_c_during_pooled_detection_is_one_line(busy_cores, many_photos, tmp_path, workers_up, attempt):
    """Ctrl-C to the whole group (as a terminal sends it) while the forkserver starts, and while the
    workers detect, with both cores busy: always "cancelled" alone, exit 130, nothing written."""
    proc = start(["detect", str(many_photos), "--pattern", "chessboard", "--cols", "9", "--rows", "6", "--square", "25mm",
                  "--workers", "2", "--no-cache", "-o", str(tmp_path / "obs.json")], tmp_path)
    wait_for_pool(proc, workers=workers_up)
    os.killpg(proc.pid, signal.SIGINT)  # the whole group: the main process, the forkserver, its workers
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, (proc.returncode, err)
    assert "Traceback" not in err and err.strip().splitlines()[-1] == "cancelled", err
    assert not (tmp_path / "obs.json").exists() and partials(tmp_path) == []


def _sleep_a_while(seconds: float) -> float:
    time.sleep(seconds)  # the work of a worker the test ends early; nothing waits on this time
    return seconds


def test_an_ended_pool_leaves_no_open_wake_up_pipe_for_pythons_exit():
    """Python's exit handler for process pools writes to each pool manager's wake-up pipe after checking
    that it is open, without a lock; a manager closing it at that moment made Ctrl-C print "Exception
    ignored ... Bad file descriptor" after "cancelled" (seen on a busy machine). `stop_pool` of an
    unfinished pool therefore returns only once the manager has finished: its pipe closed, nothing left
    for the exit handler to race with."""
    import concurrent.futures

    from zhang_calib.core.process_pool import pool_context, sigint_held, stop_pool

    with sigint_held():
        executor = concurrent.futures.ProcessPoolExecutor(max_workers=2, mp_context=pool_context([]))
        running = [executor.submit(_sleep_a_while, 30.0) for _ in range(2)]
    manager, wake_up = executor._executor_manager_thread, executor._executor_manager_thread_wakeup
    assert manager is not None and manager.is_alive() and not wake_up._closed
    started = time.monotonic()
    stop_pool(executor, finished=False)
    assert time.monotonic() - started < 10.0  # the workers were ended, not waited for
    assert not manager.is_alive()
    assert wake_up._closed
    assert all(f.done() for f in running)
