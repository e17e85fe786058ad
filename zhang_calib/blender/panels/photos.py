"""The photo list: each photo's whole name, its status or RMS, and a one-click Look Through; under it
the active photo in full, Look Through and Show Detection."""
from __future__ import annotations

import os

import bpy
from bpy.types import Panel, UIList

from ...core.views import DETECTED, STATUS_LABELS
from ...core.trust.advice import flagged_views
from ..active_clip import clip_timing, clip_view_frame
from ..properties import NOT_YET
from ..wording import panel_words
from . import text
from .common import SidebarPanel, built_collection, stored_result

#: Widths in the list besides a row's name, px at UI scale 1: the side buttons' column with the list's
#: scroll bar (measured on Blender 4.3.2: a 235 px panel gives its rows 177 px), the checkbox and the
#: Look Through button.
SIDE_COLUMN_PX, CHECKBOX_PX, EYE_PX = 56, 21, 21


def flagged_names(settings) -> set[str]:
    """The view names the stored calibration flags (core/advice.flagged_views)."""
    cal = stored_result(settings.name)
    return set() if cal is None else {v.name for v in flagged_views(cal)}


def photo_status(item, flagged: set[str]) -> tuple[str, str]:
    """(icon, short status) of a photo row: its RMS, its point count, or why it was not used. Only a
    problem has an icon (the names need the room): a flagged view, a photo not detected."""
    if item.rms_px >= 0:
        return ("ERROR" if item.view_name in flagged else "NONE"), f"{item.rms_px:.3f} px"
    if item.status == DETECTED:
        return "NONE", f"{item.point_count} pts"
    if item.status == NOT_YET:
        return "NONE", ""
    return "CANCEL", STATUS_LABELS[item.status]


def row_name(settings, item) -> str:
    """What a row is called: the photo's view name, or for a clip's frame the scene frame showing it
    (the timeline's number; the whole view name is under the list)."""
    frame = clip_view_frame(settings, item.view_name)
    if frame is not None:
        return f"frame {frame}"
    return item.view_name or bpy.path.basename(item.filepath)


def view_cameras(name: str) -> dict[str, object]:
    """{view name: its camera object} of the built collection `name`."""
    collection = built_collection(name)
    if collection is None:
        return {}
    return {o["zhang_calib_view"]: o for o in collection.objects if o.get("zhang_calib_view")}


def shared_prefix(names) -> int:
    """How many leading characters all `names` share, never ending inside a number nor on the separator
    before it (take_1.jpg and take_10.jpg share "take", so the rows keep "_1.jpg" and "_10.jpg")."""
    names = [n for n in names if n]
    if len(names) < 2:
        return 0
    prefix = os.path.commonprefix(names)
    while prefix and prefix[-1].isdigit():
        prefix = prefix[:-1]
    if prefix and not prefix[-1].isalnum():
        prefix = prefix[:-1]
    return len(prefix)


_prefix_cache: dict = {"names": None, "length": 0}


def _shared_prefix_of_rows(settings) -> int:
    names = tuple(row_name(settings, p) for p in settings.photos)
    if _prefix_cache["names"] != names:
        _prefix_cache.update(names=names, length=shared_prefix(names))
    return _prefix_cache["length"]


class ZHANGCALIB_UL_photos(UIList):
    """Photo rows: include checkbox, the name (its middle elided when the row is short, so the part that
    tells the photos apart stays; the whole path in its tooltip), the status (points, why not, or the
    RMS), and an eye that looks through the photo's camera once the scene is built."""

    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index):
        row = layout.row(align=True)
        row.prop(item, "include", text="")
        name = row_name(data, item)
        status_icon, status = photo_status(item, flagged_names(data))
        has_camera = item.view_name in view_cameras(data.name)
        scale = text.ui_scale(context)
        pad = 2 * text.LABEL_PAD_PX * scale
        row_px = text.content_px(context) - (SIDE_COLUMN_PX + CHECKBOX_PX) * scale
        right_px = (text.text_px(context, status) + pad if status else 0) + (EYE_PX * scale if has_camera else 0)
        # The name gets what the status and the eye leave: a row shares its width out evenly otherwise.
        share = min(0.9, max(0.45, 1 - right_px / row_px))
        icon_px = text.ICON_PX * scale if status_icon != "NONE" else 0
        # An unembossed button pads its text more than a label does: twice a label's pad keeps Blender from
        # cutting the end off a name that was already elided to fit.
        room = share * row_px - icon_px - 2 * pad
        shown = text.elide(context, name, room, _shared_prefix_of_rows(data))
        text.FIT_LOG.append((shown, text.text_px(context, shown), room))
        text.ROW_LOG.append(shown)
        split = row.split(factor=share, align=True)
        left = split.row(align=True)
        left.alignment = "LEFT"
        # A button, not a label, for its tooltip (the whole path); a click makes the row active.
        op = left.operator("zhangcalib.photo_row", text=shown, icon=status_icon, emboss=False)
        op.index = index
        right = split.row(align=True)
        right.alignment = "RIGHT"
        right.label(text=status)
        if has_camera:
            op = right.operator("zhangcalib.look_through", text="", icon="HIDE_OFF", emboss=False)
            op.view_name = item.view_name


