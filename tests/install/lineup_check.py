"""The per-photo camera line-up, read from what Blender shows: the camera's background image, as
Blender loaded it, against the board projected through Blender's own camera.

Shared by tests/blender/test_undistorted_backgrounds.py (the bpy module, 4.2 and 5.0) and
in_blender_check.py --lineup (a real Blender), so both measure the same way. Only bpy, numpy and
OpenCV: nothing of zhang_calib, which the caller passes in where it is needed.

- `coded_errors`: the photo is a position code (R = u, G = v of each pixel of the raw photo, float
  EXR). At each board corner projected through the Blender camera, the background's code says which
  raw-photo pixel Blender shows there; the calibration's own full projection (with the distortion)
  says where that corner is in the raw photo. Their distance is the line-up error of the display
  itself, free of the calibration's residuals: our 0.01 px.
- `corner_errors`: on a real chessboard photo, the corners OpenCV finds in the background image
  against the board projected through the camera: what an artist sees, residuals included.
"""
from __future__ import annotations

import numpy as np


def coded_photo(width: int, height: int) -> np.ndarray:
    """(H, W, 3) float32 BGR whose R is each pixel's u and G its v (OpenCV's integer centres)."""
    v, u = np.mgrid[0:height, 0:width].astype(np.float32)
    return np.dstack([np.zeros_like(u), v, u])


def image_rgba(image) -> np.ndarray:
    """(H, W, 4) float, row 0 on top, of a Blender image as Blender holds it."""
    width, height = image.size
    buffer = np.empty(width * height * 4, np.float32)
    image.pixels.foreach_get(buffer)
    return buffer.reshape(height, width, 4)[::-1]


def background_rgba(camera) -> np.ndarray:
    """The pixels of the image a camera object shows behind it (its first background image)."""
    backgrounds = camera.data.background_images
    if not camera.data.show_background_images or not len(backgrounds) or backgrounds[0].image is None:
        raise AssertionError(f"camera {camera.name!r} shows no background image")
    if backgrounds[0].frame_method != "STRETCH":
        raise AssertionError(f"camera {camera.name!r}: the background is not stretched to the frame")
    return image_rgba(backgrounds[0].image)


def blender_pixels(bpy, scene, camera, points_world: np.ndarray) -> np.ndarray:
    """(N, 2) OpenCV pixels of world points through Blender's camera: its matrix_world and
    calc_matrix_camera with the scene's resolution and pixel aspect."""
    from mathutils import Vector

    render = scene.render
    width = render.resolution_x * render.resolution_percentage / 100
    height = render.resolution_y * render.resolution_percentage / 100
    depsgraph = bpy.context.evaluated_depsgraph_get()
    projection = camera.calc_matrix_camera(depsgraph, x=int(width), y=int(height),
                                           scale_x=render.pixel_aspect_x, scale_y=render.pixel_aspect_y)
    full = projection @ camera.matrix_world.inverted()
    out = []
    for point in points_world:
        clip = full @ Vector((*point, 1.0))
        out.append(((clip.x / clip.w + 1) / 2 * width - 0.5, (1 - (clip.y / clip.w + 1) / 2) * height - 0.5))
    return np.array(out)


def bilinear(image: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """(N, C) values of `image` (H, W, C), row 0 on top, at OpenCV pixels `uv` (N, 2)."""
    height, width = image.shape[:2]
    x = np.clip(uv[:, 0], 0, width - 1.000001)
    y = np.clip(uv[:, 1], 0, height - 1.000001)
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    return ((image[y0, x0] * (1 - fx) + image[y0, x0 + 1] * fx) * (1 - fy)
            + (image[y0 + 1, x0] * (1 - fx) + image[y0 + 1, x0 + 1] * fx) * fy)


def coded_errors(bpy, scene, camera, points_world: np.ndarray, model_pixels: np.ndarray) -> np.ndarray:
    """(N,) px: where the background shows each board corner (decoded) vs the calibration's projection.

    Args:
        points_world: (N, 3) the board's corners in the world.
        model_pixels: (N, 2) the same corners through the calibration (K, distortion, pose): where
            they are in the raw photo.
    """
    shown_at = blender_pixels(bpy, scene, camera, points_world)
    code = bilinear(background_rgba(camera)[..., :2], shown_at)  # R = u, G = v of the raw photo
    return np.hypot(*(code - model_pixels).T)


def corner_errors(bpy, scene, camera, points_world: np.ndarray, pattern: tuple[int, int],
                  picture: np.ndarray | None = None) -> np.ndarray:
    """(N,) px: the chessboard corners OpenCV finds in `picture` (default: the camera's background as
    Blender holds it) against the board's corners projected through the camera, nearest to nearest."""
    import cv2

    if picture is None:
        rgba = background_rgba(camera)
        picture = np.clip(rgba[..., :3].mean(axis=2) * 255 + 0.5, 0, 255).astype(np.uint8)
    # OpenCV's classic detector and cornerSubPix, as detection uses them. On a corner of a half-cut
    # square it can stay at its integer guess (7 px off once on an undistorted sample photo), so callers
    # judge the median and the 95th percentile; the sector-based detector is no better (1.5 px max).
    found, corners = cv2.findChessboardCorners(picture, pattern)
    if not found:
        raise AssertionError(f"camera {camera.name!r}: no {pattern} chessboard in the picture")
    corners = cv2.cornerSubPix(picture, corners, (5, 5), (-1, -1),
                               (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 40, 0.01)).reshape(-1, 2)
    projected = blender_pixels(bpy, scene, camera, points_world)
    distances = np.linalg.norm(projected[:, None, :] - corners[None, :, :], axis=2)
    return distances.min(axis=1)
