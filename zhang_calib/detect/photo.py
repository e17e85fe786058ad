"""One photo to one result: read, detect (or take the cache's answer), draw the debug picture.

``detect_photo`` runs in the worker processes, so it takes and returns plain, picklable values and
never raises: every failure becomes a status with a reason.
"""
from __future__ import annotations

import os
from typing import Any

import cv2
import numpy as np

from ..core.patterns import BoardSpec
from .cache import cache_key, load_entry, store_entry
from .charuco import find_charuco
from .chessboard import find_chessboard
from .circles import find_circles
from .debug_draw import draw_detection, write_debug_image
from .errors import BoardNotFoundError
from .image_io import UnreadableImageError, decode_image, read_bytes, to_gray8

DETECTED, NOT_DETECTED, UNREADABLE, WRONG_SIZE = "detected", "not detected", "unreadable", "wrong size"


def detect_in_gray(gray: np.ndarray, spec: BoardSpec) -> tuple[np.ndarray, np.ndarray]:
    """The pattern's points in one (H, W) uint8 picture.

    Returns:
        points (M, 2) float64 pixels and ids (M,) int indices into ``spec.object_points()``.
    Raises:
        BoardNotFoundError: with the reason.
    """
    if spec.type == "charuco":
        return find_charuco(gray, spec)
    points = find_chessboard(gray, spec) if spec.type == "chessboard" else find_circles(gray, spec)
    return points, np.arange(len(points))


def detect_photo(path: str, name: str, spec_json: dict[str, Any], cache_dir: str | None = None,
                 debug_dir: str | None = None) -> dict[str, Any]:
    """Detect the pattern in one photo file.

    Returns:
        {"name", "path", "status" (detected | not detected | unreadable), "points" [[u, v]...],
        "ids" [...], "image_size" [W, H] or None, "reason", "cached" bool}.
    """
    spec = BoardSpec.from_json(spec_json)
    result: dict[str, Any] = {"name": name, "path": path, "status": UNREADABLE, "points": [], "ids": [],
                              "image_size": None, "reason": "", "cached": False}
    try:
        data = read_bytes(path)
    except UnreadableImageError as error:
        result["reason"] = str(error)
        return result
    key = cache_key(data, spec) if cache_dir else None
    entry = load_entry(cache_dir, key) if key else None
    if entry is not None and not debug_dir:
        result.update(entry, name=name, path=path, cached=True)
        return result
    try:
        gray = to_gray8(decode_image(data, name))
    except UnreadableImageError as error:
        result["reason"] = str(error)
        if key:
            store_entry(cache_dir, key, {k: result[k] for k in ("status", "points", "ids", "image_size", "reason")})
        return result
    result["image_size"] = [int(gray.shape[1]), int(gray.shape[0])]
    if entry is not None:  # cached points, but the debug picture needs the pixels
        result.update(entry, name=name, path=path, cached=True)
    else:
        try:
            points, ids = detect_in_gray(gray, spec)
            result.update(status=DETECTED, points=points.tolist(), ids=[int(i) for i in ids],
                          reason=f"{len(ids)} of {spec.point_count} points")
        except BoardNotFoundError as error:
            result.update(status=NOT_DETECTED, reason=str(error))
        except Exception as error:  # noqa: BLE001
            # A detector crash on one odd photo (an OpenCV assertion, a degenerate grid) must not end
            # the run or lose the other photos: the photo is reported instead, with OpenCV's last line.
            lines = str(error).strip().splitlines() or [type(error).__name__]
            result.update(status=NOT_DETECTED, reason=f"detection failed: {lines[-1]}")
        if key:
            store_entry(cache_dir, key, {k: result[k] for k in ("status", "points", "ids", "image_size", "reason")})
    if debug_dir:
        points = np.asarray(result["points"], float).reshape(-1, 2)
        caption = f"{name}: {result['status']}" + (f" ({result['reason']})" if result["reason"] else "")
        write_debug_image(debug_dir, name, draw_detection(gray, points, np.asarray(result["ids"]), caption))
    return result


def worker_init() -> None:
    """Each worker process runs OpenCV on one thread: the pool already keeps every core busy."""
    cv2.setNumThreads(1)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
