"""What the artist sees in the 3D Viewport: redraws when work finishes, the build framed, looking
through a photo's camera.

Blender redraws a region when it is told to. A modal operator that finishes on a timer (Detect, Do
All), or work started from a script, changes what the sidebar must show without telling it, and the
sidebar then shows stale text over moved panels. `redraw_all` tags every region of every window.

Framing sets each 3D Viewport's view centre and distance directly, so nothing is selected or moved.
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
