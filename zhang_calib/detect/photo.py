"""One photo to one result: read, detect (or take the cache's answer), draw the debug picture.

``detect_photo`` runs in the worker processes, so it takes plain values, returns a picklable
``PhotoRecord`` and never raises: every failure becomes a status with a reason.
"""
from __future__ import annotations

import os
from typing import Any

import cv2
import numpy as np

from ..core.lens.image_circle import thumbnail_size
from ..core.patterns import BoardSpec
from ..core.views import DETECTED, NOT_DETECTED, PhotoRecord
from .cache import cache_key, load_entry, store_entry
from .charuco import find_charuco
from .chessboard import find_chessboard_corners
from .corner_symmetry import refine_grid
from .circles import find_circles
from .marked_chessboard import find_marked_chessboard
from .debug_draw import draw_detection, write_debug_image
from .errors import BoardNotFoundError
from .image_io import UnreadableImageError, decode_image, read_bytes, to_gray8


def detect_in_gray(gray: np.ndarray, spec: BoardSpec, symmetry: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """The pattern's points in one (H, W) uint8 picture (`symmetry`: as `detect_points`).

    Returns:
        points (M, 2) float64 pixels and ids (M,) int indices into ``spec.object_points()``.
    Raises:
        BoardNotFoundError: with the reason.
    """
    points, ids, _ = detect_points(gray, spec, symmetry)
    return points, ids


def detect_points(gray: np.ndarray, spec: BoardSpec, symmetry: bool = True
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """`detect_in_gray` and each point's estimated precision: (M,) px per coordinate, or None where the
    detector does not estimate it (ChArUco, circle grids, chessboards with `symmetry` False: corners
    left where cornerSubPix put them). A chessboard corner the symmetry fit could not place keeps
    cornerSubPix's position and is given the largest precision of its view (if none was placed, the
    view has none)."""
    if spec.type == "charuco":
        return (*find_charuco(gray, spec), None)
    if spec.markers:  # a board larger than the frame, numbered by its marker dots
        return (*find_marked_chessboard(gray, spec), None)
    if spec.type != "chessboard":
        points = find_circles(gray, spec)
        return points, np.arange(len(points)), None
    points, std = find_chessboard_corners(gray, spec, symmetry)
    return points, np.arange(len(points)), _view_std(std)


def _view_std(std: np.ndarray) -> np.ndarray | None:
    """A view's precisions: a corner without one (NaN) gets the view's largest; None if none has one."""
    known = np.isfinite(std)
    return np.where(known, std, std[known].max()) if known.any() else None


def place_chessboard(gray: np.ndarray, points: np.ndarray, spec: BoardSpec) -> tuple[np.ndarray, np.ndarray | None]:
    """A whole chessboard's corners as cornerSubPix placed them (``spec.object_points()`` order),
    placed again by the point-symmetry fit as `detect_points` places a photo's, with their precision
    by its rule: a clip's chosen frames then have a still's corners (detect/video.py)."""
    fit = refine_grid(gray, np.asarray(points, float), spec.rows, spec.cols)
    return fit.points, _view_std(fit.std_px)


def thumbnail(gray: np.ndarray) -> np.ndarray:
    """The photo's small grey thumbnail, area-averaged, from which the image circle is found."""
    return cv2.resize(gray, thumbnail_size((gray.shape[1], gray.shape[0])), interpolation=cv2.INTER_AREA)


def detect_photo(path: str, view_name: str, spec_json: dict[str, Any], cache_dir: str | None = None,
                 debug_dir: str | None = None) -> PhotoRecord:
    """Detect the pattern in one photo file; never raises: every failure is the record's status and reason."""
    spec = BoardSpec.from_json(spec_json)
    record = PhotoRecord(view_name, path)
    try:
        data = read_bytes(path)
    except UnreadableImageError as error:
        record.reason = str(error)
        return record
    key = cache_key(data, spec) if cache_dir else None
    entry = load_entry(cache_dir, key) if key else None
    if entry is not None and not debug_dir and "thumbnail" in entry:
        return PhotoRecord.from_outcome(view_name, path, entry, cached=True)
    try:
        gray = to_gray8(decode_image(data, view_name))
    except UnreadableImageError as error:
        record.reason = str(error)
        if key:
            store_entry(cache_dir, key, record.outcome())
        return record
    if entry is not None:  # cached points, but the debug picture (or an older entry's thumbnail) needs the pixels
        record = PhotoRecord.from_outcome(view_name, path, entry, cached=True)
        if record.thumbnail is None:
            record.thumbnail = thumbnail(gray)
            store_entry(cache_dir, key, record.outcome())
    else:
        record.image_size = (int(gray.shape[1]), int(gray.shape[0]))
        record.thumbnail = thumbnail(gray)
        try:
            points, ids, std = detect_points(gray, spec)
            record.status, record.points, record.ids = DETECTED, points, np.asarray(ids, dtype=int)
            record.std_px = std
            record.reason = f"{len(ids)} of {spec.point_count} points"
        except BoardNotFoundError as error:
            record.status, record.reason = NOT_DETECTED, str(error)
        except Exception as error:  # noqa: BLE001
            # A detector crash on one odd photo (an OpenCV assertion, a degenerate grid) must not end
            # the run or lose the other photos: the photo is reported instead, with OpenCV's last line.
            lines = str(error).strip().splitlines() or [type(error).__name__]
            record.status, record.reason = NOT_DETECTED, f"detection failed: {lines[-1]}"
        if key:
            store_entry(cache_dir, key, record.outcome())
    if debug_dir:
        caption = f"{view_name}: {record.label}" + (f" ({record.reason})" if record.reason else "")
        write_debug_image(debug_dir, view_name, draw_detection(gray, record.points, record.ids, caption))
    return record


def worker_init() -> None:
    """Each worker process runs OpenCV on one thread: the pool already keeps every core busy. Ctrl-C
    reaches the whole process group: the main process cancels and ends the pool, so a worker ignores
    it rather than dying with a traceback of its own."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    cv2.setNumThreads(1)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
