"""The tab's main panel: the calibration's name, the four steps, the busy line and what to do next."""
from __future__ import annotations

from bpy.types import Panel

from ..scene.colour import plate_altering
from . import text
from .common import SidebarPanel, built_collection, next_step


class ZHANGCALIB_PT_main(SidebarPanel, Panel):
    bl_label = "Camera Calibration"

    def draw(self, context):
        text.begin_redraw()
        settings = context.scene.zhang_calib
        layout = self.layout
        layout.prop(settings, "name")
        column = layout.column(align=True)
        column.enabled = not settings.busy
        row = column.row(align=True)
        row.operator("zhangcalib.detect", icon="VIEWZOOM")
        row.operator("zhangcalib.calibrate", icon="CAMERA_DATA")
        column.operator("zhangcalib.build_scene", icon="SCENE_DATA")
        column.operator("zhangcalib.do_all", icon="PLAY")
        if settings.busy:
            row = layout.row(align=True)
            text.label(row, context, settings.status_text or "Working...", icon="TIME", fraction=0.7)
            row.operator("zhangcalib.cancel_detection", icon="CANCEL")
        text.wrap(layout, context, next_step(context), icon="INFO")
        if settings.build_messages and built_collection(settings.name) is not None:
            box = layout.box()
            text.label(box, context, "Build Scene said:", icon="SCENE_DATA", indent_px=text.BOX_INDENT_PX)
            for line in settings.build_messages.split("\n"):
                kind, _, message = line.partition(": ")
                text.wrap(box, context, message[:1].upper() + message[1:], indent_px=text.BOX_INDENT_PX,
                          icon="ERROR" if kind == "WARNING" else "DOT")
            if plate_altering(context.scene):
                box.operator("zhangcalib.use_standard_view", icon="COLOR")


CLASSES = (ZHANGCALIB_PT_main,)
