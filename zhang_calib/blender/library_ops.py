"""The panel's lens library: its settings on the scene (`scene.zhang_calib_library`), the lens at one
setting as the current result, and Build Shot for a camera whose focal length is animated
(scene/library_shot.py). From the button Build Shot is modal, as Detect is: a timer runs one of its steps
(a frame's lens, a frame's ST maps) per tick, with the progress bar and the panel's busy line, and Esc or
the busy line's Cancel stops it between steps, with the scene as it was. The panel is panels/library.py."""
from __future__ import annotations

import bpy
from bpy.props import FloatProperty, PointerProperty, StringProperty
from bpy.types import Operator

from .polls import scene_idle
from .reporting import reports_errors
from .viewport import show_status
from .wording import panel_words


def _is_camera(self, obj) -> bool:
    return obj.type == "CAMERA"


class ZHANGCALIB_PG_library(bpy.types.PropertyGroup):
    path: StringProperty(name="Library", subtype="FILE_PATH",
                         description="A lens library (`library build` writes it): stations of one lens at known settings")
    focal_mm: FloatProperty(name="Focal Length", default=35.0, min=0.1, unit="CAMERA", precision=2,
                            description="The marked focal length to take the lens at")
    focus_m: FloatProperty(name="Focus", default=0.0, min=0.0, unit="LENGTH",
                           description="The focus distance, for a library that varies focus (0: not given)")
    camera: PointerProperty(name="Camera", type=bpy.types.Object, poll=_is_camera,
                            description="The shot's camera: its animated focal length (and focus) is the lens setting per frame")
    clip: PointerProperty(name="Clip", type=bpy.types.MovieClip,
                          description="A clip whose tracking camera gets the station nearest the shot's setting")


def load(context):
    """The library the panel names (InputError with a sentence when it cannot be read)."""
    from ..core.errors import InputError
    from ..core.library.record import load_library

    path = context.scene.zhang_calib_library.path
    if not path:
        raise InputError("choose a lens library file first (`python -m zhang_calib library build` writes one)")
    return load_library(bpy.path.abspath(path))


class ZHANGCALIB_OT_library_at(Operator):
    """Take the library's lens at this setting as the current calibration (for Build Scene, exports, maps)"""

    bl_idname = "zhangcalib.library_at"
    bl_label = "Use Lens at Setting"
    bl_options = {"REGISTER", "UNDO"}

    @reports_errors
    def execute(self, context):
        from ..core.library.evaluate import calibration_at
        from . import result_store

        props = context.scene.zhang_calib_library
        library = load(context)
        cal = calibration_at(library, props.focal_mm, props.focus_m or None, source=bpy.path.abspath(props.path))
        result_store.store_result(context.scene.zhang_calib.name, cal, {})
        self.report({"INFO"}, panel_words(cal.warnings[0]))
        for warning in cal.warnings[1:]:
            self.report({"WARNING"}, panel_words(warning))
        return {"FINISHED"}


class ZHANGCALIB_OT_library_shot(Operator):
    """Key a camera that follows the shot's camera with the library's lens at every frame, and write the per-frame ST maps the compositor reads (Esc cancels)"""

    bl_idname = "zhangcalib.library_shot"
    bl_label = "Build Shot"
    bl_options = {"REGISTER", "UNDO"}

    _timer = None
    _steps = None

    @classmethod
    def poll(cls, context):
        return scene_idle(context)

    def _start(self, context):
        """The shot's steps (scene/library_shot.py `library_shot_steps`); InputError when it cannot start."""
        from ..core.errors import InputError
        from .scene.library_shot import library_shot_steps

        props = context.scene.zhang_calib_library
        if props.camera is None:
            raise InputError("choose the shot's camera (its focal length animated) first")
        settings = context.scene.zhang_calib
        return library_shot_steps(context.scene, settings.name, load(context), props.camera, settings.sensor_width,
                                  settings.sensor_fit, clip=props.clip, library_path=bpy.path.abspath(props.path))

    def _report_shot(self, shot) -> None:
        for note in shot.notes:
            level = "WARNING" if note.startswith("warning: ") else "INFO"
            self.report({level}, panel_words(note.removeprefix("warning: ")))

    # -- synchronous (scripts, background mode) ---------------------------------------------------------
    @reports_errors
    def execute(self, context):
        steps = self._start(context)
        while True:
            try:
                next(steps)
            except StopIteration as done:
                self._report_shot(done.value)
                return {"FINISHED"}

    # -- modal (the button): a step per timer tick, with the progress bar and the busy line ---------------
    @reports_errors
    def invoke(self, context, event):
        self._steps = self._start(context)
        scene = context.scene
        self._total = 2 * (scene.frame_end - scene.frame_start + 1)
        self._done = 0
        wm = context.window_manager
        wm.progress_begin(0, self._total)
        self._timer = wm.event_timer_add(0.01, window=context.window)
        wm.modal_handler_add(self)
        scene.zhang_calib.busy = True
        scene.zhang_calib.cancel_requested = False
        self._status(context, f"Building the shot: {self._total} steps (Esc cancels)")
        return {"RUNNING_MODAL"}

    def _status(self, context, text: str) -> None:
        show_status(context, text)

    def modal(self, context, event):
        from ..core.errors import CalibrationError

        settings = context.scene.zhang_calib
        if (event.type == "ESC" and event.value == "PRESS") or settings.cancel_requested:
            self._stop(context)
            self.report({"WARNING"}, f"Build Shot cancelled after {self._done} of {self._total} steps: the scene "
                                     "is as it was (ST map files written so far stay)")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        try:
            self._done, self._total, what = next(self._steps)
        except StopIteration as done:
            self._stop(context)
            self._report_shot(done.value)
            return {"FINISHED"}
        except CalibrationError as error:
            self._stop(context)
            self.report({"ERROR"}, panel_words(str(error)))
            return {"CANCELLED"}
        context.window_manager.progress_update(self._done)
        self._status(context, f"Building the shot: {what}, {self._done} of {self._total} steps (Esc cancels)")
        return {"PASS_THROUGH"}

    def _stop(self, context) -> None:
        if self._steps is not None:
            self._steps.close()
            self._steps = None
        if self._timer is not None:
            context.window_manager.event_timer_remove(self._timer)
            context.window_manager.progress_end()
            self._timer = None
        settings = context.scene.zhang_calib
        settings.busy, settings.cancel_requested = False, False
        self._status(context, "")

    def cancel(self, context):
        # Blender is closing the window or file.
        self._stop(context)


CLASSES = (ZHANGCALIB_PG_library, ZHANGCALIB_OT_library_at, ZHANGCALIB_OT_library_shot)


def register_extra() -> None:
    bpy.types.Scene.zhang_calib_library = PointerProperty(type=ZHANGCALIB_PG_library)


def unregister_extra() -> None:
    del bpy.types.Scene.zhang_calib_library
