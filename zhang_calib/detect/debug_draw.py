"""Debug pictures: each photo with its detected points drawn and numbered (``--debug-dir``)."""
from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from ..core.files import atomic_path

#: debug pictures are shrunk to this long side: numbers stay legible and the files small.
DEBUG_LONG_SIDE = 2000


def draw_detection(gray: np.ndarray, points: np.ndarray | None, ids: np.ndarray | None, caption: str) -> np.ndarray:
    """A BGR picture: the photo in grey, the points as green rings with their ids, the caption on top.

    Args:
        gray: (H, W) uint8; points: (M, 2) pixels or None; ids: (M,) or None.
    """
    scale = min(1.0, DEBUG_LONG_SIDE / max(gray.shape))
    small = cv2.resize(gray, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA) if scale < 1 else gray
    canvas = cv2.cvtColor(small, cv2.COLOR_GRAY2BGR)
    size = max(canvas.shape[:2])
    font = max(0.35, size / 1800)
    if points is not None and len(points):
        shift = 4  # sub-pixel drawing: OpenCV takes fixed-point coordinates with 4 fraction bits
        for k, (x, y) in enumerate((np.asarray(points) + 0.5) * scale - 0.5):
            centre = (int(round(x * 16)), int(round(y * 16)))
            cv2.circle(canvas, centre, int(max(3, size / 250) * 16), (0, 200, 0), 1, cv2.LINE_AA, shift)
            label = str(int(ids[k])) if ids is not None else str(k)
            cv2.putText(canvas, label, (int(x) + 4, int(y) - 4), cv2.FONT_HERSHEY_SIMPLEX, font, (0, 0, 255), 1,
                        cv2.LINE_AA)
        x0, y0 = (np.asarray(points[0]) + 0.5) * scale - 0.5
        cv2.circle(canvas, (int(x0), int(y0)), int(max(6, size / 120)), (255, 0, 0), 2, cv2.LINE_AA)  # point 0
    for dy, colour, width in ((0, (255, 255, 255), 4), (0, (0, 0, 0), 1)):
        cv2.putText(canvas, caption, (10, int(30 * font * 1.5) + dy), cv2.FONT_HERSHEY_SIMPLEX, font * 1.2, colour,
                    width, cv2.LINE_AA)
    return canvas


def write_debug_image(debug_dir: str | os.PathLike, name: str, picture: np.ndarray) -> Path:
    """``DIR/<photo name>.debug.jpg``, written through imencode + tofile (any path, any OS)."""
    folder = Path(debug_dir)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / (name.replace("/", "_").replace("\\", "_") + ".debug.jpg")
    ok, encoded = cv2.imencode(".jpg", picture, [cv2.IMWRITE_JPEG_QUALITY, 90])
    if ok:
        with atomic_path(path) as tmp:
            encoded.tofile(str(tmp))
    return path
