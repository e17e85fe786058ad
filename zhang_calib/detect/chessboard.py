"""Chessboard corners: findChessboardCornersSB, then the classic detector; cornerSubPix at full size."""
from __future__ import annotations

import cv2
import numpy as np

from ..core.patterns import BoardSpec
from .errors import BoardNotFoundError
from .ordering import canonical_order
from .refine import chessboard_half_window, downscale, refine_corners, square_size_px, to_full_resolution

# SB without CALIB_CB_ACCURACY: its sub-pixel step is replaced by cornerSubPix on the full picture
# anyway (docs/detection.md), and ACCURACY costs about 2.5x the time. NORMALIZE_IMAGE equalises the
# histogram first, which helps dim and low-contrast photos.
SB_FLAGS = cv2.CALIB_CB_NORMALIZE_IMAGE
CLASSIC_FLAGS = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE


def find_chessboard(gray: np.ndarray, spec: BoardSpec) -> np.ndarray:
    """The chessboard's inner corners in ``spec.object_points()`` order.

    Args:
        gray: (H, W) uint8, the full picture.
    Returns:
        (cols * rows, 2) float64 pixels.
    Raises:
        BoardNotFoundError: neither detector found the whole board.
    """
    small, factors = downscale(gray)
    size = spec.pattern_size
    found, corners = cv2.findChessboardCornersSB(small, size, flags=SB_FLAGS)
    if not found:
        found, corners = cv2.findChessboardCorners(small, size, flags=CLASSIC_FLAGS)
    if not found or corners is None or len(corners) != spec.point_count:
        raise BoardNotFoundError(
            f"no {spec.cols} x {spec.rows} chessboard found; the whole board must be in the photo, and "
            "--cols/--rows count inner corners (squares minus one)"
        )
    points = to_full_resolution(corners.reshape(-1, 2), factors)
    points = canonical_order(points, "chessboard", spec.cols, spec.rows, gray)
    half = chessboard_half_window(square_size_px(spec.object_points(), points, spec.square))
    return refine_corners(gray, points, half)
