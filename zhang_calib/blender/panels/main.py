"""The tab's main panel: the calibration's name, the four steps, the busy line and what to do next; once
built, what Build Scene said and what F12 gives, or that the scene shows an earlier calibration."""
from __future__ import annotations

from bpy.types import Panel

from ..scene.colour import plate_warning
from ..scene.compositor import output_source
from ..scene.overscan_render import find_render_scene, missing_frames
from ..wording import panel_words
from . import text
from .common import STALE_BUILD, SidebarPanel, built_collection, next_step


def draw_busy(layout, context, settings) -> None:
    """What runs in the background, on its own rows (beside a button it would be cut off), and how to stop it."""
    text.wrap(layout, context, settings.status_text or "Working...", icon="TIME")
    if not settings.rendering:  # Blender's render job stops with Esc in its own window
        layout.operator("zhangcalib.cancel_detection", icon="CANCEL")


def render_line(scene, owner: str) -> tuple[str, str] | None:
    """(icon, sentence): what F12 gives with the build's compositor, or None when our nodes do not
    drive its output (no overscan scene, or the user's own nodes)."""
    render_scene = find_render_scene(owner)
    if render_scene is None:
        return None
    source = output_source(scene, owner)
    if source == "plain":
        return "RENDER_STILL", ("F12 renders the CG undistorted; render the overscan frames for the CG bent like "
                                "the lens")
    if source != "exact":
        return None
    missing = missing_frames(render_scene)
    if missing:
        frames = ", ".join(map(str, missing[:4])) + (" ..." if len(missing) > 4 else "")
        return "ERROR", f"overscan frame(s) {frames} are missing: F12 gives an empty frame there until rendered"
    return "CHECKMARK", "F12 gives the CG bent like the lens, from the overscan frames: render them again after changing the CG"


def draw_build_box(layout, context, settings) -> None:
    """What the last Build Scene said, the colour management as it is now, and what F12 gives."""
    box = layout.box()
    indent = text.BOX_INDENT_PX
    text.label(box, context, "Build Scene said:", icon="SCENE_DATA", indent_px=indent)
    for line in filter(None, settings.build_messages.split("\n")):
        kind, _, message = line.partition(": ")
        message = panel_words(message)
        text.wrap(box, context, message[:1].upper() + message[1:], indent_px=indent,
                  icon="ERROR" if kind == "WARNING" else "DOT")
    colour = plate_warning(context.scene)  # as the scene is now: Standard View makes it go
    if colour:
        text.wrap(box, context, panel_words(colour[:1].upper() + colour[1:]), icon="ERROR", indent_px=indent)
        box.operator("zhangcalib.use_standard_view", icon="COLOR")
    line = render_line(context.scene, settings.name)
    if line is not None:
        icon, sentence = line
        text.wrap(box, context, sentence[:1].upper() + sentence[1:], icon=icon, indent_px=indent)
        box.operator("zhangcalib.render_overscan", icon="RENDER_ANIMATION")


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
            draw_busy(layout, context, settings)
        hint = next_step(context)
        if hint == STALE_BUILD:  # what Build Scene said was about the earlier calibration: not shown
            text.wrap(layout, context, hint, icon="ERROR")
            layout.operator("zhangcalib.build_scene", text="Rebuild", icon="FILE_REFRESH")
            return
        text.wrap(layout, context, hint, icon="INFO")
        if built_collection(settings.name) is not None:
            draw_build_box(layout, context, settings)


CLASSES = (ZHANGCALIB_PT_main,)
