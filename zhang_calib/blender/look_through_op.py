"""Look Through: judge the line-up of one photo in one click.

It makes the photo's camera the scene camera, turns every 3D Viewport to it with the whole camera
frame in the part of the view the sidebar leaves visible (viewport.fit_camera_view), and shows what has to line up: the photo undistorted with the lens (the camera's background,
scene/undistorted_photos.py) behind the board's grid lines (scene/board_plane.py's board grid, in
place of the opaque board), selected so they are drawn bright. The other view cameras are hidden, so their frustums do not
clutter the view, and so is a user's object that encloses them (Blender's default cube would fill the
camera view). Stop Looking Through shows them all again, and the board instead of its grid.
"""
from __future__ import annotations

import bpy
from bpy.props import StringProperty
from bpy.types import Operator

from ..core.errors import InputError
from .active_clip import clip_view_frame
from .reporting import reports_errors
from .scene import ownership
from .scene.board_plane import GRID_ROLE
from .scene.board_plane import ROLE as BOARD_ROLE
from .scene.cameras import view_stem
from .viewport import enclosing_objects, fit_camera_view, redraw_all, view3d_areas, world_points


def _built(context):
    settings = context.scene.zhang_calib
    collection = ownership.find(bpy.data.collections, settings.name, "collection")
    if collection is None or not len(collection.objects):
        raise InputError("build the scene first (Build Scene), then look through a photo's camera")
    return settings, collection


def _view_cameras(collection) -> dict:
    return {o["zhang_calib_view"]: o for o in collection.objects if o.get("zhang_calib_view")}


def _board(collection, owner: str, role: str = BOARD_ROLE):
    return next((o for o in collection.objects if ownership.is_ours(o, owner, role)), None)


def look_through_camera(context, camera) -> int:
    """Every 3D Viewport of the screen looks through `camera` (the scene camera), the whole camera frame
    inside the part of the view the sidebar and the toolbar leave visible; returns how many viewports."""
    context.scene.camera = camera
    areas = view3d_areas(context)
    for area in areas:
        fit_camera_view(area, context.scene, camera)
    return len(areas)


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
        # The opaque board would cover the photo: its grid of loose edges instead, selected so it is
        # drawn bright.
        board, grid = _board(collection, settings.name), _board(collection, settings.name, GRID_ROLE)
        for obj in context.view_layer.objects.selected:
            obj.select_set(False)
        if board is not None:
            board.hide_set(grid is not None)
        if grid is not None:
            grid.hide_viewport = False
            grid.hide_set(False)
            grid.select_set(True)
        # A user's object around the cameras (Blender's default cube) would fill the camera view: hidden
        # (the eye in the outliner) while looking through, and shown again by Stop Looking Through.
        hidden = [o for o in enclosing_objects(context.scene, world_points([camera, board]), collection.objects)]
        for obj in hidden:
            obj.hide_set(True)
        settings.hidden_for_look = ",".join(set(filter(None, settings.hidden_for_look.split(","))) | {o.name for o in hidden})
        rows = [i for i, p in enumerate(settings.photos) if p.view_name == view_name]
        if rows:
            settings.photos_index = rows[0]
        settings.looking_through = view_name
        frame = clip_view_frame(settings, view_name)
        if frame is not None:  # a clip's frame: the timeline (and the Movie Clip Editor) go to it too
            context.scene.frame_set(frame)
        turned = look_through_camera(context, camera)
        has_photo = bool(camera.data.background_images) and camera.data.background_images[0].image is not None
        what = ("its photo, undistorted, behind the board's grid" if has_photo
                else "no photo behind it (not on disk when the scene was built)")
        if hidden:
            what += f"; {', '.join(repr(o.name) for o in hidden)} hidden until Stop Looking Through"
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
        board, grid = _board(collection, settings.name), _board(collection, settings.name, GRID_ROLE)
        if board is not None:
            board.hide_set(False)
        if grid is not None:
            grid.hide_set(True)
        for name in filter(None, settings.hidden_for_look.split(",")):
            obj = context.view_layer.objects.get(name)
            if obj is not None:
                obj.hide_set(False)
        settings.hidden_for_look = ""
        settings.looking_through = ""
        for area in view3d_areas(context):
            area.spaces.active.region_3d.view_perspective = "PERSP"
            area.tag_redraw()
        redraw_all(context)
        return {"FINISHED"}


CLASSES = (ZHANGCALIB_OT_look_through, ZHANGCALIB_OT_stop_look_through)
