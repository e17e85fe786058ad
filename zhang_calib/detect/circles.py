"""Circle grids, symmetric and asymmetric (OpenCV's findCirclesGrid)."""
from __future__ import annotations

import cv2
import numpy as np

from ..core.patterns import BoardSpec
from .errors import BoardNotFoundError
from .ordering import canonical_order
from .refine import downscale, to_full_resolution

#: circle grids are found on a larger copy than chessboards: their centres are not refined again at
#: full resolution, so the copy sets their precision.
CIRCLES_LONG_SIDE = 2400


def _blob_detector(image_area: int) -> "cv2.SimpleBlobDetector":
    params = cv2.SimpleBlobDetector_Params()
    # OpenCV's default maxArea (5000 px) loses the circles of a board that fills a large photo.
    params.minArea = 9
    params.maxArea = max(5000.0, 0.05 * image_area)
    return cv2.SimpleBlobDetector_create(params)


def find_circles(gray: np.ndarray, spec: BoardSpec) -> np.ndarray:
    """The circle centres in ``spec.object_points()`` order.

    Args:
        gray: (H, W) uint8, dark circles on a light sheet.
    Returns:
        (cols * rows, 2) float64 pixels.
    Raises:
        BoardNotFoundError: the whole grid was not found.
    """
    small, factors = downscale(gray, CIRCLES_LONG_SIDE)
    flags = cv2.CALIB_CB_ASYMMETRIC_GRID if spec.type == "acircles" else cv2.CALIB_CB_SYMMETRIC_GRID
    found, centres = cv2.findCirclesGrid(small, spec.pattern_size, flags=flags,
                                         blobDetector=_blob_detector(small.size))
    if not found or centres is None or len(centres) != spec.point_count:
        kind = "asymmetric circle grid" if spec.type == "acircles" else "circle grid"
        raise BoardNotFoundError(
            f"no {spec.cols} x {spec.rows} {kind} found; the whole grid must be in the photo, and --cols "
            "counts circles per row, --rows the rows"
        )
    points = to_full_resolution(centres.reshape(-1, 2), factors)
    return canonical_order(points, spec.type, spec.cols, spec.rows)
