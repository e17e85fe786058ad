"""One camera that jumps from view to view, a keyframe per photo, for scrubbing through the views."""
from __future__ import annotations

import bpy
from mathutils import Matrix

from ...core.tools.blender_camera import BlenderCameraSettings, matrix_world_from_pose
from ...core.types import Calibration
from . import ownership
from .cameras import ensure_camera_data, fill_camera_data

ROLE = "animated"


def _fcurves(action):
    """The action's F-curves in 4.2 (action.fcurves) and in 4.4+ layered actions (channel bags)."""
    curves = list(getattr(action, "fcurves", []) or [])
    for layer in getattr(action, "layers", []):
        for strip in layer.strips:
            for bag in getattr(strip, "channelbags", []):
                curves.extend(bag.fcurves)
    return curves


def build_animated_camera(collection, owner: str, cal: Calibration, frames: dict[str, int],
                          settings: BlenderCameraSettings, clip=None) -> bpy.types.Object:
    """The camera `<owner> views`, keyed at `frames[view name]` with each view's pose.

    Keys are CONSTANT: between two photos the camera holds the earlier pose (the photos are not a
    continuous shot, so interpolating would show poses nobody photographed). With `clip`, the camera's
    background is the movie clip, undistorted by the clip's camera, so it lines up with the CG board.
    """
    name = f"{owner} views"
    cam = ensure_camera_data(owner, ROLE, name)
    fill_camera_data(cam, settings)
    cam.background_images.clear()
    if clip is not None:
        background = cam.background_images.new()
        background.source = "MOVIE_CLIP"
        background.clip = clip
        background.clip_user.use_render_undistorted = True
        background.frame_method = "STRETCH"
        background.alpha = 1.0  # the plate as shot, as the view cameras show their photos
        cam.show_background_images = True
    obj = ownership.ensure_object(collection, owner, ROLE, name, cam)
    obj.animation_data_clear()
    obj.rotation_mode = "QUATERNION"
    for view in cal.views:
        obj.matrix_world = Matrix(matrix_world_from_pose(view.rvec, view.tvec).tolist())
        frame = frames[view.name]
        obj.keyframe_insert("location", frame=frame)
        obj.keyframe_insert("rotation_quaternion", frame=frame)
    if obj.animation_data and obj.animation_data.action:
        for curve in _fcurves(obj.animation_data.action):
            for key in curve.keyframe_points:
                key.interpolation = "CONSTANT"
    return obj
