"""The pattern's printed area and its picture, as numpy arrays (no bpy, so it is testable anywhere).

The board frame is the one `BoardSpec.object_points` uses (metres, x along a row, y down the rows).
`board_extent` is the rectangle of the board that the plane mesh covers; `board_image` draws the
pattern over exactly that rectangle, row 0 at y = y_min.
"""
from __future__ import annotations

import numpy as np

from ...core.patterns import BoardSpec


def board_extent(spec: BoardSpec | None, object_points: np.ndarray) -> tuple[float, float, float, float]:
    """(x_min, y_min, x_max, y_max) of the printed pattern in board coordinates, metres.

    Chessboard: the inner corners plus one square all round ((cols+1) x (rows+1) squares). ChArUco:
    its cols x rows squares from the outer corner at (0, 0). Circle grids: one spacing beyond the outer
    centres. Without a spec, the points' bounding box plus 5 %.
    """
    if spec is None:
        lo, hi = object_points.min(axis=0), object_points.max(axis=0)
        pad = 0.05 * max(hi - lo) if len(object_points) > 1 else 0.01
        return (lo[0] - pad, lo[1] - pad, hi[0] + pad, hi[1] + pad)
    s = spec.square
    if spec.type == "charuco":
        return (0.0, 0.0, spec.cols * s, spec.rows * s)
    lo, hi = object_points.min(axis=0), object_points.max(axis=0)
    return (lo[0] - s, lo[1] - s, hi[0] + s, hi[1] + s)


def board_image(spec: BoardSpec | None, object_points: np.ndarray, pixels_per_square: int = 96) -> np.ndarray:
    """The pattern over `board_extent`, (H, W) float in [0, 1], row 0 at y_min (white paper, black ink).

    The extent is a whole number of squares for every spec, so each square gets exactly
    `pixels_per_square` pixels and edges fall on pixel boundaries.
    """
    x0, y0, x1, y1 = board_extent(spec, object_points)
    step = spec.square if spec is not None else _spacing(object_points)
    width = max(8, int(round((x1 - x0) / step * pixels_per_square)))
    height = max(8, int(round((y1 - y0) / step * pixels_per_square)))
    # Pixel centres in board metres.
    xs = x0 + (np.arange(width) + 0.5) * (x1 - x0) / width
    ys = y0 + (np.arange(height) + 0.5) * (y1 - y0) / height
    X, Y = np.meshgrid(xs, ys)
    if spec is None:
        return _dots(X, Y, object_points, radius=0.1 * _spacing(object_points))
    s = spec.square
    if spec.type == "chessboard":
        # Square (i, j) spans [(i-1) s, i s]; the top-left square (i = j = 0) is black, as OpenCV draws.
        i = np.floor(X / s + 1e-9).astype(int)
        j = np.floor(Y / s + 1e-9).astype(int)
        return np.where((i + j) % 2 == 0, 0.0, 1.0)
    if spec.type == "charuco":
        return _charuco(spec, width, height)
    radius = (spec.marker or 0.5 * s) / 2
    return _dots(X, Y, object_points, radius)


def _spacing(points: np.ndarray) -> float:
    if len(points) < 2:
        return 0.01
    d = np.linalg.norm(points[1:] - points[:1], axis=1)
    return float(d[d > 0].min()) if np.any(d > 0) else 0.01


def _dots(X, Y, centres, radius) -> np.ndarray:
    image = np.ones(X.shape)
    for cx, cy in centres:
        image[(X - cx) ** 2 + (Y - cy) ** 2 <= radius * radius] = 0.0
    return image


def _charuco(spec: BoardSpec, width: int, height: int) -> np.ndarray:
    """OpenCV's own drawing of the board (cv2.aruco), so the markers are exactly what detection expects."""
    import cv2  # the Blender layer may use OpenCV; the core may not

    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, spec.dictionary))
    board = cv2.aruco.CharucoBoard((spec.cols, spec.rows), spec.square, spec.marker, dictionary)
    if spec.legacy:
        board.setLegacyPattern(True)
    image = board.generateImage((width, height), marginSize=0, borderBits=1)
    return image.astype(float) / 255.0
