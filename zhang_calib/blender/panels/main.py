"""The tab's main panel: the calibration's name, the four steps, the busy line and what to do next."""
from __future__ import annotations

from bpy.types import Panel

from . import text
from .common import SidebarPanel, next_step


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


CLASSES = (ZHANGCALIB_PT_main,)
