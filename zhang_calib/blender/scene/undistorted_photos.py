"""Each photo undistorted with the calibration's lens, for the background of its view's camera.

A Blender camera is a pinhole: it cannot bend its background the way the lens bent the photo. Behind
the raw photo, the board object misses the photographed board by the distortion itself (on the
OpenCV samples 1.6 px median and 13 px at the corners, where the outer squares look doubled). So each
view camera shows its photo *undistorted*: the picture an ideal pinhole with the same K would have
taken, same size, computed exactly from our model, so the board lines up with it wherever the lens is
valid.

The remap is the exact undistort ST map (core/tools/stmap.py, the compositor's exact path uses the same
numbers) at no overscan: output pixel (u, v) shows the photo at `distort(u, v)`, bilinear, in float64.
OpenCV's `remap` is not used: it rounds its sample positions to 1/32 px. Pixels past the lens's fold
or outside the photo are black. The pixels keep their type: 8- and 16-bit pictures become PNG, float
ones (an EXR plate) 32-bit float EXR.

No bpy here, so it is tested without Blender. The files go into the plate folder (plates.py),
named by the photo's bytes and the lens, so a rebuild reuses them and nothing is overwritten.
"""
from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np

from ...core.errors import InputError
from ...core.files import atomic_path
from ...core.tools.stmap import StMap, build_stmap, pixels_from_st
from ...core.types import Calibration

#: Rows remapped at once, to bound memory on large photos.
_ROWS_PER_BLOCK = 256


def undistort_map(cal: Calibration) -> StMap:
    """The undistort ST map at no overscan: the plate-sized ideal image of the plate camera K."""
    return build_stmap(cal, "undistort", 1.0)


def lens_digest(cal: Calibration) -> str:
    """A short hash of what the remap depends on: image size, K, model and coefficients."""
    lens = {"size": [int(s) for s in cal.image_size], "K": np.asarray(cal.K, float).round(12).tolist(),
            "model": cal.model, "distortion": {k: round(float(v), 15) for k, v in sorted(cal.distortion.items())}}
    return hashlib.sha256(json.dumps(lens, sort_keys=True).encode()).hexdigest()[:12]


def remap_bilinear(image: np.ndarray, source_xy: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """`image` sampled at `source_xy`, bilinear, exact float64 weights; black where not `valid`.

    Args:
        image: (H_s, W_s) or (H_s, W_s, C), uint8, uint16 or float.
        source_xy: (H, W, 2) float pixels of `image` (OpenCV's integer centres, y down) per output pixel.
        valid: (H, W) bool; also False is any sample outside the picture by more than half a pixel.
    Returns:
        (H, W[, C]) of image's dtype (integers rounded).
    """
    h_s, w_s = image.shape[:2]
    picture = image if image.ndim == 3 else image[..., None]
    out_h, out_w = source_xy.shape[:2]
    out = np.zeros((out_h, out_w, picture.shape[2]), dtype=image.dtype)
    for r0 in range(0, out_h, _ROWS_PER_BLOCK):
        xy = source_xy[r0:r0 + _ROWS_PER_BLOCK].astype(np.float64)
        x, y = xy[..., 0], xy[..., 1]
        inside = valid[r0:r0 + _ROWS_PER_BLOCK] & (x >= -0.5) & (x <= w_s - 0.5) & (y >= -0.5) & (y <= h_s - 0.5)
        # Within half a pixel of the edge the outermost pixel is held (clamped).
        x, y = np.clip(x, 0, w_s - 1), np.clip(y, 0, h_s - 1)
        x0 = np.minimum(np.floor(x).astype(int), w_s - 2) if w_s > 1 else np.zeros(x.shape, int)
        y0 = np.minimum(np.floor(y).astype(int), h_s - 2) if h_s > 1 else np.zeros(y.shape, int)
        fx = (x - x0)[..., None]
        fy = (y - y0)[..., None]
        x1, y1 = np.minimum(x0 + 1, w_s - 1), np.minimum(y0 + 1, h_s - 1)
        value = ((picture[y0, x0] * (1 - fx) + picture[y0, x1] * fx) * (1 - fy)
                 + (picture[y1, x0] * (1 - fx) + picture[y1, x1] * fx) * fy)
        value[~inside] = 0
        if np.issubdtype(image.dtype, np.integer):
            value = np.clip(np.rint(value), 0, np.iinfo(image.dtype).max)
        out[r0:r0 + _ROWS_PER_BLOCK] = value.astype(image.dtype)
    return out if image.ndim == 3 else out[..., 0]


def undistort_picture(picture: np.ndarray, stmap: StMap) -> np.ndarray:
    """The undistorted picture (the plate-sized ideal image) of a displayed photo, same dtype."""
    source = pixels_from_st(stmap.st, stmap.source_size)
    return remap_bilinear(picture, source, stmap.valid)


def _encode(picture: np.ndarray, suffix: str) -> np.ndarray:
    import cv2

    if suffix == ".exr":
        ok, encoded = cv2.imencode(".exr", picture.astype(np.float32), [cv2.IMWRITE_EXR_TYPE, cv2.IMWRITE_EXR_TYPE_FLOAT])
    else:
        ok, encoded = cv2.imencode(".png", picture)
    if not ok:
        raise InputError(f"cannot encode an undistorted photo as {suffix}")
    return encoded


def undistorted_photo_path(photo: str | os.PathLike, cal: Calibration, stmap: StMap,
                           plate_dir: str | os.PathLike) -> str:
    """A copy of `photo` (as displayed, EXIF applied) undistorted with `cal`'s lens, written once.

    Args:
        photo: the photo file.
        cal: the calibration (its image size must be the photo's).
        stmap: `undistort_map(cal)`, shared by every photo of a build.
        plate_dir: the plate folder (plates.default_plate_dir()); files go into `undistorted/`.
    Returns:
        `<plate_dir>/undistorted/<stem>.<photo hash>-<lens hash>.png` (`.exr` for a float picture).
    Raises:
        InputError: the photo cannot be read, its size is not the calibration's, or the file cannot be
            written; the message names the photo.
    """
    from ...detect.image_io import UnreadableImageError, decode_image, read_bytes
    from ...exchange import exr  # noqa: F401  (sets OPENCV_IO_ENABLE_OPENEXR before a codec runs)

    photo = Path(photo)
    try:
        data = read_bytes(photo)
    except UnreadableImageError as error:
        raise InputError(str(error)) from None
    stem = Path(plate_dir) / "undistorted" / f"{photo.stem}.{hashlib.sha256(data).hexdigest()[:16]}-{lens_digest(cal)}"
    for suffix in (".png", ".exr"):
        if stem.with_name(stem.name + suffix).exists():
            return str(stem.with_name(stem.name + suffix))
    try:
        picture = decode_image(data, photo.name)
    except UnreadableImageError as error:
        raise InputError(str(error)) from None
    size = (picture.shape[1], picture.shape[0])
    if size != tuple(int(s) for s in cal.image_size):
        raise InputError(f"{photo.name} is {size[0]}x{size[1]} px, but the calibration is "
                         f"{cal.image_size[0]}x{cal.image_size[1]}")
    suffix = ".png" if picture.dtype in (np.uint8, np.uint16) else ".exr"
    target = stem.with_name(stem.name + suffix)
    encoded = _encode(undistort_picture(picture, stmap), suffix)
    target.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(target) as tmp:
        encoded.tofile(str(tmp))
    return str(target)
