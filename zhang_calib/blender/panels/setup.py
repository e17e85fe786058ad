"""What the calibration is told: the pattern, and the lens model with its constraints and the sensor."""
from __future__ import annotations

from bpy.types import Panel

from . import text
from .common import SidebarPanel


class ZHANGCALIB_PT_pattern(SidebarPanel, Panel):
    bl_label = "Pattern"
    bl_parent_id = "ZHANGCALIB_PT_main"

    def draw(self, context):
        settings = context.scene.zhang_calib
        layout = self.layout
        layout.use_property_split = True
        layout.prop(settings, "pattern")
        charuco = settings.pattern == "charuco"
        counts = "squares" if charuco else ("inner corners" if settings.pattern == "chessboard" else "circles")
        layout.prop(settings, "cols", text="Columns")
        layout.prop(settings, "rows", text="Rows")
        text.label(layout, context, f"Counts are {counts}", icon="INFO")
        from ...detect.ordering import ambiguity  # OpenCV's package: loaded once, when first drawn

        note = ambiguity(settings.pattern, settings.cols, settings.rows)
        if note:  # said here as the counts are set, before any photo is detected
            text.wrap(layout, context, note[:1].upper() + note[1:], icon="ERROR")
        layout.prop(settings, "square", text="Spacing" if "circles" in settings.pattern else "Square")
        if settings.pattern != "chessboard":
            layout.prop(settings, "marker", text="Marker" if charuco else "Diameter")
        if charuco:
            layout.prop(settings, "dictionary")
            layout.prop(settings, "legacy")
        layout.operator("zhangcalib.load_board", icon="FILE_FOLDER")


class ZHANGCALIB_PT_model(SidebarPanel, Panel):
    bl_label = "Model"
    bl_parent_id = "ZHANGCALIB_PT_main"

    def draw(self, context):
        settings = context.scene.zhang_calib
        layout = self.layout
        layout.use_property_split = True
        layout.prop(settings, "model")
        layout.prop(settings, "free_skew")
        if settings.free_skew:
            text.wrap(layout, context, "Blender cameras cannot show skew: they are built with 0", icon="INFO")
        layout.prop(settings, "fix_aspect")
        layout.prop(settings, "fix_principal_point")
        layout.prop(settings, "fixed")
        layout.prop(settings, "robust")
        layout.prop(settings, "outlier_sigma")
        layout.separator()
        layout.prop(settings, "sensor_width")
        layout.prop(settings, "sensor_fit")


CLASSES = (ZHANGCALIB_PT_pattern, ZHANGCALIB_PT_model)
