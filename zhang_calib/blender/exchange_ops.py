"""Import a calibration file (ours or OpenCV's) so Build Scene works without photos, export it for
other tools, write ST maps, and set up the exact ST-map compositor path.

All of them work on the calibration stored in the .blend under the panel's name (result_store), which
Calibrate writes and Import writes too.
"""
from __future__ import annotations

import os

from bpy.props import StringProperty
from bpy.types import Operator, Panel
from bpy_extras.io_utils import ExportHelper, ImportHelper

from ..core.errors import CalibrationError, InputError
from ..core.stmap import build_stmap
from . import result_store
from .scene.stmap_images import save_exr
from .scene.stmap_nodes import build_stmap_compositor
from .reporting import reports_errors

_SUFFIX = {"opencv-yaml": ".yaml", "opencv-json": ".json", "json": ".json", "text": ".txt"}


def _stored(context):
    cal, photos = result_store.load_result(context.scene.zhang_calib.name)
    return cal, photos


def _has_result(context) -> bool:
    scene = context.scene
    return scene is not None and hasattr(scene, "zhang_calib") and result_store.has_result(scene.zhang_calib.name)


class ZHANGCALIB_OT_import_calibration(Operator, ImportHelper):
    """Load a calibration (zhang_calib JSON, or OpenCV YAML/JSON/XML) so Build Scene, the clip camera and the ST maps work without photos"""

    bl_idname = "zhangcalib.import_calibration"
    bl_label = "Import Calibration"
    bl_options = {"REGISTER", "UNDO"}

    filter_glob: StringProperty(default="*.json;*.yaml;*.yml;*.xml", options={"HIDDEN"})

    @reports_errors
    def execute(self, context):
        from ..exchange.load import load_any

        settings = context.scene.zhang_calib
        cal = load_any(self.filepath)
        # Keep the photo paths of an earlier result of the same name only if its views match.
        photos = {}
        if result_store.has_result(settings.name):
            try:
                _, old_photos = result_store.load_result(settings.name)
                photos = {v.name: old_photos[v.name] for v in cal.views if v.name in old_photos}
            except CalibrationError:
                photos = {}
        result_store.store_result(settings.name, cal, photos)
        self.report({"INFO"}, f"imported {os.path.basename(self.filepath)} as {settings.name!r}: "
                              f"{cal.image_size[0]}x{cal.image_size[1]}, fx {cal.fx:.2f} px, model {cal.model}")
        return {"FINISHED"}


class ZHANGCALIB_OT_export_calibration(Operator, ExportHelper):
    """Write the calibration for other tools: OpenCV YAML/JSON (cv2.FileStorage), our JSON, or a text summary"""

    bl_idname = "zhangcalib.export_calibration"
    bl_label = "Export Calibration"

    filename_ext = ".yaml"
    filter_glob: StringProperty(default="*.yaml;*.yml;*.json;*.txt", options={"HIDDEN"})

    @classmethod
    def poll(cls, context):
        return _has_result(context)

    def invoke(self, context, event):
        self.filename_ext = _SUFFIX[context.scene.zhang_calib_deliver.export_format]
        return ExportHelper.invoke(self, context, event)

    @reports_errors
    def execute(self, context):
        from ..exchange.load import save_as

        fmt = context.scene.zhang_calib_deliver.export_format
        path = self.filepath
        if not path.lower().endswith(_SUFFIX[fmt]) and not (fmt == "opencv-yaml" and path.lower().endswith(".yml")):
            path = os.path.splitext(path)[0] + _SUFFIX[fmt]
        cal, _ = _stored(context)
        save_as(cal, path, fmt)
        self.report({"INFO"}, f"wrote {path}")
        return {"FINISHED"}


class ZHANGCALIB_OT_export_stmap(Operator, ExportHelper):
    """Write an ST map (32-bit float EXR, Nuke/Fusion STMap convention) for the calibration"""

    bl_idname = "zhangcalib.export_stmap"
    bl_label = "Export ST Map"

    filename_ext = ".exr"
    filter_glob: StringProperty(default="*.exr", options={"HIDDEN"})

    @classmethod
    def poll(cls, context):
        return _has_result(context)

    @reports_errors
    def execute(self, context):
        deliver = context.scene.zhang_calib_deliver
        cal, _ = _stored(context)
        stmap = build_stmap(cal, deliver.direction, deliver.overscan_value())
        save_exr(self.filepath, stmap.rgba())
        cam = stmap.camera
        self.report({"INFO"}, f"wrote {self.filepath}: {deliver.direction}, {stmap.output_size[0]}x"
                              f"{stmap.output_size[1]}, render {cam.size[0]}x{cam.size[1]} "
                              f"(overscan {cam.scale_x:.4f}), valid {100 * stmap.valid_fraction:.1f}%")
        return {"FINISHED"}


class ZHANGCALIB_OT_stmap_compositor(Operator):
    """Apply the lens exactly in the compositor with an ST map and Map UV (Blender's Movie Distortion node is off by pixels from 4.4 on)"""

    bl_idname = "zhangcalib.stmap_compositor"
    bl_label = "Exact Distortion (ST Map)"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return _has_result(context)

    @reports_errors
    def execute(self, context):
        scene = context.scene
        deliver = scene.zhang_calib_deliver
        cal, _ = _stored(context)
        stmap = build_stmap(cal, deliver.direction, deliver.overscan_value())
        source = None
        if deliver.direction == "undistort":
            source = deliver.clip
            if source is None:
                raise InputError("undistorting needs the plate: choose its movie clip in the panel")
        build_stmap_compositor(scene, scene.zhang_calib.name, stmap, source)
        cam = stmap.camera
        if deliver.direction == "redistort":
            self.report({"INFO"}, f"render the CG at {cam.size[0]}x{cam.size[1]} (overscan "
                                  f"{cam.scale_x:.4f}: sensor x{cam.scale_x:.4f}, lens kept, shift / "
                                  f"{cam.scale_x:.4f}); the map returns the {stmap.output_size[0]}x"
                                  f"{stmap.output_size[1]} plate")
        else:
            self.report({"INFO"}, f"undistorted plate: {stmap.output_size[0]}x{stmap.output_size[1]}")
        return {"FINISHED"}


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
        layout.operator(ZHANGCALIB_OT_import_calibration.bl_idname, icon="IMPORT")
        box = layout.box()
        box.label(text="ST maps", icon="IMAGE_DATA")
        box.prop(deliver, "direction", expand=True)
        row = box.row(align=True)
        row.prop(deliver, "overscan_auto", text="Auto overscan")
        sub = row.row(align=True)
        sub.enabled = not deliver.overscan_auto
        sub.prop(deliver, "overscan", text="")
        if deliver.direction == "undistort":
            box.prop(deliver, "clip", text="Plate")
        box.operator(ZHANGCALIB_OT_export_stmap.bl_idname, icon="EXPORT")
        box.operator(ZHANGCALIB_OT_stmap_compositor.bl_idname, icon="NODE_COMPOSITING")
        box = layout.box()
        box.label(text="Calibration file", icon="FILE_TEXT")
        box.prop(deliver, "export_format", text="")
        box.operator(ZHANGCALIB_OT_export_calibration.bl_idname, icon="EXPORT")


CLASSES = (
    ZHANGCALIB_OT_import_calibration,
    ZHANGCALIB_OT_export_calibration,
    ZHANGCALIB_OT_export_stmap,
    ZHANGCALIB_OT_stmap_compositor,
    ZHANGCALIB_PT_deliver,
)