def draw_clip_source(layout, context, settings) -> None:
    """The clip being calibrated: which one, which of its frames Detect reads, and what it chose."""
    box = layout.column()
    box.prop(settings, "clip", icon="FILE_MOVIE")
    box.prop(settings, "max_frames")
    scene = context.scene
    if settings.clip is not None:
        shown = clip_timing(settings.clip).numbers_shown(scene.frame_start, scene.frame_end)
        if shown is None:
            text.wrap(box, context, f"The clip shows none of its frames in the scene's frame range "
                      f"{scene.frame_start}-{scene.frame_end}", icon="ERROR")
        else:
            text.wrap(box, context, f"Detect reads frames {shown[0]}-{shown[1]} (scene frames "
                      f"{scene.frame_start}-{scene.frame_end})")
    if settings.clip_summary:
        text.wrap(box, context, settings.clip_summary, icon="INFO")
    box.operator("zhangcalib.use_photos", icon="IMAGE_DATA")


class ZHANGCALIB_PT_photos(SidebarPanel, Panel):
    bl_label = "Photos"
    bl_parent_id = "ZHANGCALIB_PT_main"

    def draw(self, context):
        settings = context.scene.zhang_calib
        layout = self.layout
        clip_mode = settings.source == "CLIP"
        if clip_mode:
            draw_clip_source(layout, context, settings)
        else:
            layout.operator("zhangcalib.use_active_clip", icon="FILE_MOVIE")
        row = layout.row()
        row.template_list("ZHANGCALIB_UL_photos", "", settings, "photos", settings, "photos_index", rows=5)
        side = row.column(align=True)
        side.operator("zhangcalib.add_photos", icon="ADD", text="")
        if not clip_mode:  # a clip's frames are chosen by Detect, not added or removed by hand
            side.operator("zhangcalib.remove_photo", icon="REMOVE", text="")
        side.separator()
        side.operator("zhangcalib.sort_photos", icon="SORTSIZE", text="")
        side.operator("zhangcalib.exclude_worst", icon="ERROR", text="")
        side.operator("zhangcalib.clear_photos", icon="TRASH", text="")
        if 0 <= settings.photos_index < len(settings.photos):
            photo = settings.photos[settings.photos_index]
            status_icon, status = photo_status(photo, flagged_names(settings))
            detail = panel_words(photo.message) if photo.message and photo.rms_px < 0 else status
            name = photo.view_name or bpy.path.basename(photo.filepath)
            # A name longer than the line is elided in its middle, as in the rows: wrapping cannot break it.
            name = text.elide(context, name, text.room_px(context, icon=True) - text.text_px(context, ":"),
                              _shared_prefix_of_rows(settings))
            text.wrap(layout, context, f"{name}: {detail}" if detail else name,
                      icon=status_icon if status_icon != "NONE" else "IMAGE_DATA")
        row = layout.row(align=True)
        row.operator("zhangcalib.look_through", icon="HIDE_OFF").view_name = ""
        row.operator("zhangcalib.show_detection", icon="IMAGE_ZDEPTH")
        if settings.looking_through:
            layout.operator("zhangcalib.stop_look_through", icon="HIDE_ON")
        included = sum(p.include for p in settings.photos)
        unit = "frames" if clip_mode else "photos"
        text.label(layout, context, f"{included} of {len(settings.photos)} {unit} included")
        for note in filter(None, settings.detect_messages.split("\n")):
            text.wrap(layout, context, panel_words(note[:1].upper() + note[1:]), icon="INFO")


CLASSES = (ZHANGCALIB_UL_photos, ZHANGCALIB_PT_photos)
