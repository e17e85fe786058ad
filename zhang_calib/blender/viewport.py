"""What the artist sees in the 3D Viewport: redraws when work finishes, the build framed, looking
through a photo's camera.

Blender redraws a region when it is told to. A modal operator that finishes on a timer (Detect, Do
All), or work started from a script, changes what the sidebar must show without telling it, and the
sidebar then shows stale text over moved panels. `redraw_all` tags every region of every window.

Framing sets each 3D Viewport's view centre and distance directly, so nothing is selected or moved.
Looking through a camera sets the camera view's zoom and offset directly too (`fit_camera_view`): the
whole camera frame inside the part of the viewport no sidebar or toolbar covers. Blender's own Frame
Camera Bounds (view3d.view_center_camera) fits the frame to the whole region, under the sidebar.
"""
from __future__ import annotations

import math

import bpy
import numpy as np
from mathutils import Vector


def redraw_all(context=None) -> None:
    """Tag every region of every window for a redraw (and so a fresh layout of the panels).

    `context` is accepted for symmetry with the operators' calls; the windows are Blender's own.
    """
    for window in bpy.context.window_manager.windows:
        for area in window.screen.areas:
            for region in area.regions:
                region.tag_redraw()


def show_status(context, text: str) -> None:
    """A long job's busy line: in the panel (the scene's status_text), in Blender's status bar (cleared
    by an empty `text`), and redrawn at once."""
    context.scene.zhang_calib.status_text = text
    if context.workspace is not None:
        context.workspace.status_text_set(text or None)
    redraw_all(context)


#: Blender's camera-view zoom range (RegionView3D.view_camera_zoom, RV3D_CAMZOOM_MIN/MAX).
CAMERA_ZOOM_RANGE = (-30.0, 600.0)
#: The regions Blender may draw over a 3D Viewport's view (the redo panel, HUD, is left out: it is
#: small and comes and goes).
OVERLAPPING_REGIONS = ("UI", "TOOLS", "TOOL_PROPS", "HEADER", "TOOL_HEADER")
#: Room kept between the camera frame and the visible region's edges, px at UI scale 1.
FRAME_MARGIN_PX = 12


def zoom_factor(zoom: float) -> float:
    """How many times the camera frame's fitted side the camera view's `zoom` draws it, relative to the
    region's side (Blender's BKE_screen_view3d_zoom_to_fac)."""
    return (math.sqrt(2.0) + zoom / 50.0) ** 2 / 4.0


def zoom_from_factor(factor: float) -> float:
    """The camera view zoom that draws the frame `factor` times its zoom-1 size (the inverse of
    `zoom_factor`), within Blender's range."""
    zoom = 50.0 * (2.0 * math.sqrt(max(factor, 1e-9)) - math.sqrt(2.0))
    return min(max(zoom, CAMERA_ZOOM_RANGE[0]), CAMERA_ZOOM_RANGE[1])


def camera_frame_px(sensor_fit: str, render, window) -> tuple[float, float]:
    """(w, h) of the camera frame in a camera view at zoom factor 1, region px.

    Blender's viewport and the camera share the lens and sensor; the viewport's fitted side (AUTO: its
    longer one) spans the sensor, so the camera's fitted side is drawn as long as that side of the region.

    Args:
        sensor_fit: the camera's sensor_fit. render: (W, H, pixel_aspect_x, pixel_aspect_y) of the
            scene. window: (winx, winy), the 3D Viewport's WINDOW region.
    """
    from ..core.tools.blender_camera import resolved_fit

    width, height, aspect_x, aspect_y = render
    winx, winy = window
    side = winx if resolved_fit(sensor_fit, winx, winy, 1.0, 1.0) == "HORIZONTAL" else winy
    frame_aspect = (width * aspect_x) / (height * aspect_y)
    if resolved_fit(sensor_fit, width, height, aspect_x, aspect_y) == "HORIZONTAL":
        return float(side), side / frame_aspect
    return side * frame_aspect, float(side)


def camera_view_fit(window, visible, frame_at_1, margin_px: float = FRAME_MARGIN_PX) -> tuple[float, tuple[float, float]]:
    """(zoom, (offset_x, offset_y)) of a camera view that draws the whole camera frame, centred, inside
    `visible` (left, bottom, right, top region px) of the region `window` (winx, winy).

    A camera view at zoom factor f draws the frame f times `frame_at_1`, its centre at
    (winx/2 - 2 f dx winx, winy/2 - 2 f dy winy) for the offset (dx, dy) (Blender's
    BKE_camera_params_from_view3d and BKE_camera_params_compute_viewplane).
    """
    winx, winy = window
    left, bottom, right, top = visible
    room_x, room_y = max(right - left - 2 * margin_px, 1.0), max(top - bottom - 2 * margin_px, 1.0)
    zoom = zoom_from_factor(min(room_x / frame_at_1[0], room_y / frame_at_1[1]))
    factor = zoom_factor(zoom)
    centre_x, centre_y = (left + right) / 2, (bottom + top) / 2
    return zoom, ((winx / 2 - centre_x) / (2 * factor * winx), (winy / 2 - centre_y) / (2 * factor * winy))


