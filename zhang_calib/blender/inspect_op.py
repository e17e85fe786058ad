"""Look at the detection: the active photo with its detected corners (green) and, once calibrated, the
reprojected corners (red), shown in an Image Editor.

Drawn into a new image datablock `<name> check: <photo>`; the photo itself is not changed. The photo is
read as displayed (its EXIF orientation applied), the picture detection measured the points in.
"""
from __future__ import annotations


import bpy
import numpy as np
from bpy.types import Operator

from ..core.distortion import full_vector
from ..core.errors import InputError
from ..core.projection import project
from . import result_store, settings_bridge
from .polls import has_active_photo
from .reporting import reports_errors

DETECTED = (0.1, 1.0, 0.1, 1.0)
REPROJECTED = (1.0, 0.15, 0.1, 1.0)


def draw_crosses(rgba: np.ndarray, points_yup: np.ndarray, colour, arm: int) -> None:
    """Draw '+' marks in place. rgba: (H, W, 4) rows bottom-up (Blender's order); points (N, 2) in
    (x, row) of that order."""
    height, width = rgba.shape[:2]
    for x, y in np.rint(points_yup).astype(int):
        if 0 <= x < width and 0 <= y < height:
            rgba[y, max(0, x - arm):x + arm + 1] = colour
            rgba[max(0, y - arm):y + arm + 1, x] = colour


def displayed_rgba(photo_path: str) -> np.ndarray:
    """(H, W, 4) float32 in [0, 1], rows bottom-up (Blender's order): the photo as displayed.

    Read with detection's own reader (EXIF orientation applied), not bpy.data.images.load, which shows
    the stored pixels: a sideways-stored phone photo would otherwise not match its detected points.
    Values are the file's (sRGB-encoded) levels, as Blender's byte images hold them.
    """
    from ..detect import read_image

    picture = read_image(photo_path)
    scale = {np.dtype(np.uint8): 255.0, np.dtype(np.uint16): 65535.0}.get(picture.dtype, 1.0)
    picture = picture.astype(np.float32) / scale
    height, width = picture.shape[:2]
    rgba = np.ones((height, width, 4), np.float32)
    if picture.ndim == 2 or picture.shape[2] < 3:  # grey
        rgba[..., :3] = picture.reshape(height, width, -1)[..., :1]
    else:  # OpenCV's BGR[A]
        rgba[..., :3] = picture[..., 2::-1]
        if picture.shape[2] == 4:
            rgba[..., 3] = picture[..., 3]
    return np.ascontiguousarray(rgba[::-1])


def overlay_points(photo_path: str, detected: np.ndarray, reprojected: np.ndarray | None, name: str):
    """A new (or reused) image: the photo as displayed, with the marks. Points are OpenCV pixels (y down)
    in the displayed picture, as detection measured them."""
    rgba = displayed_rgba(photo_path)
    height, width = rgba.shape[:2]
    arm = max(2, round(max(width, height) / 250))

    def to_rows(points):  # OpenCV's y-down integer centres -> Blender's bottom-up rows
        return np.column_stack([points[:, 0], height - 1 - points[:, 1]])

    draw_crosses(rgba, to_rows(detected), DETECTED, arm)
    if reprojected is not None:
        draw_crosses(rgba, to_rows(reprojected), REPROJECTED, max(1, arm // 2))
    image = bpy.data.images.get(name)
    if image is not None and tuple(image.size) != (width, height):
        bpy.data.images.remove(image)
        image = None
    if image is None:
        image = bpy.data.images.new(name, width, height, alpha=True)
    image.pixels.foreach_set(rgba.ravel())
    image.update()
    return image


def show_in_image_editor(context, image) -> bool:
    """Show `image` in an Image Editor of the current screen (or turn the largest other area into one)."""
    screen = context.screen
    if screen is None:
        return False
    areas = [a for a in screen.areas if a.type == "IMAGE_EDITOR"]
    if not areas:
        candidates = [a for a in screen.areas if a.type not in ("VIEW_3D", "PROPERTIES", "OUTLINER")]
        if not candidates:
            return False
        area = max(candidates, key=lambda a: a.width * a.height)
        area.type = "IMAGE_EDITOR"
        areas = [area]
    areas[0].spaces.active.image = image
    return True


class ZHANGCALIB_OT_show_detection(Operator):
    """Show the active photo with its detected (green) and reprojected (red) corners"""

    bl_idname = "zhangcalib.show_detection"
    bl_label = "Show Detection"
    bl_options = {"REGISTER"}

    @classmethod
    def poll(cls, context):
        return has_active_photo(context)

    @reports_errors
    def execute(self, context):
        settings = context.scene.zhang_calib
        photo = settings.photos[settings.photos_index]
        path = settings_bridge.photo_path(photo)
        view_name = photo.view_name
        if not view_name:
            raise InputError(f"{bpy.path.basename(path)}: not detected yet; press Detect")
        obs, failures, _ = result_store.load_observations(settings.name)
        view = next((v for v in obs.views if v.name == view_name), None)
        if view is None:
            raise InputError(f"{view_name}: {failures.get(view_name) or photo.message or 'not detected'}")
        reprojected = None
        if result_store.has_result(settings.name):
            cal, _ = result_store.load_result(settings.name)
            result = next((v for v in cal.views if v.name == view_name), None)
            if result is not None:
                reprojected = project(cal.K, full_vector(cal.model, cal.distortion), result.rvec,
                                      result.tvec, cal.board.object_points[view.point_ids], model=cal.model)
        image = overlay_points(path, view.image_points, reprojected, f"{settings.name} check: {view_name}")
        if not show_in_image_editor(context, image):
            self.report({"INFO"}, f"open the image {image.name!r} in an Image Editor")
        return {"FINISHED"}


CLASSES = (ZHANGCALIB_OT_show_detection,)
