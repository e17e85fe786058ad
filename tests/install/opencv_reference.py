"""An independent reference for the sample photos: OpenCV's own detection and calibrateCamera.

Our pipeline (detection, Zhang's closed form, our refinement) should land close to it; the tests use
it to catch a calibration that is self-consistent but wrong (e.g. a swapped axis or unit).
"""
from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

COLS, ROWS, SQUARE_M = 9, 6, 0.025


@functools.lru_cache(maxsize=None)
def opencv_calibration(folder: str) -> dict:
    """{"K": (3, 3) px, "dist": (5,) OpenCV order, "rms_px", "views": [stem]} for a folder of photos."""
    import cv2

    board = np.zeros((ROWS * COLS, 3), np.float32)
    board[:, :2] = np.mgrid[0:COLS, 0:ROWS].T.reshape(-1, 2) * SQUARE_M
    object_points, image_points, names, size = [], [], [], None
    for path in sorted(Path(folder).glob("*.jpg")):
        gray = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        found, corners = cv2.findChessboardCorners(gray, (COLS, ROWS))
        if not found:
            continue
        corners = cv2.cornerSubPix(gray, corners, (11, 11), (-1, -1),
                                   (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 1e-3))
        object_points.append(board)
        image_points.append(corners)
        names.append(path.stem)
        size = gray.shape[::-1]
    rms, K, dist, _, _ = cv2.calibrateCamera(object_points, image_points, size, None, None)
    return {"K": K, "dist": dist.ravel(), "rms_px": float(rms), "views": names}


def assert_close_to_opencv(K, folder: Path) -> None:
    """fx, fy within 1% and the principal point within 4 px of OpenCV's (640x480 photos, 12 views:
    the two pipelines differ in corner refinement, and OpenCV's own std on cx, cy here is ~1-2 px)."""
    ref = opencv_calibration(str(folder))["K"]
    K = np.asarray(K)
    assert abs(K[0, 0] / ref[0, 0] - 1) < 0.01 and abs(K[1, 1] / ref[1, 1] - 1) < 0.01, (K, ref)
    assert abs(K[0, 2] - ref[0, 2]) < 4 and abs(K[1, 2] - ref[1, 2]) < 4, (K, ref)
