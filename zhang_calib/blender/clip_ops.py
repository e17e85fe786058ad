"""Set any movie clip's tracking camera from a calibration, so a shot is tracked and solved with the
lens fixed (match-movers calibrate once, then solve with refinement off).

The intrinsics are carried to the clip's resolution by core/lens/resolution.py (a proxy is scaled; a
different shape needs the crop the video mode uses) and written in the best of the clip's lens models
the panel allows, as Build Scene does (blender/scene/clip_lens.py, movie_clip.py).
"""
from __future__ import annotations

import bpy
from bpy.props import StringProperty
from bpy.types import Operator

from ..core.errors import InputError
from ..core.lens.projection import has_skew
from ..core.lens.resolution import calibration_for_resolution
from . import result_store
from .polls import has_result
from .scene.clip_lens import CLIP_MODELS, choose_clip_lens
from .scene.movie_clip import apply_clip_camera
from .reporting import reports_errors

#: Solver refinement switches (4.2-5.0 names); all turned off so the solve keeps our intrinsics.
REFINE_FLAGS = (
    "refine_intrinsics_focal_length",
    "refine_intrinsics_principal_point",
    "refine_intrinsics_radial_distortion",
    "refine_intrinsics_tangential_distortion",
)


def set_clip_camera(clip, cal, sensor_mm: float, crop=None, allowed=CLIP_MODELS) -> str:
    """Write `cal` into `clip.tracking.camera`, at the clip's resolution, in the best `allowed` lens
    model; returns a one-line report, which says what that model loses.

    Raises:
        InputError: the clip has no frames on disk, its shape differs without a crop, or the
            calibration has skew (Blender's clip cannot show it).
    """
    size = tuple(int(v) for v in clip.size)
    if size[0] < 1 or size[1] < 1:
        raise InputError(f"the clip {clip.name!r} has no readable frames (size {size[0]}x{size[1]}); check its file path")
    scaled = calibration_for_resolution(cal, size, crop)
    if has_skew(scaled.K):
        raise InputError("the calibration has skew, which Blender's movie clip cannot show; calibrate with skew fixed to 0")
    choice = choose_clip_lens(scaled, allowed, sensor_mm)
    apply_clip_camera(clip, choice.settings, choice.lens_note)
    settings = clip.tracking.settings
    for flag in REFINE_FLAGS:
        if hasattr(settings, flag):
            setattr(settings, flag, False)
    if hasattr(settings, "refine_intrinsics"):  # older API: one enum
        settings.refine_intrinsics = "NONE"
    note = "" if size == tuple(cal.image_size) else (
        f" (scaled from {cal.image_size[0]}x{cal.image_size[1]}{' with the crop' if crop else ''})")
    return f"{clip.name}: fx {scaled.fx:.2f} px at {size[0]}x{size[1]}{note}; {choice.summary}; solver refinement off"


def _target_clip(context, name: str):
    if name:
        clip = bpy.data.movieclips.get(name)
        if clip is None:
            raise InputError(f"there is no movie clip named {name!r}")
        return clip
    clip = getattr(context, "edit_movieclip", None) or getattr(getattr(context, "space_data", None), "clip", None)
    clip = clip or context.scene.zhang_calib_deliver.clip
    if clip is None:
        raise InputError("choose a movie clip first (in the Movie Clip Editor, or the Clip field in the panel)")
    return clip


class ZHANGCALIB_OT_set_clip_camera(Operator):
    """Set the movie clip's tracking camera (focal length, principal point, pixel aspect, distortion)
    from the calibration, scaled to the clip's resolution, and turn solver refinement off"""

    bl_idname = "zhangcalib.set_clip_camera"
    bl_label = "Set Clip Camera"
    bl_options = {"REGISTER", "UNDO"}

    clip: StringProperty(name="Clip", description="The clip's name; empty means the clip being edited")

    @classmethod
    def poll(cls, context):
        return has_result(context)

    @reports_errors
    def execute(self, context):
        scene = context.scene
        deliver = scene.zhang_calib_deliver
        clip = _target_clip(context, self.clip)
        cal, _ = result_store.load_result(scene.zhang_calib.name)
        message = set_clip_camera(clip, cal, scene.zhang_calib.sensor_width, deliver.crop(),
                                  scene.zhang_calib.clip_models)
        self.report({"INFO"}, message)
        return {"FINISHED"}


CLASSES = (ZHANGCALIB_OT_set_clip_camera,)
