"""Where the photo list comes from: photos the user adds, or a movie clip's chosen frames.

One calibration has one source. Use Active Clip makes the list the clip's (Detect fills it with the
frames it chooses, each shown by its still); Add Photos, or Use Photos, makes it a photo list again.
"""
from __future__ import annotations

from bpy.types import Operator

from ..core.errors import InputError
from .active_clip import active_clip, clip_timing
from .polls import scene_idle
from .reporting import reports_errors


def use_photos(settings) -> None:
    """Make the list a photo list again: a clip's frames leave it (their stills stay in the cache)."""
    if settings.source == "CLIP":
        settings.photos.clear()
        settings.source = "PHOTOS"
        settings.clip_summary = ""


def replace_message(settings, clip) -> str:
    """What Use Active Clip's confirmation says: the photo list is replaced by the clip's frames."""
    count = len(settings.photos)
    calibrated = " (and what was detected in them)" if any(p.view_name for p in settings.photos) else ""
    name = f"{clip.name!r}" if clip is not None else "the clip"
    return (f"The {count} photo{'s' if count != 1 else ''} in the list{calibrated} will be replaced by the frames "
            f"Detect chooses from {name}; the files stay on disk")


class ZHANGCALIB_OT_use_active_clip(Operator):
    """Calibrate from the active movie clip: Detect reads its frames over the scene's frame range and chooses
    the frames to calibrate on (they replace the photo list)"""

    bl_idname = "zhangcalib.use_active_clip"
    bl_label = "Use Active Clip"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        if not scene_idle(context):
            return False
        if active_clip(context) is None:
            cls.poll_message_set("Open a movie clip in the Movie Clip Editor first (or set the scene's active clip)")
            return False
        return True

    def invoke(self, context, event):
        settings = context.scene.zhang_calib
        if settings.source == "PHOTOS" and len(settings.photos):
            return context.window_manager.invoke_confirm(
                self, event, title="Use Active Clip", message=replace_message(settings, active_clip(context)),
                confirm_text="Replace the Photos", icon="WARNING")
        return self.execute(context)

    @reports_errors
    def execute(self, context):
        clip = active_clip(context)
        if clip is None:
            raise InputError("no movie clip: open one in the Movie Clip Editor, or set the scene's active clip")
        settings, scene = context.scene.zhang_calib, context.scene
        shown = clip_timing(clip).numbers_shown(scene.frame_start, scene.frame_end)
        settings.photos.clear()
        settings.source, settings.clip, settings.clip_summary = "CLIP", clip, ""
        if shown is None:
            self.report({"WARNING"}, f"{clip.name} shows none of its frames in the scene's frame range "
                                     f"{scene.frame_start}-{scene.frame_end}; set the range over the shot of the board")
        else:
            self.report({"INFO"}, f"{clip.name}: Detect reads its frames {shown[0]}-{shown[1]} (scene frames "
                                  f"{scene.frame_start}-{scene.frame_end}) and chooses up to {settings.max_frames}")
        return {"FINISHED"}


class ZHANGCALIB_OT_use_photos(Operator):
    """Calibrate from photos again: the clip's frames leave the photo list"""

    bl_idname = "zhangcalib.use_photos"
    bl_label = "Use Photos"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return scene_idle(context) and context.scene.zhang_calib.source == "CLIP"

    def execute(self, context):
        use_photos(context.scene.zhang_calib)
        return {"FINISHED"}


CLASSES = (ZHANGCALIB_OT_use_active_clip, ZHANGCALIB_OT_use_photos)
