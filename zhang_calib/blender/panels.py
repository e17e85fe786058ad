"""The 3D Viewport sidebar, tab "Calibrate": photos, pattern, model, buttons and results."""
from __future__ import annotations

import math

import bpy
from bpy.types import Panel, UIList

from ..core.blender_camera import camera_from_intrinsics
from ..core.errors import CalibrationError
from ..core.views import DETECTED, STATUS_LABELS
from . import result_store
from .properties import NOT_YET
from .photo_ops import worst_threshold

_cache: dict = {"key": None, "value": None}


def stored_result(name: str):
    """The stored calibration for the panel, parsed again only when the text changes (draw runs often).

    Keyed on the whole text, so any edit, by Calibrate or by hand, is seen.
    """
    text = bpy.data.texts.get(result_store.result_text_name(name))
    if text is None:
        return None
    content = text.as_string()
    key = (name, text.as_pointer(), hash(content))
    if _cache["key"] != key:
        try:
            _cache["value"] = result_store.load_result(name)[0]
        except CalibrationError:
            _cache["value"] = None
        _cache["key"] = key
    return _cache["value"]


class ZHANGCALIB_UL_photos(UIList):
    """Photo rows: include checkbox, name, and the status (points found, why not, or per-view RMS)."""

    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index):
        row = layout.row(align=True)
        row.prop(item, "include", text="")
        name = item.view_name or bpy.path.basename(item.filepath)
        row = row.split(factor=0.55, align=True)  # the name gets the room; the status is short
        limit = worst_threshold(data.photos)
        if item.rms_px >= 0:
            flagged = limit is not None and item.rms_px > limit
            row.label(text=name, icon="ERROR" if flagged else "CHECKMARK")
            row.label(text=f"{item.rms_px:.3f} px")
        elif item.status == DETECTED:
            row.label(text=name, icon="CHECKMARK")
            row.label(text=f"{item.point_count} pts")
        elif item.status == NOT_YET:
            row.label(text=name, icon="IMAGE_DATA")
            row.label(text="")
        else:
            row.label(text=name, icon="CANCEL")
            row.label(text=item.message[:40] or STATUS_LABELS[item.status])


class _SidebarPanel:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Calibrate"

    @classmethod
    def poll(cls, context):
        return context.scene is not None and hasattr(context.scene, "zhang_calib")


class ZHANGCALIB_PT_main(_SidebarPanel, Panel):
    bl_label = "Camera Calibration"

    def draw(self, context):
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
        if settings.status_text:
            layout.label(text=settings.status_text, icon="TIME")
        if settings.busy:
            layout.operator("zhangcalib.cancel_detection", icon="CANCEL")


class ZHANGCALIB_PT_photos(_SidebarPanel, Panel):
    bl_label = "Photos"
    bl_parent_id = "ZHANGCALIB_PT_main"

    def draw(self, context):
        settings = context.scene.zhang_calib
        layout = self.layout
        row = layout.row()
        row.template_list("ZHANGCALIB_UL_photos", "", settings, "photos", settings, "photos_index", rows=5)
        side = row.column(align=True)
        side.operator("zhangcalib.add_photos", icon="ADD", text="")
        side.operator("zhangcalib.remove_photo", icon="REMOVE", text="")
        side.separator()
        side.operator("zhangcalib.sort_photos", icon="SORTSIZE", text="")
        side.operator("zhangcalib.exclude_worst", icon="ERROR", text="")
        side.operator("zhangcalib.clear_photos", icon="TRASH", text="")
        layout.operator("zhangcalib.show_detection", icon="IMAGE_ZDEPTH")
        included = sum(p.include for p in settings.photos)
        layout.label(text=f"{included} of {len(settings.photos)} photos included")


class ZHANGCALIB_PT_pattern(_SidebarPanel, Panel):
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
        layout.label(text=f"Counts are {counts}", icon="INFO")
        layout.prop(settings, "square", text="Spacing" if "circles" in settings.pattern else "Square")
        if settings.pattern != "chessboard":
            layout.prop(settings, "marker", text="Marker" if charuco else "Diameter")
        if charuco:
            layout.prop(settings, "dictionary")
            layout.prop(settings, "legacy")
        layout.operator("zhangcalib.load_board", icon="FILE_FOLDER")


class ZHANGCALIB_PT_model(_SidebarPanel, Panel):
    bl_label = "Model"
    bl_parent_id = "ZHANGCALIB_PT_main"

    def draw(self, context):
        settings = context.scene.zhang_calib
        layout = self.layout
        layout.use_property_split = True
        layout.prop(settings, "model")
        layout.prop(settings, "free_skew")
        if settings.free_skew:
            layout.label(text="Blender cameras cannot show skew: built with 0", icon="INFO")
        layout.prop(settings, "fix_aspect")
        layout.prop(settings, "fix_principal_point")
        layout.prop(settings, "fixed")
        layout.prop(settings, "robust")
        layout.prop(settings, "outlier_sigma")
        layout.separator()
        layout.prop(settings, "sensor_width")
        layout.prop(settings, "sensor_fit")


def _value_row(layout, label: str, value: float, std: float | None, digits: int):
    """`label  value  ± std`: the std with 2 significant digits, so small coefficients stay readable."""
    row = layout.row().split(factor=0.2)
    row.label(text=label)
    text = f"{value:.{digits}f}" if abs(value) >= 1 else f"{value:.{digits}g}"
    if std is not None and math.isfinite(std):
        text += f" \u00b1 {std:.2g}"
    row.label(text=text)


class ZHANGCALIB_PT_results(_SidebarPanel, Panel):
    bl_label = "Results"
    bl_parent_id = "ZHANGCALIB_PT_main"

    def draw(self, context):
        settings = context.scene.zhang_calib
        layout = self.layout
        cal = stored_result(settings.name)
        if cal is None:
            layout.label(text="Not calibrated yet")
            return
        box = layout.box()
        box.label(text=f"RMS {cal.rms_px:.4f} px, {len(cal.views)} photos, model {cal.model}")
        column = box.column(align=True)
        for label, value in (("fx", cal.fx), ("fy", cal.fy), ("cx", cal.cx), ("cy", cal.cy)):
            _value_row(column, label, value, cal.std.get(label), 3)
        if cal.theta_deg is not None:
            _value_row(column, "skew", cal.skew, cal.std.get("skew"), 4)
        for name, value in cal.distortion.items():
            _value_row(column, name, value, cal.std.get(name), 4)
        try:
            cam = camera_from_intrinsics(
                [[cal.fx, 0, cal.cx], [0, cal.fy, cal.cy], [0, 0, 1]], cal.image_size,
                settings.sensor_width, settings.sensor_fit)
            box.label(text=f"Focal length {cam.lens:.3f} mm at a {settings.sensor_width:g} mm sensor")
        except CalibrationError as error:
            box.label(text=str(error), icon="ERROR")
        for warning in cal.warnings:
            layout.label(text=warning, icon="ERROR")
        if cal.rejected:
            layout.label(text=f"{len(cal.rejected)} outlier point(s) dropped", icon="INFO")


CLASSES = (
    ZHANGCALIB_UL_photos,
    ZHANGCALIB_PT_main,
    ZHANGCALIB_PT_photos,
    ZHANGCALIB_PT_pattern,
    ZHANGCALIB_PT_model,
    ZHANGCALIB_PT_results,
)
