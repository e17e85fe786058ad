"""32-bit float EXR files through OpenCV, for ST maps written outside Blender.

OpenCV reads and writes EXR only when OPENCV_IO_ENABLE_OPENEXR is set before its codecs first run, so
this module sets it (unless the user chose a value) before importing cv2. Channels are given and
returned in RGBA order; OpenCV's BGRA order stays inside this module.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

os.environ.setdefault("OPENCV_IO_ENABLE_OPENEXR", "1")

import cv2  # noqa: E402  (must come after the environment variable)

from ..core.errors import InputError  # noqa: E402
from ..core.files import atomic_path  # noqa: E402


def write_exr(path: str | os.PathLike, image: np.ndarray) -> None:
    """Write a float image as a 32-bit float EXR, atomically (a failed write leaves no half file).

    Args:
        path: the target, ending in .exr.
        image: (H, W, 3) RGB or (H, W, 4) RGBA; stored as float32. Row 0 is the top row.
    Raises:
        InputError: a bad shape or suffix, or OpenCV cannot write EXR here.
    """
    path = Path(path)
    if path.suffix.lower() != ".exr":
        raise InputError(f"{path}: an ST map is written as OpenEXR; give a file name ending in .exr")
    image = np.asarray(image, dtype=np.float32)
    if image.ndim != 3 or image.shape[2] not in (3, 4):
        raise InputError(f"an EXR image must be (H, W, 3) or (H, W, 4), not {image.shape}")
    bgr = image[..., [2, 1, 0, 3]] if image.shape[2] == 4 else image[..., ::-1]
    with atomic_path(path) as tmp:  # the folder is checked first; a failed or interrupted write leaves nothing
        try:
            ok = cv2.imwrite(str(tmp), np.ascontiguousarray(bgr), [cv2.IMWRITE_EXR_TYPE, cv2.IMWRITE_EXR_TYPE_FLOAT])
        except cv2.error as error:
            ok, detail = False, str(error).strip().splitlines()[-1]
        else:
            detail = "OpenCV returned False"
        if not ok:
            raise InputError(
                f"could not write {path}: {detail}. OpenCV writes EXR only with OPENCV_IO_ENABLE_OPENEXR=1 "
                f"set before cv2 is first used (it is {os.environ.get('OPENCV_IO_ENABLE_OPENEXR')!r})"
            )


def read_exr(path: str | os.PathLike) -> np.ndarray:
    """Read an EXR file as float32, (H, W, C) in RGB(A) order, row 0 the top row.

    Raises:
        InputError: the file is missing or not an image OpenCV can read.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"cannot read {path}: no such file")
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise InputError(f"{path} is not an EXR image OpenCV can read (is OPENCV_IO_ENABLE_OPENEXR=1?)")
    image = image.astype(np.float32, copy=False)
    if image.ndim == 2:
        return image[..., None]
    if image.shape[2] == 4:
        return image[..., [2, 1, 0, 3]]
    return image[..., ::-1]
