"""A camera per photo: intrinsics from K, pose from the view's T_cam_board, the photo behind it."""
from __future__ import annotations

import os

import bpy
from mathutils import Matrix

from ...core.tools.blender_camera import BlenderCameraSettings, camera_from_intrinsics, matrix_world_from_pose
from ...core.types import Calibration, ViewResult
from . import ownership


def view_stem(view_name: str) -> str:
    """What a view's camera is called: its view name without the extension (`left01.jpg` -> `left01`,
    `b/left01.jpg` -> `b/left01`), so cameras of photos with one file name in two folders differ too;
    a clip's frame keeps its number (`shot.mp4#0120` -> `shot#0120`)."""
    clip, sep, frame = view_name.rpartition("#")
    if sep:
        return f"{os.path.splitext(clip)[0]}#{frame}"
    return os.path.splitext(view_name)[0]


def camera_settings(cal: Calibration, sensor_mm: float, fit: str) -> BlenderCameraSettings:
    return camera_from_intrinsics(cal.K, cal.image_size, sensor_mm, fit)


def apply_render_settings(scene, settings: BlenderCameraSettings) -> None:
    """Resolution and pixel aspect are scene-wide in Blender: every view camera shares them."""
    render = scene.render
    render.resolution_x = settings.resolution_x
    render.resolution_y = settings.resolution_y
    render.resolution_percentage = 100
    render.pixel_aspect_x = settings.pixel_aspect_x
    render.pixel_aspect_y = settings.pixel_aspect_y


def fill_camera_data(cam: bpy.types.Camera, settings: BlenderCameraSettings) -> None:
    cam.type = "PERSP"
    cam.lens_unit = "MILLIMETERS"
    cam.sensor_fit = settings.sensor_fit
    cam.sensor_width = settings.sensor_width
    cam.sensor_height = settings.sensor_height
    cam.lens = settings.lens
    cam.shift_x = settings.shift_x
    cam.shift_y = settings.shift_y
    # Calibration boards are often photographed from a few decimetres.
    cam.clip_start = 0.01
    cam.clip_end = 1000.0


def ensure_camera_data(owner: str, role: str, name: str) -> bpy.types.Camera:
    cam = ownership.find(bpy.data.cameras, owner, role)
    if cam is None:
        cam = bpy.data.cameras.new(name)
        ownership.tag(cam, owner, role)
    elif cam.name != name:
        cam.name = name
    return cam


def set_background_photo(cam: bpy.types.Camera, photo_path: str | None) -> bool:
    """The photo behind the camera (stretched to the frame, which also honours the pixel aspect).

    `photo_path` must be a file whose stored pixels are the photo as displayed (Blender ignores EXIF):
    Build Scene passes `plates.displayed_path(photo)`. Returns False when it is not on disk (the camera
    is still built).
    """
    cam.background_images.clear()
    if not photo_path or not os.path.isfile(photo_path):
        cam.show_background_images = False
        return False
    image = bpy.data.images.load(photo_path, check_existing=True)
    background = cam.background_images.new()
    background.source = "IMAGE"
    background.image = image
    background.frame_method = "STRETCH"
    background.alpha = 1.0
    cam.show_background_images = True
    return True


def build_view_camera(collection, owner: str, cal: Calibration, view: ViewResult, photo_path: str | None,
                      settings: BlenderCameraSettings) -> bpy.types.Object:
    """The camera object for one view, named after the photo's stem (e.g. `left01`)."""
    stem = view_stem(view.name)
    role = f"view:{view.name}"
    cam = ensure_camera_data(owner, role, stem)
    fill_camera_data(cam, settings)
    set_background_photo(cam, photo_path)
    obj = ownership.ensure_object(collection, owner, role, stem, cam)
    obj.rotation_mode = "QUATERNION"
    obj.matrix_world = Matrix(matrix_world_from_pose(view.rvec, view.tvec).tolist())
    obj["zhang_calib_view"] = view.name
    obj["zhang_calib_rms_px"] = float(view.rms_px)
    return obj
