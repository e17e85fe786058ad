"""Lens Library: a lens that changes, from a library file: its stations and range, the lens at one
setting as the current calibration, and Build Shot for a camera whose focal length is animated."""
from __future__ import annotations

from bpy.types import Panel

from . import text
from .common import SidebarPanel


def _summary(path: str) -> str | None:
    """'5 stations, 18-55 mm, brown' for the panel, or None when the file cannot be read."""
    import bpy

    from ...core.errors import CalibrationError
    from ...core.library.record import load_library

    try:
        library = load_library(bpy.path.abspath(path))
    except CalibrationError:
        return None
    grid = library.grid()
    zoom = f"{grid.zooms[0]:g}-{grid.zooms[-1]:g} mm" if grid.varies_zoom else f"{grid.zooms[0]:g} mm"
    return f"{len(library.stations)} stations, {zoom}, {library.model}"


class ZHANGCALIB_PT_library(SidebarPanel, Panel):
    """A lens library under the 3D view's Camera Calibration panel."""

    bl_label = "Lens Library"
    bl_parent_id = "ZHANGCALIB_PT_main"
    bl_options = {"DEFAULT_CLOSED"}

    @classmethod
    def poll(cls, context):
        return super().poll(context) and hasattr(context.scene, "zhang_calib_library")

    def draw(self, context):
        props = context.scene.zhang_calib_library
        layout = self.layout
        layout.prop(props, "path", text="")
        if not props.path:
            text.wrap(layout, context, "Build one with `python -m zhang_calib library build` (docs/library.md)", icon="INFO")
            return
        summary = _summary(props.path)
        text.wrap(layout, context, summary or "Not a lens library this version reads", icon="INFO" if summary else "ERROR")
        box = layout.box()
        box.prop(props, "focal_mm")
        box.prop(props, "focus_m")
        box.operator("zhangcalib.library_at", icon="CAMERA_DATA")
        box = layout.box()
        box.prop(props, "camera")
        box.prop(props, "clip")
        box.operator("zhangcalib.library_shot", icon="KEYFRAME")


CLASSES = (ZHANGCALIB_PT_library,)
