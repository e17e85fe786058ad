"""Circle grids, symmetric and asymmetric: OpenCV's findCirclesGrid finds the grid, then every centre
is placed again at full resolution (circle_centres.py).

Finding the grid tries OpenCV's own default pipeline first, so a photo that OpenCV's default
``findCirclesGrid`` finds is always found (docs/detection.md, "Circle grids"):

1. the default blob detector on the photo itself (photos up to ``CIRCLES_LONG_SIDE``), or on a copy
   of that size;
2. the large-circle detector (area limits that grow with the picture) on that copy;
3. both again on smaller copies (``SMALLER_LONG_SIDES``): on 20 phone photos (1960 x 4032) of a
   4 x 11 grid on a wooden floor, OpenCV's default found none at full size, the default and the
   large-circle detector 7 and 10 at 2400 px, and both all 20 at 640 px;
4. OpenCV's clustering grid finder (``CALIB_CB_CLUSTERING``, "more robust to perspective
   distortions but much more sensitive to background clutter") on the first copy: it found a steep
   (52 degree) rendered view that every other attempt missed;
5. for photos larger than ``CIRCLES_LONG_SIDE``, the default detector on the full picture, last,
   because there it rarely succeeds (circles above its 5000 px^2 area limit) and costs the most.

Where the grid was found only sets which circle is which; the centres come from the full picture.
"""
from __future__ import annotations

import cv2
import numpy as np

from ..core.patterns import BoardSpec
from .circle_centres import refine_circle_centres
from .errors import BoardNotFoundError
from .ordering import canonical_order
from .refine import downscale, to_full_resolution

#: the long side of the first copy searched; photos up to this size are searched as they are.
CIRCLES_LONG_SIDE = 2400
#: then copies of these long sides, for photos larger than each.
SMALLER_LONG_SIDES = (1600, 1000, 640)


def _large_circle_detector(image_area: int) -> "cv2.SimpleBlobDetector":
    params = cv2.SimpleBlobDetector_Params()
    # OpenCV's default maxArea (5000 px^2) loses the circles of a board that fills a large photo, and
    # its minArea (25) the circles of a small one.
    params.minArea = 9
    params.maxArea = max(5000.0, 0.05 * image_area)
    return cv2.SimpleBlobDetector_create(params)


def _search(picture: np.ndarray, spec: BoardSpec, flags: int, large: bool) -> np.ndarray | None:
    """(N, 2) centres in the detector's order on `picture`, or None. large: the large-circle detector
    instead of OpenCV's default one."""
    if large:
        found, centres = cv2.findCirclesGrid(picture, spec.pattern_size, flags=flags,
                                             blobDetector=_large_circle_detector(picture.size))
    else:
        found, centres = cv2.findCirclesGrid(picture, spec.pattern_size, flags=flags)
    if not found or centres is None or len(centres) != spec.point_count:
        return None
    return centres.reshape(-1, 2).astype(np.float64)


def _attempts(gray: np.ndarray):
    """(picture, factors, large, clustering) to try in turn: the order in the module docstring."""
    first, factors = downscale(gray, CIRCLES_LONG_SIDE)
    yield first, factors, False, False
    yield first, factors, True, False
    long_side = max(first.shape[:2])
    for side in SMALLER_LONG_SIDES:
        if side < long_side:
            small, small_factors = downscale(gray, side)
            yield small, small_factors, False, False
            yield small, small_factors, True, False
    yield first, factors, False, True
    if factors != (1.0, 1.0):
        yield gray, (1.0, 1.0), False, False


def find_grid(gray: np.ndarray, spec: BoardSpec) -> np.ndarray:
    """The grid's centres as found (not refined), full-resolution pixels, in ``spec.object_points()``
    order. Raises BoardNotFoundError."""
    grid = cv2.CALIB_CB_ASYMMETRIC_GRID if spec.type == "acircles" else cv2.CALIB_CB_SYMMETRIC_GRID
    for picture, factors, large, clustering in _attempts(gray):
        centres = _search(picture, spec, grid | (cv2.CALIB_CB_CLUSTERING if clustering else 0), large)
        if centres is not None:
            points = to_full_resolution(centres, factors)
            return canonical_order(points, spec.type, spec.cols, spec.rows)
    kind = "asymmetric circle grid" if spec.type == "acircles" else "circle grid"
    raise BoardNotFoundError(
        f"no {spec.cols} x {spec.rows} {kind} found; the whole grid must be in the photo, and --cols "
        "counts circles per row, --rows the rows"
    )


def find_circles(gray: np.ndarray, spec: BoardSpec) -> np.ndarray:
    """The circle centres in ``spec.object_points()`` order: the projected circle centres.

    Args:
        gray: (H, W) uint8, dark circles on a light sheet.
    Returns:
        (cols * rows, 2) float64 pixels.
    Raises:
        BoardNotFoundError: the whole grid was not found.
    """
    found = find_grid(gray, spec)
    centres, _ = refine_circle_centres(gray, found, spec.object_points())
    return centres
