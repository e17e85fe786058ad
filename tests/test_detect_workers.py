"""How many processes detection uses: one when asked, and one inside Blender by default.

Inside a real Blender, `sys.executable` can be a system Python that cannot see the extension's
OpenCV (Debian's Blender 4.3 runs /usr/bin/python3.13), so a process pool must not be started there:
the panel asks for one worker, and so does `blender --command zhang_calib` (blender/cli_command.py).
"""
from pathlib import Path

import numpy as np
import pytest

from zhang_calib.core.patterns import BoardSpec
from zhang_calib.detect import batch, detect_photos

PHOTOS = sorted((Path(__file__).parent / "data" / "opencv-left").glob("left0[1-3].jpg"))
SPEC = BoardSpec("chessboard", 9, 6, 0.025)


@pytest.fixture
def no_pool(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("a process pool was started")

    monkeypatch.setattr(batch.futures, "ProcessPoolExecutor", refuse)


def test_one_worker_runs_in_this_process(no_pool):
    report = detect_photos(PHOTOS, SPEC, workers=1)
    assert [p.status for p in report.photos] == ["DETECTED"] * 3


def test_inside_blender_the_command_line_defaults_to_one_worker(no_pool, tmp_path):
    from zhang_calib.blender.cli_command import execute

    out = tmp_path / "obs.json"
    assert execute(["detect", *map(str, PHOTOS), "--pattern", "chessboard", "--cols", "9", "--rows", "6",
                    "--square", "25mm", "--no-cache", "-o", str(out)]) == 0
    assert out.is_file()


@pytest.mark.parametrize("workers", [0, -3, 1.5, True])
def test_a_worker_count_below_one_is_refused(workers):
    from zhang_calib.core.errors import InputError

    with pytest.raises(InputError, match=r"workers must be a whole number of processes, 1 or more, not"):
        detect_photos(PHOTOS, SPEC, workers=workers)


def test_blenders_detect_uses_the_user_detection_cache(tmp_path, monkeypatch):
    # The panel's Detect (blender/pipeline.py, no bpy needed) shares the command line's cache, so
    # detecting again after adding photos only looks at the new ones.
    from zhang_calib.blender import pipeline

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    pipeline.run_detection([str(p) for p in PHOTOS[:2]], SPEC)
    assert len(list((tmp_path / "zhang_calib" / "detections").glob("*.json"))) == 2
    run = pipeline.run_detection([str(p) for p in PHOTOS], SPEC)
    assert len(list((tmp_path / "zhang_calib" / "detections").glob("*.json"))) == 3
    assert run.observations is not None and len(run.observations.views) == 3


def test_by_default_cheap_photos_are_detected_in_this_process(no_pool):
    # Three 640 x 480 photos take a few tens of milliseconds each: far less than a pool's start.
    report = detect_photos(PHOTOS, SPEC)
    assert [p.status for p in report.photos] == ["DETECTED"] * 3


def test_by_default_a_pool_takes_the_photos_left_once_they_look_costly(monkeypatch):
    # With no cost too small for a pool, the first photo is detected here and the pool gets the rest
    # (a thread pool stands in for the processes: what is asked of it is what counts).
    import concurrent.futures

    asked = []

    class Pool(concurrent.futures.ThreadPoolExecutor):
        def __init__(self, max_workers, initializer, mp_context):
            super().__init__(max_workers)

        def submit(self, fn, *args):
            asked.append(args[1])
            return super().submit(fn, *args)

    monkeypatch.setattr(batch, "POOL_MIN_SECONDS", 0.0)
    monkeypatch.setattr(batch.futures, "ProcessPoolExecutor", Pool)
    calls = []
    report = detect_photos(PHOTOS, SPEC, progress=lambda d, t, n: calls.append(d))
    alone = detect_photos(PHOTOS, SPEC, workers=1)
    assert asked == [p.view_name for p in alone.photos[1:]]
    assert calls == [1, 2, 3]
    for a, b in zip(report.observations.views, alone.observations.views):
        assert a.name == b.name and np.array_equal(a.image_points, b.image_points)


def test_by_default_cheap_photos_are_detected_on_threads_in_photo_order(no_pool, monkeypatch):
    # After the first photo (which measures the cost), the rest go to up to one thread per core:
    # the same corners as one worker's, progress in photo order, and a cancel stops it promptly.
    import concurrent.futures
    import threading

    from zhang_calib.detect.errors import DetectionCancelledError

    started = []

    class Threads(concurrent.futures.ThreadPoolExecutor):
        def __init__(self, max_workers):
            started.append(max_workers)
            super().__init__(max_workers)

    monkeypatch.setattr(batch.futures, "ThreadPoolExecutor", Threads)
    monkeypatch.setattr(batch.os, "cpu_count", lambda: 2)
    left = PHOTOS[0].parent
    calls = []
    threaded = detect_photos([left], SPEC, progress=lambda d, t, n: calls.append((d, t, n)))
    alone = detect_photos([left], SPEC, workers=1)
    assert started == [2]
    assert calls == [(k + 1, 12, p.view_name) for k, p in enumerate(alone.photos)]
    for a, b in zip(threaded.observations.views, alone.observations.views, strict=True):
        assert a.name == b.name and np.array_equal(a.image_points, b.image_points)
        assert np.array_equal(a.point_std_px, b.point_std_px)
    stop = threading.Event()

    def progress(done, total, name):
        if done == 3:
            stop.set()

    with pytest.raises(DetectionCancelledError, match=r"detection cancelled after 3 of 12 photos") as caught:
        detect_photos([left], SPEC, progress=progress, cancel=stop)
    assert [p.view_name for p in caught.value.report.photos] == [p.view_name for p in alone.photos[:3]]
