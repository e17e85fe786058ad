"""Detect: find the pattern in every included photo, in a worker thread so Blender never freezes.

`invoke` (the button) runs modal: a worker thread detects photo after photo while a 0.1 s timer moves
the progress bar (`window_manager.progress_*`) and the status line; Esc cancels between photos and
keeps what was found. `execute` (scripts, background mode, `bpy.ops.zhangcalib.detect()`) runs the
same work synchronously. The worker only computes; Blender data is written on the main thread.
"""
from __future__ import annotations

import queue
import threading
from dataclasses import dataclass
from typing import Callable

import bpy
from bpy.props import BoolProperty
from bpy.types import Operator

from ..core.errors import InputError
from . import pipeline, result_store, settings_bridge
from .polls import scene_idle
from .reporting import reports_errors
from .viewport import redraw_all, show_status
from .wording import panel_words


def record_notes(settings, report) -> None:
    """What the detection said besides its summary, for the Photos panel; the pattern's own symmetry
    warning is left to the Pattern panel, which says it as soon as the counts are set."""
    from ..detect.ordering import ambiguity

    pattern_note = ambiguity(settings.pattern, settings.cols, settings.rows)
    settings.detect_messages = "\n".join(w for w in report.warnings if w != pattern_note)


def record_detection(settings, photos, report):
    """Write a DetectionReport's records into the photo rows and store the observations; returns the report."""
    settings_bridge.record_photos(photos, report.photos)
    record_notes(settings, report)
    if report.observations is not None:
        result_store.store_observations(settings.name, report.observations, report.failures(),
                                        report.detected_paths())
    return report


def record_clip_detection(settings, result):
    """Write a clip detection (report, stills) into the photo list and store the chosen frames'
    observations, each view's photo being its still; returns the report."""
    report, stills = result
    settings_bridge.record_clip_frames(settings, report, stills)
    record_notes(settings, report)
    if report.observations is not None:
        result_store.store_observations(settings.name, report.observations, {}, stills)
    return report


@dataclass
class DetectionJob:
    """What Detect runs, from the panel's source: the included photos, or the clip's frames over the
    scene's frame range. `run(progress, cancel)` touches no Blender data (it may run in a thread);
    `record(settings, result)` writes the result on the main thread and returns its DetectionReport."""

    total: int
    unit: str
    run: Callable
    record: Callable


def _prepare(context) -> DetectionJob:
    """The DetectionJob the panel describes; CalibrationError with a sentence if unusable."""
    settings = context.scene.zhang_calib
    spec = settings_bridge.board_spec(settings)
    if settings.source == "CLIP":
        return _clip_job(context.scene, settings, spec)
    photos = settings_bridge.included_photos(settings)
    paths = [settings_bridge.photo_path(p) for p in photos]
    return DetectionJob(
        len(paths), "photo",
        lambda progress, cancel: pipeline.run_detection(paths, spec, progress=progress, cancel=cancel),
        lambda settings, run: record_detection(settings, settings_bridge.included_photos(settings), run))


def _clip_job(scene, settings, spec) -> DetectionJob:
    from .active_clip import clip_input, clip_timing
    from .scene.plates import default_plate_dir

    clip = settings.clip
    if clip is None:
        raise InputError("no movie clip to calibrate from: open one in the Movie Clip Editor and press Use Active Clip")
    path, timing = clip_input(clip), clip_timing(clip)
    numbers = timing.numbers_shown(scene.frame_start, scene.frame_end)
    if numbers is None:
        raise InputError(f"the clip {clip.name!r} shows none of its frames in the scene's frame range "
                         f"{scene.frame_start}-{scene.frame_end}; set the range over the shot of the board")
    # Frames are chosen for what they tell about the parameters these options leave free.
    options, max_frames = settings_bridge.calibration_options(settings), int(settings.max_frames)
    folder = str(default_plate_dir() / "clip-frames")

    def run(progress, cancel):
        return pipeline.run_clip_detection(path, spec, numbers, options, max_frames, folder, progress, cancel)

    return DetectionJob(numbers[1] - numbers[0] + 1, "frame", run, record_clip_detection)


