"""Render Overscan Frames: the frames the exact redistort path reads, so F12 gives the CG bent like the lens.

Build Scene's compositor drives its output from this scene's plain (undistorted) render until the
overscan scene's frames exist for the current calibration (scene/compositor.py). This operator renders
that scene's animation, as Ctrl-F12 in it would, records what the frames were rendered for
(scene/overscan_render.py: mark_rendered), and then switches the output to the exact redistort path.

`invoke` (the panel's button) starts Blender's own render job, with its progress and its render window
(Esc there stops it), and waits on a timer for the job to end; `execute` (scripts, background mode)
renders synchronously. The frames go next to the .blend, so it must be saved first.
"""
from __future__ import annotations

import os
import time

import bpy
from bpy.types import Operator

from ..core.errors import InputError
from . import result_store
from .polls import scene_idle
from .reporting import reports_errors
from .scene.compositor import connect_output
from .scene.overscan_render import built_for, find_render_scene, frame_files, mark_rendered, render_folder
from .viewport import redraw_all


def _render_scene(context):
    """The overscan scene of the panel's calibration (InputError when the .blend cannot take its frames)."""
    settings = context.scene.zhang_calib
    render_scene = find_render_scene(settings.name)
    if render_scene is None:
        raise InputError("no overscan scene: press Build Scene first (a lens too strong to overscan has none)")
    if not bpy.data.filepath:
        raise InputError(f"save the .blend first: the overscan frames are written next to it, in "
                         f"{render_folder(settings.name)}")
    return render_scene


def rendered_since(render_scene, started: float) -> list[int]:
    """The frames of the overscan scene's range whose file was written at or after `started` (time.time())."""
    return [f for f, path in frame_files(render_scene).items()
            if os.path.isfile(path) and os.path.getmtime(path) >= started - 1.0]


def finish_render(context, render_scene, done: list[int]) -> tuple[str, str]:
    """After a render of the overscan frames: when every frame was written, record it and let the exact
    path drive the output. Returns (report level, sentence)."""
    settings = context.scene.zhang_calib
    total = render_scene.frame_end - render_scene.frame_start + 1
    if len(done) < total:
        return "WARNING", (f"{len(done)} of {total} overscan frames rendered: F12 still gives the CG "
                           "undistorted; render them all for the CG bent like the lens")
    # What the scene was built for: a calibration (Build Scene) or a shot's lenses (Build Shot, which may
    # have no calibration stored); a scene from an older build has no record, and its calibration stands in.
    fingerprint = built_for(render_scene) or result_store.calibration_fingerprint(
        result_store.load_result(settings.name)[0])
    mark_rendered(render_scene, fingerprint)
    kind = connect_output(context.scene, settings.name, exact=True)
    if kind != "exact":
        return "WARNING", (f"the {total} overscan frames are rendered, but your own nodes drive the "
                           "compositor's output: link the EXACT distort render path to it yourself")
    return "INFO", f"the {total} overscan frames are rendered: F12 now gives the CG bent like the lens"


class ZHANGCALIB_OT_render_overscan(Operator):
    """Render the overscan scene's frames, which the exact distortion path reads: then F12 gives the CG bent like the lens (Esc in the render window stops it)"""

    bl_idname = "zhangcalib.render_overscan"
    bl_label = "Render Overscan Frames"
    bl_options = {"REGISTER"}

    _timer = None

    @classmethod
    def poll(cls, context):
        if not scene_idle(context) or bpy.app.is_job_running("RENDER"):
            return False
        return find_render_scene(context.scene.zhang_calib.name) is not None

    @reports_errors
    def execute(self, context):
        render_scene = _render_scene(context)
        started = time.time()
        bpy.ops.render.render(animation=True, scene=render_scene.name)
        level, sentence = finish_render(context, render_scene, rendered_since(render_scene, started))
        self.report({level}, sentence)
        redraw_all(context)
        return {"FINISHED"} if level == "INFO" else {"CANCELLED"}

    @reports_errors
    def invoke(self, context, event):
        self._render_scene = _render_scene(context)
        self._started = time.time()
        if "CANCELLED" in bpy.ops.render.render("INVOKE_DEFAULT", animation=True, scene=self._render_scene.name):
            raise InputError(f"Blender would not render the scene {self._render_scene.name!r}")
        settings = context.scene.zhang_calib
        settings.busy, settings.rendering = True, True
        settings.status_text = "Rendering the overscan frames (Esc in the render window stops it)"
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.5, window=context.window)
        wm.modal_handler_add(self)
        redraw_all(context)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type != "TIMER" or bpy.app.is_job_running("RENDER"):
            return {"PASS_THROUGH"}
        self._stop(context)
        level, sentence = finish_render(context, self._render_scene,
                                        rendered_since(self._render_scene, self._started))
        self.report({level}, sentence)
        return {"FINISHED"}

    def _stop(self, context):
        if self._timer is not None:
            context.window_manager.event_timer_remove(self._timer)
            self._timer = None
        settings = context.scene.zhang_calib
        settings.busy, settings.rendering, settings.status_text = False, False, ""
        redraw_all(context)

    def cancel(self, context):
        self._stop(context)


CLASSES = (ZHANGCALIB_OT_render_overscan,)
