"""ChArUco corners with ids (OpenCV 4.11's CharucoDetector), then cornerSubPix at full size.

Partial views count: each corner keeps the id OpenCV gives it, which is its index in
``BoardSpec.object_points()``. CharucoDetector's own corners were measured about half a pixel off
on each axis (docs/detection.md), so every corner is placed again by cornerSubPix.
"""
from __future__ import annotations

from functools import lru_cache

import cv2
import numpy as np

from ..core.patterns import BoardSpec
from ..core.validation import collinear
from .errors import BoardNotFoundError
from .refine import chessboard_half_window, downscale, refine_corners, square_size_px, to_full_resolution

#: fewer corners than this, and a view cannot constrain a homography with any redundancy.
MIN_CORNERS = 6


def make_board(spec: BoardSpec) -> "cv2.aruco.CharucoBoard":
    """OpenCV's CharucoBoard for a charuco spec (also used to draw the printable sheet)."""
    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, spec.dictionary))
    board = cv2.aruco.CharucoBoard((spec.cols, spec.rows), spec.square, spec.marker, dictionary)
    board.setLegacyPattern(bool(spec.legacy))
    return board


@lru_cache(maxsize=4)
def _detector(spec: BoardSpec) -> "cv2.aruco.CharucoDetector":
    # OpenCV's default minMarkers = 2 stays: with 1, corners under an occluding patch and just outside
    # the frame were reported too (measured), extrapolated from one marker.
    return cv2.aruco.CharucoDetector(make_board(spec))


def find_charuco(gray: np.ndarray, spec: BoardSpec) -> tuple[np.ndarray, np.ndarray]:
    """The ChArUco corners the photo shows.

    Args:
        gray: (H, W) uint8, the full picture.
    Returns:
        points (M, 2) float64 pixels and ids (M,) int, sorted by id.
    Raises:
        BoardNotFoundError: under MIN_CORNERS corners, or all of them on one line.
    """
    small, factors = downscale(gray)
    corners, ids, _, marker_ids = _detector(spec).detectBoard(small)
    count = 0 if ids is None else len(ids)
    if count < MIN_CORNERS:
        markers = 0 if marker_ids is None else len(marker_ids)
        raise BoardNotFoundError(
            f"only {count} ChArUco corner(s) found ({markers} marker(s)); at least {MIN_CORNERS} are needed. "
            f"Check --dictionary ({spec.dictionary}), --squares-x/--squares-y and --legacy"
        )
    ids = ids.reshape(-1).astype(int)
    order = np.argsort(ids)
    ids = ids[order]
    points = to_full_resolution(corners.reshape(-1, 2)[order], factors)
    object_points = spec.object_points()[ids]
    if collinear(object_points):
        raise BoardNotFoundError(f"the {count} ChArUco corners found all lie on one line; they fix no pose")
    clear = (spec.square - spec.marker) / (2 * spec.square)  # marker edges start this far from a corner
    half = chessboard_half_window(square_size_px(object_points, points, spec.square), clear)
    return refine_corners(gray, points, half), ids
