"""ST maps as Blender images: in memory (packed into the .blend) and as EXR files, with Blender's own
image API (no OpenCV, so it works in any Blender).

Map images are Non-Color and channel-packed, so no colour transform or alpha premultiplication touches
the coordinates they hold.
"""
from __future__ import annotations

import os

import bpy
import numpy as np

from ...core.errors import InputError
from ...core.files import atomic_path


def as_data_image(image: bpy.types.Image) -> bpy.types.Image:
    image.colorspace_settings.name = "Non-Color"
    image.alpha_mode = "CHANNEL_PACKED"
    return image


def load_stmap_image(path: str) -> bpy.types.Image:
    """Load (or reload) an ST map EXR as a Non-Color, channel-packed float image."""
    if not os.path.isfile(path):
        raise InputError(f"cannot read the ST map {path}: no such file")
    path = os.path.abspath(path)
    for image in bpy.data.images:
        if image.filepath and os.path.abspath(bpy.path.abspath(image.filepath)) == path:
            image.reload()
            return as_data_image(image)
    return as_data_image(bpy.data.images.load(path))


def image_from_array(name: str, rgba: np.ndarray) -> bpy.types.Image:
    """A float image datablock holding `rgba` (H, W, 4), row 0 the top row, packed into the .blend.

    An existing image of that name and size is overwritten in place.
    """
    h, w = rgba.shape[:2]
    image = bpy.data.images.get(name)
    if image is not None and (tuple(image.size) != (w, h) or not image.is_float):
        bpy.data.images.remove(image)
        image = None
    if image is None:
        image = bpy.data.images.new(name, w, h, alpha=True, float_buffer=True)
    as_data_image(image)
    # Blender stores rows bottom-up.
    image.pixels.foreach_set(np.ascontiguousarray(rgba[::-1], dtype=np.float32).ravel())
    image.update()
    try:
        image.pack()
    except RuntimeError:
        pass  # still usable in this session; a saved .blend then rebuilds it with Build Scene
    return image


def save_exr(path: str, rgba: np.ndarray) -> None:
    """Write (H, W, 4) float32 as a 32-bit float RGBA EXR, atomically (core/files.py)."""
    if not path.lower().endswith(".exr"):
        raise InputError(f"{path}: an ST map is written as OpenEXR; give a file name ending in .exr")
    h, w = rgba.shape[:2]
    image = bpy.data.images.new("zhang_calib EXR writer", w, h, alpha=True, float_buffer=True)
    try:
        as_data_image(image)
        image.pixels.foreach_set(np.ascontiguousarray(rgba[::-1], dtype=np.float32).ravel())
        with atomic_path(path) as tmp:
            image.filepath_raw = str(tmp)
            image.file_format = "OPEN_EXR"
            if hasattr(image, "use_half_precision"):
                image.use_half_precision = False
            image.save()
    except RuntimeError as error:
        raise InputError(f"could not write {path}: {error}") from None
    finally:
        bpy.data.images.remove(image)
