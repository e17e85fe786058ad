"""The panel's lens library: its settings on the scene (`scene.zhang_calib_library`), the lens at one
setting as the current result, and Build Shot for a camera whose focal length is animated
(scene/library_shot.py). The panel is panels/library.py."""
from __future__ import annotations

import bpy
from bpy.props import FloatProperty, PointerProperty, StringProperty
from bpy.types import Operator

from .reporting import reports_errors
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
    """Key a camera that follows the shot's camera with the library's lens at every frame, and write the per-frame ST maps"""

    bl_idname = "zhangcalib.library_shot"
    bl_label = "Build Shot"
    bl_options = {"REGISTER", "UNDO"}

    @reports_errors
    def execute(self, context):
        from ..core.errors import InputError
        from .scene.library_shot import build_library_shot

        props = context.scene.zhang_calib_library
        if props.camera is None:
            raise InputError("choose the shot's camera (its focal length animated) first")
        settings = context.scene.zhang_calib
        shot = build_library_shot(context.scene, settings.name, load(context), props.camera, settings.sensor_width,
                                  settings.sensor_fit, clip=props.clip, library_path=bpy.path.abspath(props.path))
        for note in shot.notes:
            level = "WARNING" if note.startswith("warning: ") else "INFO"
            self.report({level}, panel_words(note.removeprefix("warning: ")))
        return {"FINISHED"}


CLASSES = (ZHANGCALIB_PG_library, ZHANGCALIB_OT_library_at, ZHANGCALIB_OT_library_shot)


def register_extra() -> None:
    bpy.types.Scene.zhang_calib_library = PointerProperty(type=ZHANGCALIB_PG_library)


def unregister_extra() -> None:
    del bpy.types.Scene.zhang_calib_library
