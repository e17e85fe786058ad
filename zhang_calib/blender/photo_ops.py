"""Adding, removing and sorting photos, and loading a board.json into the pattern settings."""
from __future__ import annotations

import os

import bpy
from bpy.props import BoolProperty, CollectionProperty, IntProperty, StringProperty
from bpy.types import Operator, OperatorFileListElement

from ..core.trust.advice import VIEW_RMS_FACTOR, flagged_views
from ..core.errors import InputError
from ..core.patterns import load_board_json
from . import result_store, settings_bridge
from .polls import has_active_photo
from .reporting import reports_errors
from .source_ops import use_photos
from .wording import panel_words


class ZHANGCALIB_OT_add_photos(Operator):
    """Add photos of the pattern: the selected ones, or the whole folder when none is selected"""

    bl_idname = "zhangcalib.add_photos"
    bl_label = "Add Photos"
    bl_options = {"REGISTER", "UNDO"}

    # No `filepath` property: Blender pre-fills that with the .blend's own name, which then read as
    # a selected file.
    directory: StringProperty(subtype="DIR_PATH")
    files: CollectionProperty(type=OperatorFileListElement)
    whole_folder: BoolProperty(name="Whole folder", default=False,
                               description="Add every photo in the folder, not only the selected ones")
    filter_image: BoolProperty(default=True, options={"HIDDEN", "SKIP_SAVE"})
    filter_folder: BoolProperty(default=True, options={"HIDDEN", "SKIP_SAVE"})

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    @reports_errors
    def execute(self, context):
        settings = context.scene.zhang_calib
        directory = bpy.path.abspath(self.directory) if self.directory else ""
        names = [f.name for f in self.files if f.name]
        chosen = [n for n in names if settings_bridge.is_photo_name(n)]
        skipped = [n for n in names if n not in chosen]
        if self.whole_folder or not chosen:
            if not directory:
                raise InputError("choose a folder of photos, or some photos in it")
            paths = settings_bridge.photos_in_folder(directory)
        else:
            paths = [os.path.join(directory, n) for n in sorted(chosen, key=settings_bridge.natural_key)]
            missing = [p for p in paths if not os.path.isfile(p)]
            if missing:
                raise InputError(f"{missing[0]} is not a file")
        use_photos(settings)  # one calibration, one source: photos replace a clip's frames
        added = settings_bridge.add_photos(settings, paths)
        note = f" (not photos, skipped: {', '.join(skipped)})" if skipped and not self.whole_folder else ""
        self.report({"INFO"}, f"added {added} photo(s); {len(settings.photos)} in the list{note}")
        return {"FINISHED"}


class ZHANGCALIB_OT_photo_row(Operator):
    """A photo's name in the list: a click makes its row the active one"""

    bl_idname = "zhangcalib.photo_row"
    bl_label = "Photo"
    bl_options = {"REGISTER", "UNDO", "INTERNAL"}

    index: IntProperty(name="Row", default=-1, options={"SKIP_SAVE"})

    @classmethod
    def description(cls, context, properties):
        """The row's tooltip: the photo's whole path, and why it was not used when it was not."""
        photos = context.scene.zhang_calib.photos
        if not 0 <= properties.index < len(photos):
            return cls.__doc__
        photo = photos[properties.index]
        reason = f"\n{panel_words(photo.message)}" if photo.message and photo.rms_px < 0 else ""
        return settings_bridge.photo_path(photo) + reason

    def execute(self, context):
        settings = context.scene.zhang_calib
        if not 0 <= self.index < len(settings.photos):
            return {"CANCELLED"}
        settings.photos_index = self.index
        return {"FINISHED"}


class ZHANGCALIB_OT_remove_photo(Operator):
    """Remove the active photo from the list (the file stays on disk)"""

    bl_idname = "zhangcalib.remove_photo"
    bl_label = "Remove Photo"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return has_active_photo(context)

    def execute(self, context):
        settings = context.scene.zhang_calib
        settings.photos.remove(settings.photos_index)
        settings.photos_index = min(settings.photos_index, len(settings.photos) - 1)
        return {"FINISHED"}


class ZHANGCALIB_OT_clear_photos(Operator):
    """Empty the photo list (the files stay on disk)"""

    bl_idname = "zhangcalib.clear_photos"
    bl_label = "Clear Photos"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        context.scene.zhang_calib.photos.clear()
        return {"FINISHED"}


class ZHANGCALIB_OT_sort_photos(Operator):
    """Sort the photos, worst per-view RMS first (photos without one go last)"""

    bl_idname = "zhangcalib.sort_photos"
    bl_label = "Sort by RMS"
    bl_options = {"REGISTER", "UNDO"}

    by_name: BoolProperty(name="By name", default=False, description="Sort by file name instead")

    def execute(self, context):
        photos = context.scene.zhang_calib.photos
        if self.by_name:
            keys = [settings_bridge.natural_key(os.path.basename(p.filepath)) for p in photos]
        else:
            keys = [-p.rms_px if p.rms_px >= 0 else float("inf") for p in photos]
        settings_bridge.reorder(photos, keys)
        return {"FINISHED"}


class ZHANGCALIB_OT_exclude_worst(Operator):
    """Untick the photos the calibration flags (core/advice.flagged_views, the command line's rule too)."""

    bl_idname = "zhangcalib.exclude_worst"
    bl_description = (f"Untick the photos whose RMS is over {VIEW_RMS_FACTOR:g} times the median (the views the "
                      "calibration flags); then calibrate again")
    bl_label = "Exclude Worst"
    bl_options = {"REGISTER", "UNDO"}

    @reports_errors
    def execute(self, context):
        settings = context.scene.zhang_calib
        if not result_store.has_result(settings.name):
            self.report({"WARNING"}, "calibrate first")
            return {"CANCELLED"}
        cal, _ = result_store.load_result(settings.name)
        if len(cal.views) < 3:
            self.report({"WARNING"}, "calibrate at least 3 photos first")
            return {"CANCELLED"}
        names = {v.name for v in flagged_views(cal)}
        flagged = [p for p in settings.photos if p.include and p.view_name in names]
        for photo in flagged:
            photo.include = False
        self.report({"INFO"}, f"excluded {len(flagged)} photo(s) over {VIEW_RMS_FACTOR:g} times the median RMS"
                              + (f": {', '.join(p.view_name for p in flagged)}" if flagged else ""))
        return {"FINISHED"}


class ZHANGCALIB_OT_load_board(Operator):
    """Read the pattern settings from a board.json written by the pattern generator"""

    bl_idname = "zhangcalib.load_board"
    bl_label = "Load board.json"
    bl_options = {"REGISTER", "UNDO"}

    filepath: StringProperty(subtype="FILE_PATH")
    filter_glob: StringProperty(default="*.json", options={"HIDDEN"})

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    @reports_errors
    def execute(self, context):
        spec = load_board_json(bpy.path.abspath(self.filepath))
        settings_bridge.apply_board_spec(context.scene.zhang_calib, spec)
        self.report({"INFO"}, f"pattern: {spec.describe()}")
        return {"FINISHED"}


CLASSES = (
    ZHANGCALIB_OT_add_photos,
    ZHANGCALIB_OT_photo_row,
    ZHANGCALIB_OT_remove_photo,
    ZHANGCALIB_OT_clear_photos,
    ZHANGCALIB_OT_sort_photos,
    ZHANGCALIB_OT_exclude_worst,
    ZHANGCALIB_OT_load_board,
)
