"""The photo list: each photo's whole name, its status or RMS, and a one-click Look Through; under it
the active photo in full, Look Through and Show Detection."""
from __future__ import annotations

import bpy
from bpy.types import Panel, UIList

from ...core.views import DETECTED, STATUS_LABELS
from ...core.advice import flagged_views
from ..properties import NOT_YET
from . import text
from .common import SidebarPanel, built_collection, stored_result

#: Widths in a list row besides the name, px at UI scale 1: the side buttons' column, the checkbox, the
#: status icon, the status column and the Look Through button.
SIDE_COLUMN_PX, CHECKBOX_PX, STATUS_PX, EYE_PX = 30, 22, 54, 22
STATUS_UNITS = 2.6  # STATUS_PX in Blender's 20 px UI units


def flagged_names(settings) -> set[str]:
    """The view names the stored calibration flags (core/advice.flagged_views)."""
    cal = stored_result(settings.name)
    return set() if cal is None else {v.name for v in flagged_views(cal)}


def photo_status(item, flagged: set[str]) -> tuple[str, str]:
    """(icon, short status) of a photo row: its RMS, its point count, or why it was not used."""
    if item.rms_px >= 0:
        return ("ERROR" if item.view_name in flagged else "CHECKMARK"), f"{item.rms_px:.3f} px"
    if item.status == DETECTED:
        return "CHECKMARK", f"{item.point_count} pts"
    if item.status == NOT_YET:
        return "IMAGE_DATA", ""
    return "CANCEL", STATUS_LABELS[item.status]


def view_cameras(name: str) -> dict[str, object]:
    """{view name: its camera object} of the built collection `name`."""
    collection = built_collection(name)
    if collection is None:
        return {}
    return {o["zhang_calib_view"]: o for o in collection.objects if o.get("zhang_calib_view")}


class ZHANGCALIB_UL_photos(UIList):
    """Photo rows: include checkbox, the whole name, the status (points, why not, or the RMS), and an
    eye that looks through the photo's camera once the scene is built."""

    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index):
        row = layout.row(align=True)
        row.prop(item, "include", text="")
        name = item.view_name or bpy.path.basename(item.filepath)
        status_icon, status = photo_status(item, flagged_names(data))
        cameras = view_cameras(data.name)
        scale = text.ui_scale(context)
        room = text.content_px(context) - (SIDE_COLUMN_PX + CHECKBOX_PX + STATUS_PX + EYE_PX) * scale
        text.FIT_LOG.append((name, text.text_px(context, name),
                             room - text.ICON_PX * scale - 2 * text.LABEL_PAD_PX * scale))
        row.label(text=name, icon=status_icon)
        sub = row.row(align=True)
        sub.alignment = "RIGHT"
        sub.ui_units_x = STATUS_UNITS
        sub.label(text=status)
        if item.view_name in cameras:
            op = row.operator("zhangcalib.look_through", text="", icon="HIDE_OFF", emboss=False)
            op.view_name = item.view_name
        else:
            row.label(text="", icon="BLANK1")


class ZHANGCALIB_PT_photos(SidebarPanel, Panel):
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
        if 0 <= settings.photos_index < len(settings.photos):
            photo = settings.photos[settings.photos_index]
            _, status = photo_status(photo, flagged_names(settings))
            detail = photo.message if photo.message and photo.rms_px < 0 else status
            name = photo.view_name or bpy.path.basename(photo.filepath)
            text.wrap(layout, context, f"{name}: {detail}" if detail else name, icon="IMAGE_DATA")
        row = layout.row(align=True)
        row.operator("zhangcalib.look_through", icon="HIDE_OFF").view_name = ""
        row.operator("zhangcalib.show_detection", icon="IMAGE_ZDEPTH")
        if settings.looking_through:
            layout.operator("zhangcalib.stop_look_through", icon="HIDE_ON")
        included = sum(p.include for p in settings.photos)
        text.label(layout, context, f"{included} of {len(settings.photos)} photos included")


CLASSES = (ZHANGCALIB_UL_photos, ZHANGCALIB_PT_photos)
