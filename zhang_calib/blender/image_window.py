"""Showing one of our check images (Show Detection, the quality maps) where it can be read.

Never in a small area (the Timeline would become an 88 px thumbnail): an Image Editor that already
shows one of our check images is reused, else the image gets a window of its own (wm.window_new,
then its one area becomes an Image Editor), zoomed to fit. In background mode there is no window, and
the caller says which image to open.
"""
from __future__ import annotations

import bpy

#: The custom property our check images carry: "detection" or "quality".
CHECK_KEY = "zhang_calib_check"


def check_image(name: str, kind: str, rgba_bottom_up, width: int, height: int) -> bpy.types.Image:
    """The image `name` (made, or remade at a new size) holding `rgba_bottom_up` ((H, W, 4) float, rows
    bottom-up, Blender's order), tagged as our `kind` of check image."""
    image = bpy.data.images.get(name)
    if image is not None and tuple(image.size) != (width, height):
        bpy.data.images.remove(image)
        image = None
    if image is None:
        image = bpy.data.images.new(name, width, height, alpha=True)
    image.pixels.foreach_set(rgba_bottom_up.ravel())
    image.update()
    image[CHECK_KEY] = kind
    return image


def rgba_from_bgr8(bgr) -> "object":
    """(H, W, 3) uint8 BGR (OpenCV's order, row 0 on top) to (H, W, 4) float32 RGBA rows bottom-up."""
    import numpy as np

    height, width = bgr.shape[:2]
    rgba = np.ones((height, width, 4), np.float32)
    rgba[..., :3] = bgr[..., 2::-1] / 255.0
    return np.ascontiguousarray(rgba[::-1])


def _check_editors(context):
    for window in context.window_manager.windows:
        for area in window.screen.areas:
            if area.type == "IMAGE_EDITOR":
                image = area.spaces.active.image
                if image is not None and image.get(CHECK_KEY):
                    yield window, area


def live_area(window_pointer: int, area_pointer: int):
    """(window, area) still open whose as_pointer() are these, or None once either was closed.

    A timer must not keep a window or an area itself: once the user closes it, using the stale
    reference raises ("Window not found") or worse.
    """
    for window in bpy.context.window_manager.windows:
        if window.as_pointer() == window_pointer and window.screen is not None:
            for area in window.screen.areas:
                if area.as_pointer() == area_pointer:
                    return window, area
    return None


def _fit_later(window, area) -> None:
    """Zoom the image to the area once Blender has laid the new area out (a timer, a moment later);
    nothing happens if the window was closed meanwhile."""

    pointers = (window.as_pointer(), area.as_pointer())
    tries = {"left": 5}

    def fit():
        found = live_area(*pointers)
        if found is None:
            return None  # closed before the timer fired
        window, area = found
        region = next((r for r in area.regions if r.type == "WINDOW"), None)
        if area.type != "IMAGE_EDITOR" or region is None or region.width <= 1:  # not laid out yet
            tries["left"] -= 1
            return 0.3 if tries["left"] > 0 else None
        with bpy.context.temp_override(window=window, screen=window.screen, area=area, region=region):
            bpy.ops.image.view_all(fit_view=True)
        return None

    bpy.app.timers.register(fit, first_interval=0.3)


def show_image(context, image) -> bool:
    """Show `image` in an Image Editor that already shows a check image, or in a new window.

    Returns False when there is no window (background mode).
    """
    for window, area in _check_editors(context):
        area.spaces.active.image = image
        _fit_later(window, area)
        return True
    window = context.window
    if bpy.app.background or window is None or window.screen is None:
        return False
    before = set(context.window_manager.windows[:])
    area = max(window.screen.areas, key=lambda a: a.width * a.height)
    try:
        with context.temp_override(window=window, area=area):
            bpy.ops.wm.window_new()
    except RuntimeError:  # no window system to open one in
        return False
    new = [w for w in context.window_manager.windows if w not in before]
    if not new:
        return False
    window = new[0]
    area = window.screen.areas[0]
    area.type = "IMAGE_EDITOR"
    area.spaces.active.image = image
    _fit_later(window, area)
    return True
