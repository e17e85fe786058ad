"""Export / Import: import a calibration, the ST maps and their compositor set-up, and the calibration
in every format the command line writes (exchange/formats.py's one table)."""
from __future__ import annotations

from bpy.types import Panel

from ..deliver_properties import chosen_format, chosen_format_refusal
from ..scene.colour import plate_altering
from . import text


class ZHANGCALIB_PT_deliver(Panel):
    """Export and import under the 3D view's Camera Calibration panel."""

    bl_label = "Export / Import"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Calibrate"
    bl_parent_id = "ZHANGCALIB_PT_main"

    @classmethod
    def poll(cls, context):
        return context.scene is not None and hasattr(context.scene, "zhang_calib_deliver")

    def draw(self, context):
        deliver = context.scene.zhang_calib_deliver
        layout = self.layout
        layout.operator("zhangcalib.import_calibration", icon="IMPORT")
        box = layout.box()
        text.label(box, context, "ST maps", icon="IMAGE_DATA", indent_px=text.BOX_INDENT_PX)
        box.prop(deliver, "direction", expand=True)
        row = box.row(align=True)
        row.prop(deliver, "overscan_auto", text="Auto overscan")
        sub = row.row(align=True)
        sub.enabled = not deliver.overscan_auto
        sub.prop(deliver, "overscan", text="")
        if deliver.direction == "undistort":
            box.prop(deliver, "clip", text="Plate")
        box.operator("zhangcalib.export_stmap", icon="EXPORT")
        box.operator("zhangcalib.stmap_compositor", icon="NODE_COMPOSITING")
        if plate_altering(context.scene):
            text.wrap(box, context, "This scene's colour management alters plates", icon="ERROR", indent_px=text.BOX_INDENT_PX)
            box.operator("zhangcalib.use_standard_view", icon="COLOR")
        box = layout.box()
        text.label(box, context, "Calibration file", icon="FILE_TEXT", indent_px=text.BOX_INDENT_PX)
        box.prop(deliver, "export_format", text="")
        fmt = chosen_format(context)
        refusal = chosen_format_refusal(context)
        if refusal is not None:  # chosen for an earlier lens: the menu no longer offers it
            text.wrap(box, context, refusal, icon="ERROR", indent_px=text.BOX_INDENT_PX)
            return
        text.wrap(box, context, fmt.description, indent_px=text.BOX_INDENT_PX)
        if fmt.is_folder:
            box.operator("zhangcalib.export_calibration_folder", icon="FILE_FOLDER")
        else:
            box.operator("zhangcalib.export_calibration", icon="EXPORT")


CLASSES = (ZHANGCALIB_PT_deliver,)
