"""The modal Detect operator's machinery without a window: the worker thread, the timer-driven
`modal`, progress, and Esc.

Background mode has no event loop, so `modal` is driven here by hand with TIMER and ESC events, with
a stand-in window manager that records the progress calls. Everything else is the real code: the
operator's own methods, the real scene settings, detection on the sample photos in a real thread.
"""
import threading
import time
from types import SimpleNamespace

import bpy
import pytest

from conftest import SAMPLES, WindowManager
from zhang_calib.blender import pipeline
from zhang_calib.blender.detect_op import ZHANGCALIB_OT_detect as Detect
from zhang_calib.core.patterns import BoardSpec


def _operator():
    """The operator's state as `invoke` leaves it, for the job the panel's settings describe now."""
    import queue

    from zhang_calib.blender.detect_op import _prepare

    op = SimpleNamespace(_job=_prepare(bpy.context), _queue=queue.Queue(),
                         _cancel=threading.Event(), _done=0, _timer="timer", and_build=False, reports=[])
    op.report = lambda kind, text: op.reports.append((kind, text))
    for name in ("_work", "_status", "_progress_text", "_finish", "modal"):
        setattr(op, name, getattr(Detect, name).__get__(op))
    return op


def _pump(op, context, until_done=True, esc_after=None, timeout=60.0):
    start, result = time.monotonic(), {"PASS_THROUGH"}
    while time.monotonic() - start < timeout:
        if esc_after is not None and op._done >= esc_after:
            op.modal(context, SimpleNamespace(type="ESC", value="PRESS"))
            esc_after = None
        result = op.modal(context, SimpleNamespace(type="TIMER", value="NOTHING"))
        if result != {"PASS_THROUGH"}:
            return result
        time.sleep(0.02)
    pytest.fail("the worker never finished")


def _context():
    return SimpleNamespace(window_manager=WindowManager(), scene=bpy.context.scene, workspace=None, screen=None)


def test_worker_and_timer_detect_all_photos(addon):
    settings = bpy.context.scene.zhang_calib
    assert bpy.ops.zhangcalib.add_photos(directory=str(SAMPLES), whole_folder=True) == {"FINISHED"}
    paths = [str(SAMPLES / f"left0{i}.jpg") for i in (1, 2, 3)]
    for photo in settings.photos:
        photo.include = photo.filepath in paths
    op, context = _operator(), _context()
    settings.busy = True
    worker = threading.Thread(target=op._work)
    worker.start()
    assert _pump(op, context) == {"FINISHED"}
    worker.join(5)
    updates = [args[0] for name, args in context.window_manager.calls if name == "progress_update"]
    assert updates == [1, 2, 3]
    assert ("progress_end", ()) in context.window_manager.calls
    assert not settings.busy and settings.status_text == ""
    assert [p.point_count for p in settings.photos if p.include] == [54, 54, 54]


def test_esc_cancels_between_photos_and_keeps_blender_data_untouched(addon, tmp_path, monkeypatch):
    # An empty detection cache: cached photos would all be "detected" before Esc arrives.
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    settings = bpy.context.scene.zhang_calib
    assert bpy.ops.zhangcalib.add_photos(directory=str(SAMPLES), whole_folder=True) == {"FINISHED"}
    paths = [str(p) for p in sorted(SAMPLES.glob("*.jpg"))]
    op, context = _operator(), _context()
    worker = threading.Thread(target=op._work)
    worker.start()
    assert _pump(op, context, esc_after=2) == {"CANCELLED"}
    worker.join(5)
    assert any("cancelled" in text for _, text in op.reports)
    assert "Calibration.observations.json" not in bpy.data.texts  # a cancelled run stores nothing


def test_the_panels_cancel_button_stops_detection(addon, tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))  # nothing cached: Cancel lands between photos
    settings = bpy.context.scene.zhang_calib
    assert bpy.ops.zhangcalib.add_photos(directory=str(SAMPLES), whole_folder=True) == {"FINISHED"}
    assert bpy.ops.zhangcalib.cancel_detection.poll() is False  # nothing to cancel yet
    paths = [str(p) for p in sorted(SAMPLES.glob("*.jpg"))]
    op, context = _operator(), _context()
    settings.busy = True
    worker = threading.Thread(target=op._work)
    worker.start()
    while op._done < 2:
        op.modal(context, SimpleNamespace(type="TIMER", value="NOTHING"))
        time.sleep(0.02)
    assert bpy.ops.zhangcalib.cancel_detection() == {"FINISHED"}  # what the panel's button runs
    assert _pump(op, context) == {"CANCELLED"}
    worker.join(5)
    assert not settings.busy and not settings.cancel_requested
    assert sum(p.point_count > 0 for p in settings.photos) < len(paths)


def test_run_detection_honours_a_cancel_event():
    cancel = threading.Event()
    paths = [str(p) for p in sorted(SAMPLES.glob("*.jpg"))]
    run = pipeline.run_detection(paths, BoardSpec("chessboard", 9, 6, 0.025),
                                 progress=lambda done, total, name: done >= 2 and cancel.set(), cancel=cancel)
    assert run.cancelled and run.observations is None
    assert 2 <= len(run.photos) < len(paths)


def test_esc_cancels_a_clip_and_keeps_nothing(addon):
    from test_active_clip import CLIP

    scene = bpy.context.scene
    scene.active_clip = bpy.data.movieclips.load(str(CLIP))
    scene.frame_start, scene.frame_end = 1, 90
    settings = scene.zhang_calib
    assert bpy.ops.zhangcalib.use_active_clip() == {"FINISHED"}
    op, context = _operator(), _context()
    assert (op._job.total, op._job.unit) == (90, "frame")
    worker = threading.Thread(target=op._work)
    worker.start()
    assert _pump(op, context, esc_after=5) == {"CANCELLED"}
    worker.join(5)
    assert any("detection cancelled after" in text for _, text in op.reports)
    statuses = [args[0] for name, args in context.window_manager.calls if name == "progress_update"]
    assert statuses and max(statuses) < 90
    assert len(settings.photos) == 0 and "Calibration.observations.json" not in bpy.data.texts
