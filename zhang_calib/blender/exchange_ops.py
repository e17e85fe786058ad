"""Import a calibration file so Build Scene works without photos, export it for other tools in every
format of exchange/formats.py (the command line's one table), write ST maps, and set up the exact
ST-map compositor path.

All of them work on the calibration stored in the .blend under the panel's name (result_store), which
Calibrate writes and Import writes too.
"""
from __future__ import annotations

import os

import bpy
from bpy.props import BoolProperty, StringProperty
from bpy.types import Operator
from bpy_extras.io_utils import ExportHelper, ImportHelper

from ..core.errors import CalibrationError, InputError
from ..core.tools.stmap import build_stmap
from ..exchange.formats import FORMATS
from . import result_store
from .deliver_properties import chosen_format
from .polls import has_result
from .scene.clip_lens import trusted_region
from .scene.colour import plate_warning
from .scene.stmap_images import save_exr
from .scene.stmap_nodes import build_stmap_compositor
from .reporting import reports_errors

#: Every suffix a format reads back, for the import file browser.
IMPORT_GLOB = ";".join(sorted({f"*{suffix}" for f in FORMATS.values() if f.reader for suffix in f.suffixes}))


def _stored(context):
    cal, photos = result_store.load_result(context.scene.zhang_calib.name)
    return cal, photos


def export_calibration(context, path: str) -> list:
    """Write the stored calibration in the panel's export format to `path`; returns the files written."""
    from ..exchange.formats import ExportOptions, save

    fmt = chosen_format(context)
    cal, _ = _stored(context)
    options = ExportOptions(sensor_mm=context.scene.zhang_calib.sensor_width, region=trusted_region(cal))
    return save(cal, path, fmt.name, options)[1]


class ZHANGCALIB_OT_import_calibration(Operator, ImportHelper):
    """Load a calibration (zhang_calib JSON, OpenCV YAML/JSON/XML, a Nuke script, a 3DE lens file, a COLMAP cameras.txt) so Build Scene, the clip camera and the ST maps work without photos"""

    bl_idname = "zhangcalib.import_calibration"
    bl_label = "Import Calibration"
    bl_options = {"REGISTER", "UNDO"}

    filter_glob: StringProperty(default=IMPORT_GLOB, options={"HIDDEN"})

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
    """Write the calibration in the format chosen in the panel (the same formats as the command line's export)"""

    bl_idname = "zhangcalib.export_calibration"
    bl_label = "Export Calibration"

    filename_ext = ".json"
    filter_glob: StringProperty(default="*.json", options={"HIDDEN"})

    @classmethod
    def poll(cls, context):
        return has_result(context) and not chosen_format(context).is_folder

    def invoke(self, context, event):
        fmt = chosen_format(context)
        self.filename_ext = fmt.suffixes[0]
        self.filter_glob = ";".join(f"*{s}" for s in fmt.suffixes)
        return ExportHelper.invoke(self, context, event)

    @reports_errors
    def execute(self, context):
        fmt = chosen_format(context)
        path = self.filepath
        if os.path.splitext(path)[1].lower() not in fmt.suffixes:
            path = os.path.splitext(path)[0] + fmt.suffixes[0]
        written = export_calibration(context, path)
        self.report({"INFO"}, f"wrote {', '.join(str(p) for p in written)} ({fmt.label})")
        return {"FINISHED"}


class ZHANGCALIB_OT_export_calibration_folder(Operator):
    """Write the calibration as a folder (COLMAP's text model: cameras.txt, images.txt, points3D.txt); choose or make the folder"""

    bl_idname = "zhangcalib.export_calibration_folder"
    bl_label = "Export to Folder"

    directory: StringProperty(subtype="DIR_PATH")
    filter_folder: BoolProperty(default=True, options={"HIDDEN", "SKIP_SAVE"})

    @classmethod
    def poll(cls, context):
        return has_result(context) and chosen_format(context).is_folder

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    @reports_errors
    def execute(self, context):
        if not self.directory:
            raise InputError("choose the folder to write the model into")
        written = export_calibration(context, bpy.path.abspath(self.directory).rstrip("/\\") or "/")
        fmt = chosen_format(context)
        self.report({"INFO"}, f"wrote {', '.join(os.path.basename(str(p)) for p in written)} into "
                              f"{self.directory} ({fmt.label})")
        return {"FINISHED"}


class ZHANGCALIB_OT_export_stmap(Operator, ExportHelper):
    """Write an ST map (32-bit float EXR, Nuke/Fusion STMap convention) for the calibration"""

    bl_idname = "zhangcalib.export_stmap"
    bl_label = "Export ST Map"

    filename_ext = ".exr"
    filter_glob: StringProperty(default="*.exr", options={"HIDDEN"})

    @classmethod
    def poll(cls, context):
        return has_result(context)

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
        return has_result(context)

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
        warning = plate_warning(scene)
        if warning:
            self.report({"WARNING"}, warning)
        cam = stmap.camera
        if deliver.direction == "redistort":
            self.report({"INFO"}, f"render the CG at {cam.size[0]}x{cam.size[1]} (overscan "
                                  f"{cam.scale_x:.4f}: sensor x{cam.scale_x:.4f}, lens kept, shift / "
                                  f"{cam.scale_x:.4f}); the map returns the {stmap.output_size[0]}x"
                                  f"{stmap.output_size[1]} plate")
        else:
            self.report({"INFO"}, f"undistorted plate: {stmap.output_size[0]}x{stmap.output_size[1]}")
        return {"FINISHED"}


CLASSES = (
    ZHANGCALIB_OT_import_calibration,
    ZHANGCALIB_OT_export_calibration,
    ZHANGCALIB_OT_export_calibration_folder,
    ZHANGCALIB_OT_export_stmap,
    ZHANGCALIB_OT_stmap_compositor,
)
