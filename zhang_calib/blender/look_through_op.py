"""Look Through: judge the line-up of one photo in one click.

It makes the photo's camera the scene camera, turns every 3D Viewport to it and frames the camera
view, and shows what has to line up: the photo undistorted with the lens (the camera's background,
scene/undistorted_photos.py) behind the board drawn as its grid of squares in wireframe, the board
selected so the wire is drawn bright. The other view cameras are hidden, so their frustums do not
clutter the view. Stop Looking Through shows them again and the board textured.
"""
from __future__ import annotations

import bpy
from bpy.props import StringProperty
from bpy.types import Operator

from ..core.errors import InputError
from .reporting import reports_errors
from .scene import ownership
from .scene.board_plane import ROLE as BOARD_ROLE
from .scene.cameras import view_stem
from .viewport import redraw_all, view3d_areas


def _built(context):
    settings = context.scene.zhang_calib
    collection = ownership.find(bpy.data.collections, settings.name, "collection")
    if collection is None or not len(collection.objects):
        raise InputError("build the scene first (Build Scene), then look through a photo's camera")
    return settings, collection


def _view_cameras(collection) -> dict:
    return {o["zhang_calib_view"]: o for o in collection.objects if o.get("zhang_calib_view")}


def _board(collection, owner: str):
    return next((o for o in collection.objects if ownership.is_ours(o, owner, BOARD_ROLE)), None)


def look_through_camera(context, camera) -> int:
    """Every 3D Viewport of the screen looks through `camera` (the scene camera), framed; returns how many."""
    context.scene.camera = camera
    turned = 0
    for area in view3d_areas(context):
        area.spaces.active.region_3d.view_perspective = "CAMERA"
        region = next((r for r in area.regions if r.type == "WINDOW"), None)
        if region is not None:
            with context.temp_override(area=area, region=region):
                bpy.ops.view3d.view_center_camera()
        area.tag_redraw()
        turned += 1
    return turned


class ZHANGCALIB_OT_look_through(Operator):
    """Look through this photo's camera: its photo, undistorted, behind the board's wireframe; the other view cameras hidden"""

    bl_idname = "zhangcalib.look_through"
    bl_label = "Look Through"
    bl_options = {"REGISTER", "UNDO"}

    view_name: StringProperty(name="View", options={"SKIP_SAVE"},
                              description="The view to look through; empty means the active photo")

    @classmethod
    def poll(cls, context):
        scene = context.scene
        return scene is not None and hasattr(scene, "zhang_calib") and len(scene.zhang_calib.photos) > 0

    @reports_errors
    def execute(self, context):
        settings, collection = _built(context)
        view_name = self.view_name
        if not view_name:
            if not 0 <= settings.photos_index < len(settings.photos):
                raise InputError("choose a photo in the list first")
            view_name = settings.photos[settings.photos_index].view_name
        cameras = _view_cameras(collection)
        camera = cameras.get(view_name)
        if camera is None:
            raise InputError(f"{view_name or 'this photo'} has no camera: include it, calibrate and build the scene")
        for name, other in cameras.items():
            other.hide_set(name != view_name)
        camera.hide_set(False)
        board = _board(collection, settings.name)
        if board is not None:
            board.display_type = "WIRE"
            board.hide_set(False)
            for obj in context.view_layer.objects.selected:
                obj.select_set(False)
            board.select_set(True)
        rows = [i for i, p in enumerate(settings.photos) if p.view_name == view_name]
        if rows:
            settings.photos_index = rows[0]
        settings.looking_through = view_name
        turned = look_through_camera(context, camera)
        has_photo = bool(camera.data.background_images) and camera.data.background_images[0].image is not None
        what = ("its photo, undistorted, behind the board's grid" if has_photo
                else "no photo behind it (not on disk when the scene was built)")
        self.report({"INFO"} if has_photo else {"WARNING"},
                    f"looking through {view_stem(view_name)}: {what}" + ("" if turned else "; press Numpad 0"))
        redraw_all(context)
        return {"FINISHED"}


class ZHANGCALIB_OT_stop_look_through(Operator):
    """Show every view camera again and the board textured, and leave the camera view"""

    bl_idname = "zhangcalib.stop_look_through"
    bl_label = "Stop Looking Through"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        scene = context.scene
        return scene is not None and hasattr(scene, "zhang_calib") and bool(scene.zhang_calib.looking_through)

    @reports_errors
    def execute(self, context):
        settings, collection = _built(context)
        for camera in _view_cameras(collection).values():
            camera.hide_set(False)
        board = _board(collection, settings.name)
        if board is not None:
            board.display_type = "TEXTURED"
        settings.looking_through = ""
        for area in view3d_areas(context):
            area.spaces.active.region_3d.view_perspective = "PERSP"
            area.tag_redraw()
        redraw_all(context)
        return {"FINISHED"}


CLASSES = (ZHANGCALIB_OT_look_through, ZHANGCALIB_OT_stop_look_through)
