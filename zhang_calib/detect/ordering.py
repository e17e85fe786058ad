"""A stable point order for grid patterns, so a rotated board does not silently flip its pose.

OpenCV's grid detectors may start their row-major order at any corner of the grid. We reorder their
output to one canonical labelling (docs/detection.md, "Point order"):

1. **Front side.** The board is seen from its printed side, so in the image (y down) the turn from
   the first row's direction to the first column's direction is clockwise: cross(row, column) > 0.
   A mirrored labelling is the board "seen from behind"; we mirror it back.
2. **Which end is point 0** (the 180-degree ambiguity that is left):
   - chessboard with ``cols + rows`` odd (9 x 6, the recommended kind): the corner square at point 0
     is black. The first inner square (points 0, 1, cols, cols+1) then is dark and the last one light,
     and we compare the two in the image. This survives any rotation of the board.
   - asymmetric circles with an odd number of rows (4 x 11): no 180-degree symmetry; the front-side
     rule settles everything.
   - symmetric patterns (chessboard with ``cols + rows`` even, symmetric circle grids): the board
     looks the same turned by 180 degrees, so no image can tell; point 0 is put at the end nearer
     the top of the image (then the left). Such poses can be 180 degrees off; avoid these boards.
   - ``cols == rows`` adds a 90-degree symmetry that no rule fixes: refused in docs, warned about here.

ChArUco needs none of this: every corner's id comes from the markers around it.
"""
from __future__ import annotations

import cv2
import numpy as np


def _grid(points: np.ndarray, cols: int, rows: int) -> np.ndarray:
    return points.reshape(rows, cols, 2)


def _front_side(grid: np.ndarray) -> bool:
    along_row = grid[0, -1] - grid[0, 0]
    along_col = grid[-1, 0] - grid[0, 0]
    return float(along_row[0] * along_col[1] - along_row[1] * along_col[0]) > 0


def _mean_in_quad(gray: np.ndarray, quad: np.ndarray) -> float:
    """Mean grey inside the middle half of a quadrilateral (4, 2): away from edges and blur."""
    centre = quad.mean(axis=0)
    inner = centre + 0.5 * (quad - centre)
    vertices = np.round(inner * 16).astype(np.int32)  # 1/16 px (fillConvexPoly's shift of 4)
    # Drawn on the part of the picture around the quad only: the same pixels, shifted by whole pixels.
    height, width = gray.shape[:2]
    x0, y0 = (max(int(v) // 16 - 2, 0) for v in vertices.min(axis=0))
    x1, y1 = (max(int(v) // 16 + 3, 0) for v in vertices.max(axis=0))
    x1, y1 = min(x1, width), min(y1, height)
    mask = np.zeros((max(y1 - y0, 0), max(x1 - x0, 0)), np.uint8)
    if mask.size:
        cv2.fillConvexPoly(mask, vertices - np.int32([16 * x0, 16 * y0]), 255, cv2.LINE_8, 4)
    if not mask.any():
        return float(gray[int(round(centre[1])), int(round(centre[0]))])
    return float(cv2.mean(np.ascontiguousarray(gray[y0:y1, x0:x1]), mask)[0])


def _first_square_is_dark(gray: np.ndarray, grid: np.ndarray) -> bool:
    first = np.array([grid[0, 0], grid[0, 1], grid[1, 1], grid[1, 0]])
    last = np.array([grid[-1, -1], grid[-1, -2], grid[-2, -2], grid[-2, -1]])
    return _mean_in_quad(gray, first) < _mean_in_quad(gray, last)


def _top_left_first(grid: np.ndarray) -> bool:
    first, last = grid[0, 0], grid[-1, -1]
    return (first[1], first[0]) <= (last[1], last[0])


def canonical_order(points: np.ndarray, kind: str, cols: int, rows: int, gray: np.ndarray | None = None):
    """Reorder a detector's (cols*rows, 2) row-major points into the canonical labelling above.

    Args:
        points: (N, 2) pixels as the detector returned them (N = cols * rows).
        kind: "chessboard", "circles" or "acircles".
        gray: the (H, W) image, needed for the chessboard's colour rule.
    Returns:
        (N, 2) pixels, point k matching ``BoardSpec.object_points()[k]``.
    """
    grid = _grid(np.asarray(points, dtype=float), cols, rows)
    if not _front_side(grid):
        # acircles: only the top-bottom mirror maps the grid onto itself, and only with odd rows (with
        # even rows no mirrored labelling can come out of a detector); for the others either mirror
        # does, and step 2 chooses between the two results.
        if kind != "acircles":
            grid = grid[:, ::-1]
        elif rows % 2 == 1:
            grid = grid[::-1]
    if kind == "acircles" and rows % 2 == 1:
        pass  # settled by the front-side rule
    elif kind == "chessboard" and (cols + rows) % 2 == 1 and gray is not None:
        if not _first_square_is_dark(gray, grid):
            grid = grid[::-1, ::-1]
    elif not _top_left_first(grid):
        grid = grid[::-1, ::-1]
    return np.ascontiguousarray(grid.reshape(-1, 2))


def ambiguity(kind: str, cols: int, rows: int) -> str | None:
    """A sentence when the pattern's own symmetry makes the pose ambiguous, else None."""
    if kind == "charuco":
        return None
    if cols == rows:
        return (f"a {cols} x {rows} {kind} is square, so it looks the same turned by 90 degrees and its "
                "pose can be off by a quarter turn; use different counts, e.g. 9 x 6")
    if kind == "chessboard" and (cols + rows) % 2 == 0:
        return (f"a {cols} x {rows} chessboard looks the same turned by 180 degrees (cols + rows is even), "
                "so its pose can be off by a half turn; use counts with an odd sum, e.g. 9 x 6")
    if kind == "circles":
        return (f"a symmetric {cols} x {rows} circle grid looks the same turned by 180 degrees, so its pose "
                "can be off by a half turn; use an asymmetric grid (acircles, odd rows) or ChArUco")
    if kind == "acircles" and rows % 2 == 0:
        return (f"an asymmetric grid with an even number of rows ({rows}) looks the same turned by 180 "
                "degrees; use an odd number of rows, e.g. 4 x 11")
    return None
