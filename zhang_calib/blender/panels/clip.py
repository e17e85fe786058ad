"""The clip-camera controls, in the Movie Clip Editor's sidebar and under the 3D view's panel."""
from __future__ import annotations

from bpy.types import Panel

from .. import result_store
from . import text
from .common import SidebarPanel


def draw_clip_settings(layout, context) -> None:
    """The clip-camera controls, shared by the Movie Clip Editor and the 3D view panels."""
    deliver = context.scene.zhang_calib_deliver
    if context.space_data is None or context.space_data.type != "CLIP_EDITOR":
        layout.prop(deliver, "clip")
    layout.prop(deliver, "use_crop")
    if deliver.use_crop:
        column = layout.column(align=True)
        column.prop(deliver, "crop_x")
        column.prop(deliver, "crop_y")
        column.prop(deliver, "crop_width")
        column.prop(deliver, "crop_height")
    layout.operator("zhangcalib.set_clip_camera", icon="TRACKING")
    if not result_store.has_result(context.scene.zhang_calib.name):
        text.wrap(layout, context, "Calibrate or import a calibration first", icon="INFO")


class ZHANGCALIB_PT_clip_camera(Panel):
    """In the Movie Clip Editor's sidebar."""

    bl_label = "Lens from Calibration"
    bl_space_type = "CLIP_EDITOR"
    bl_region_type = "UI"
    bl_category = "Track"

    @classmethod
    def poll(cls, context):
        return context.scene is not None and hasattr(context.scene, "zhang_calib_deliver")

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.prop(context.scene.zhang_calib, "name", text="Result")
        draw_clip_settings(layout, context)


class ZHANGCALIB_PT_clip_camera_3d(SidebarPanel, Panel):
    """The same controls under the 3D view's Camera Calibration panel."""

    bl_label = "Movie Clip Camera"
    bl_parent_id = "ZHANGCALIB_PT_main"
    bl_options = {"DEFAULT_CLOSED"}

    @classmethod
    def poll(cls, context):
        return super().poll(context) and hasattr(context.scene, "zhang_calib_deliver")

    def draw(self, context):
        draw_clip_settings(self.layout, context)


CLASSES = (ZHANGCALIB_PT_clip_camera, ZHANGCALIB_PT_clip_camera_3d)
