"""The board's picture and the rectangle it covers, as numpy (no bpy, so it is testable anywhere).

With a pattern spec this is the printed pattern itself (targets.raster.render_pattern: the same
shapes the PDF/SVG sheets print, area-exact), with one square of white paper around it, so detectors
see the white border they need. Board coordinates are metres, x along a row, y down the rows.
"""
from __future__ import annotations

import numpy as np

from ...core.patterns import BoardSpec

MARGIN_SQUARES = 1.0


def board_picture(spec: BoardSpec | None, object_points: np.ndarray, pixels_per_square: int = 96):
    """(image, extent): image (H, W) float in [0, 1], row 0 at y_min; extent (x_min, y_min, x_max, y_max)
    in board metres, the rectangle the image covers exactly."""
    if spec is not None:
        from ...targets.raster import render_pattern

        image, px_per_m, (x0, y0) = render_pattern(spec, pixels_per_square, MARGIN_SQUARES)
        height, width = image.shape
        return image.astype(float) / 255.0, (x0, y0, x0 + width / px_per_m, y0 + height / px_per_m)
    return _dots_picture(object_points, pixels_per_square)


def pattern_extent(spec: BoardSpec | None, object_points: np.ndarray) -> tuple[float, float, float, float]:
    """(x_min, y_min, x_max, y_max), board metres: the pattern itself, without the paper around it.

    What a real board shows for sure: its margin of white paper may be narrower than the picture's
    (MARGIN_SQUARES), or trimmed. Bare point lists: the points' own extent.
    """
    if spec is None:
        low, high = object_points.min(axis=0), object_points.max(axis=0)
        return float(low[0]), float(low[1]), float(high[0]), float(high[1])
    _, (x0, y0, x1, y1) = board_picture(spec, object_points)
    margin = MARGIN_SQUARES * spec.square
    return x0 + margin, y0 + margin, x1 - margin, y1 - margin


def _dots_picture(points: np.ndarray, pixels_per_step: int):
    """Bare point lists (no spec, e.g. Zhang's data): a small dot at each point on white."""
    step = _spacing(points)
    lo, hi = points.min(axis=0) - step, points.max(axis=0) + step
    width = max(8, int(round((hi[0] - lo[0]) / step * pixels_per_step)))
    height = max(8, int(round((hi[1] - lo[1]) / step * pixels_per_step)))
    xs = lo[0] + (np.arange(width) + 0.5) * (hi[0] - lo[0]) / width
    ys = lo[1] + (np.arange(height) + 0.5) * (hi[1] - lo[1]) / height
    X, Y = np.meshgrid(xs, ys)
    image = np.ones(X.shape)
    radius = 0.1 * step
    for cx, cy in points:
        image[(X - cx) ** 2 + (Y - cy) ** 2 <= radius * radius] = 0.0
    return image, (lo[0], lo[1], hi[0], hi[1])


def _spacing(points: np.ndarray) -> float:
    if len(points) < 2:
        return 0.01
    d = np.linalg.norm(points[1:] - points[:1], axis=1)
    return float(d[d > 0].min()) if np.any(d > 0) else 0.01
