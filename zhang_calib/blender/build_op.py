"""Build Scene (from the result stored in the .blend) and Do All (detect, calibrate, build)."""
from __future__ import annotations

import bpy
from bpy.types import Operator

from . import result_store
from .polls import scene_idle
from .reporting import reports_errors
from .scene.build import ClipFrames, build_scene
from .scene.colour import plate_warning
from .viewport import frame_points, redraw_all, world_points
from .wording import panel_words


def clip_frames(settings, cal) -> ClipFrames | None:
    """The panel's clip and the scene frame of each view, when the panel calibrates from a clip."""
    if settings.source != "CLIP" or settings.clip is None:
        return None
    return ClipFrames.of(settings.clip, [v.name for v in cal.views])


class ZHANGCALIB_OT_build_scene(Operator):
    """Build or update the calibration's collection: cameras, animated camera, board, clip, compositor"""

    bl_idname = "zhangcalib.build_scene"
    bl_label = "Build Scene"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return scene_idle(context)

    @reports_errors
    def execute(self, context):
        settings = context.scene.zhang_calib
        cal, photos = result_store.load_result(settings.name)
        colour = plate_warning(context.scene)  # the panel says it live (Standard View makes it go)
        report = build_scene(context.scene, settings.name, cal, photos, settings.sensor_width,
                             settings.sensor_fit, clip_models=settings.clip_models,
                             clip_frames=clip_frames(settings, cal))
        settings.looking_through = ""
        # Frame what was built in every 3D Viewport: a 25 cm board is a speck in Blender's grid.
        frame_points(context, world_points([*report.cameras, report.board]))
        # The status bar shows the last report only: the summary first, the warnings last; and the
        # main panel keeps them all (build_messages).
        self.report({"INFO"}, f"built {len(report.cameras)} cameras in collection {report.collection.name!r}")
        for note in report.notes:
            self.report({"INFO"}, panel_words(note))
        for warning in report.warnings:
            self.report({"WARNING"}, panel_words(warning))
        settings.build_messages = "\n".join([f"INFO: {n}" for n in report.notes]
                                             + [f"WARNING: {w}" for w in report.warnings if w != colour])
        redraw_all(context)
        return {"FINISHED"}


class ZHANGCALIB_OT_do_all(Operator):
    """Detect, calibrate and build the scene in one go"""

    bl_idname = "zhangcalib.do_all"
    bl_label = "Do All"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return scene_idle(context)

    def invoke(self, context, event):
        # Detection runs modal in the background and chains the other two when it finishes.
        return bpy.ops.zhangcalib.detect("INVOKE_DEFAULT", and_build=True)

    def execute(self, context):
        for step in (bpy.ops.zhangcalib.detect, bpy.ops.zhangcalib.calibrate, bpy.ops.zhangcalib.build_scene):
            if "FINISHED" not in step():
                return {"CANCELLED"}
        return {"FINISHED"}


CLASSES = (ZHANGCALIB_OT_build_scene, ZHANGCALIB_OT_do_all)