def visible_rect(area, region) -> tuple[float, float, float, float]:
    """(left, bottom, right, top) of `region` (an area's WINDOW), region px, that the area's other
    regions do not cover: with Region Overlap (Blender's default) the sidebar and the toolbar are drawn
    over the viewport."""
    left, bottom, right, top = 0.0, 0.0, float(region.width), float(region.height)
    for other in area.regions:
        if other.type not in OVERLAPPING_REGIONS or other.width <= 1 or other.height <= 1:
            continue
        x0, y0 = other.x - region.x, other.y - region.y
        x1, y1 = x0 + other.width, y0 + other.height
        if x1 <= 0 or y1 <= 0 or x0 >= region.width or y0 >= region.height:
            continue  # beside the viewport, not over it
        if other.height >= region.height / 2:  # a column: the sidebar, the toolbar
            if x0 + x1 > region.width:
                right = min(right, x0)
            else:
                left = max(left, x1)
        elif y0 + y1 > region.height:  # a bar along the top: a header drawn over the view
            top = min(top, y0)
        else:
            bottom = max(bottom, y1)
    return left, bottom, right, top


def fit_camera_view(area, scene, camera, margin_px: float = FRAME_MARGIN_PX) -> bool:
    """Look through `camera` in `area` (a 3D Viewport) with its whole frame in the visible part of the
    view; False when the area has no drawn WINDOW region (background mode)."""
    region = next((r for r in area.regions if r.type == "WINDOW"), None)
    r3d = area.spaces.active.region_3d
    r3d.view_perspective = "CAMERA"
    if region is None or region.width <= 1 or region.height <= 1 or r3d is None:
        r3d.view_camera_offset = (0.0, 0.0)
        r3d.view_camera_zoom = 0.0
        return False
    render = scene.render
    size = (render.resolution_x, render.resolution_y, render.pixel_aspect_x, render.pixel_aspect_y)
    window = (region.width, region.height)
    zoom, offset = camera_view_fit(window, visible_rect(area, region),
                                   camera_frame_px(camera.data.sensor_fit, size, window), margin_px)
    r3d.view_camera_zoom = zoom
    r3d.view_camera_offset = offset
    area.tag_redraw()
    return True


def view3d_areas(context):
    """The 3D Viewport areas of the context's screen (none in background mode)."""
    screen = getattr(context, "screen", None)
    return [a for a in screen.areas if a.type == "VIEW_3D"] if screen else []


def world_points(objects) -> np.ndarray:
    """(N, 3) world points that outline `objects`: each camera's position and each mesh's vertices."""
    points = []
    for obj in objects:
        if obj is None:
            continue
        if obj.type == "MESH":
            points.extend(tuple(obj.matrix_world @ v.co) for v in obj.data.vertices)
        else:
            points.append(tuple(obj.matrix_world.translation))
    return np.array(points, dtype=float).reshape(-1, 3)


def frame_points(context, points: np.ndarray, margin: float = 1.3) -> int:
    """Centre every 3D Viewport of the screen on `points` and zoom so they all fit; returns how many.

    The view's direction and the user's perspective setting are kept; a viewport looking through a
    camera is left alone.
    """
    if len(points) == 0:
        return 0
    low, high = points.min(axis=0), points.max(axis=0)
    centre = (low + high) / 2
    radius = max(float(np.linalg.norm(points - centre, axis=1).max()), 1e-3)
    framed = 0
    for area in view3d_areas(context):
        space = area.spaces.active
        r3d = space.region_3d
        if r3d is None or r3d.view_perspective == "CAMERA":
            continue
        # The viewport sees 2 atan(36 mm / lens) across its longer side (Blender's 72 mm view sensor);
        # fit the sphere in the shorter one.
        region = next((r for r in area.regions if r.type == "WINDOW"), None)
        w, h = (max(region.width, 1), max(region.height, 1)) if region else (1, 1)
        half_angle = math.atan(36.0 / max(space.lens, 1.0) * min(w, h) / max(w, h))
        r3d.view_location = Vector(centre)
        r3d.view_distance = margin * radius / math.sin(half_angle)
        space.clip_start = min(space.clip_start, radius / 100)
        area.tag_redraw()
        framed += 1
    return framed


def enclosing_objects(scene, points: np.ndarray, ours) -> list:
    """The visible mesh objects of `scene`, not in `ours`, whose bounding box holds all of `points`
    (the default 2 m cube around a 25 cm board and its cameras): they hide the build in the viewport."""
    if len(points) == 0:
        return []
    ours = set(ours)
    found = []
    for obj in scene.objects:
        if obj in ours or obj.type != "MESH" or obj.display_type in ("WIRE", "BOUNDS") or not obj.visible_get():
            continue
        corners = np.array([tuple(obj.matrix_world @ Vector(c)) for c in obj.bound_box])
        if np.all(points >= corners.min(axis=0)) and np.all(points <= corners.max(axis=0)):
            found.append(obj)
    return found