class ZHANGCALIB_OT_detect(Operator):
    """Find the pattern in the included photos, or in the clip's frames (runs in the background; Esc cancels)"""

    bl_idname = "zhangcalib.detect"
    bl_label = "Detect"
    # An undo step of its own: Ctrl-Z after undoing Calibrate keeps the detections, one more takes
    # them back. Do All's Calibrate and Build Scene run inside it, so Do All is one step too.
    bl_options = {"REGISTER", "UNDO"}

    and_build: BoolProperty(
        name="Then calibrate and build", default=False, options={"SKIP_SAVE"},
        description="When detection finishes, calibrate and build the scene (the Do All button)",
    )

    _timer = None
    _thread = None
    _queue = None
    _cancel = None
    _result = None

    @classmethod
    def poll(cls, context):
        return scene_idle(context)

    # -- synchronous ----------------------------------------------------------------------------------
    @reports_errors
    def execute(self, context):
        job = _prepare(context)
        settings = context.scene.zhang_calib
        result = job.run(None, None)
        run = job.record(settings, result)
        summary = panel_words(run.summary())
        for warning in run.warnings:
            self.report({"WARNING"}, panel_words(warning))
        if run.observations is None:
            self.report({"ERROR"}, summary)
            return {"CANCELLED"}
        self.report({"INFO"}, summary)
        redraw_all(context)
        return {"FINISHED"}

    # -- modal ----------------------------------------------------------------------------------------
    @reports_errors
    def invoke(self, context, event):
        self._job = job = _prepare(context)
        settings = context.scene.zhang_calib
        self._queue, self._cancel = queue.Queue(), threading.Event()
        self._done = 0
        self._thread = threading.Thread(target=self._work, daemon=True, name="zhang_calib detection")
        self._thread.start()
        wm = context.window_manager
        wm.progress_begin(0, job.total)
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.modal_handler_add(self)
        settings.busy = True
        settings.cancel_requested = False
        self._status(context, self._progress_text(0))
        return {"RUNNING_MODAL"}

    def _work(self):
        # Worker thread: no bpy here. Every outcome and the final run go through the queue.
        try:
            result = self._job.run(lambda done, total, name: self._queue.put(("step", done, name)), self._cancel)
            self._queue.put(("done", result, None))
        except Exception as error:  # report anything, never die silently in a thread
            self._queue.put(("error", error, None))

    def _progress_text(self, done: int) -> str:
        return f"Detecting: {done} of {self._job.total} {self._job.unit}s done (Esc cancels)"

    def _status(self, context, text: str) -> None:
        show_status(context, text)

    def modal(self, context, event):
        settings = context.scene.zhang_calib
        if (event.type == "ESC" and event.value == "PRESS") or settings.cancel_requested:
            settings.cancel_requested = False
            self._cancel.set()
            self._status(context, f"Cancelling after the current {self._job.unit}...")
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        while True:
            try:
                kind, a, b = self._queue.get_nowait()
            except queue.Empty:
                break
            if kind == "step":
                self._done = a
                context.window_manager.progress_update(self._done)
                self._status(context, self._progress_text(self._done))
            elif kind == "done":
                return self._finish(context, a, None)
            else:
                return self._finish(context, None, a)
        return {"PASS_THROUGH"}

    def _finish(self, context, result, error):
        wm = context.window_manager
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        settings = context.scene.zhang_calib
        settings.busy = False
        self._status(context, "")
        if error is not None:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        run = self._job.record(settings, result)
        summary = panel_words(run.summary())
        for warning in run.warnings:
            self.report({"WARNING"}, panel_words(warning))
        self.report({"WARNING" if run.cancelled or run.observations is None else "INFO"}, summary)
        if self.and_build and not run.cancelled and run.observations is not None:
            if "FINISHED" in bpy.ops.zhangcalib.calibrate():
                bpy.ops.zhangcalib.build_scene()
        # The sidebar changed under a timer event, which redraws nothing by itself: without this it keeps
        # the busy line and greyed buttons, and the grown Results panel overprints the ones below.
        redraw_all(context)
        return {"CANCELLED"} if run.cancelled else {"FINISHED"}

    def cancel(self, context):
        # Blender is closing the window or file: stop the worker and tidy up.
        if self._cancel is not None:
            self._cancel.set()
        if self._timer is not None:
            context.window_manager.event_timer_remove(self._timer)
            context.window_manager.progress_end()
        context.scene.zhang_calib.busy = False
        redraw_all(context)


class ZHANGCALIB_OT_cancel_detection(Operator):
    """Stop the running detection after the current photo, or Build Shot after its current frame (as Esc does)"""

    bl_idname = "zhangcalib.cancel_detection"
    bl_label = "Cancel"
    bl_options = {"REGISTER"}

    @classmethod
    def poll(cls, context):
        return context.scene is not None and context.scene.zhang_calib.busy

    def execute(self, context):
        context.scene.zhang_calib.cancel_requested = True
        return {"FINISHED"}


CLASSES = (ZHANGCALIB_OT_detect, ZHANGCALIB_OT_cancel_detection)
