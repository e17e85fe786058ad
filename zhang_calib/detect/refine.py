"""Detect on a small copy, refine at full resolution: how large photos stay fast and exact.

A 24 MP photo takes OpenCV's chessboard detector seconds. The detectors only need to *find* the
pattern, so they run on a copy whose long side is at most ``DETECT_LONG_SIDE`` pixels (area-averaged,
so no aliasing), and ``cornerSubPix`` then places every corner on the full-resolution picture.
Coordinates follow docs/conventions.md: pixel centres at integers, so a point x on a copy scaled by
s = W_full / W_small sits at (x + 0.5) s - 0.5 on the full picture.
"""
from __future__ import annotations

import cv2
import numpy as np

#: the long side, pixels, of the copy the detectors search.
DETECT_LONG_SIDE = 1600

#: cornerSubPix stops after 40 iterations or a step under 0.001 px: converged far below the 0.05 px
#: the corners are good for, at a cost of a few milliseconds per board.
SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 40, 0.001)


def downscale(gray: np.ndarray, long_side: int = DETECT_LONG_SIDE):
    """An (h, w) copy whose long side is at most ``long_side``, and the factors (sx, sy) = full / small.

    Returns the picture itself and (1, 1) when it is small enough already.
    """
    height, width = gray.shape[:2]
    scale = long_side / max(width, height)
    if scale >= 1:
        return gray, (1.0, 1.0)
    size = (max(1, round(width * scale)), max(1, round(height * scale)))
    small = cv2.resize(gray, size, interpolation=cv2.INTER_AREA)
    return small, (width / size[0], height / size[1])


def to_full_resolution(points: np.ndarray, factors: tuple[float, float]) -> np.ndarray:
    """(N, 2) pixels on the small copy to (N, 2) pixels on the full picture (pixel-centre convention)."""
    factors = np.asarray(factors, dtype=float)
    return (np.asarray(points, dtype=float).reshape(-1, 2) + 0.5) * factors - 0.5


def square_size_px(object_points: np.ndarray, image_points: np.ndarray, square: float) -> float:
    """The smallest side, in pixels, of one pattern square around any detected point.

    Measured through the board-to-image homography, so it works for partial ChArUco views too.
    Args:
        object_points: (N, 2) metres; image_points: (N, 2) pixels; square: the square side, metres.
    """
    obj = np.asarray(object_points, dtype=np.float64).reshape(-1, 2)
    img = np.asarray(image_points, dtype=np.float64).reshape(-1, 2)
    H, _ = cv2.findHomography(obj, img, 0)
    if H is None:
        return float(np.inf)
    sides = []
    for step in ((square, 0.0), (0.0, square)):
        moved = cv2.perspectiveTransform((obj + step).reshape(-1, 1, 2), H).reshape(-1, 2)
        here = cv2.perspectiveTransform(obj.reshape(-1, 1, 2), H).reshape(-1, 2)
        sides.append(np.linalg.norm(moved - here, axis=1))
    return float(np.min(sides))


#: Gaussian pre-blur (px) of the picture cornerSubPix reads. Edges a single pixel wide bias
#: cornerSubPix towards pixel centres ("pixel locking"); half a pixel of blur halved the error on
#: synthetic views (median 0.049 -> 0.038 px) and moves corners of real photos, which are never
#: that sharp, by 0.02 px (docs/detection.md, "Refinement").
PRE_BLUR_SIGMA = 0.5


def refine_corners(gray: np.ndarray, points: np.ndarray, half_window: int) -> np.ndarray:
    """``cornerSubPix`` on the full picture. points: (N, 2) pixels; returns (N, 2) float64 pixels.

    Only the rectangle around the points (plus the window) is blurred and searched, which keeps a
    24 MP photo cheap.
    """
    half = int(max(2, half_window))
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    height, width = gray.shape[:2]
    pad = half + 4
    x0, y0 = (max(int(np.floor(v)) - pad, 0) for v in pts.min(axis=0))
    x1 = min(int(np.ceil(pts[:, 0].max())) + pad + 1, width)
    y1 = min(int(np.ceil(pts[:, 1].max())) + pad + 1, height)
    crop = cv2.GaussianBlur(gray[y0:y1, x0:x1].astype(np.float32), (0, 0), PRE_BLUR_SIGMA)
    corners = (pts - [x0, y0]).astype(np.float32).reshape(-1, 1, 2)
    cv2.cornerSubPix(crop, corners, (half, half), (-1, -1), SUBPIX_CRITERIA)
    return corners.reshape(-1, 2).astype(np.float64) + [x0, y0]


def chessboard_half_window(square_px: float, clear_fraction: float = 0.5) -> int:
    """cornerSubPix's half window for corners ``square_px`` apart.

    A sixth and a half of the square (5 px for OpenCV's 9 x 6 samples, whose squares are 23-39 px),
    far from the neighbouring corners. Larger windows were more precise on synthetic views but drift
    on real, blurred and distorted photos: there a quarter of the square moved corners up to 0.26 px
    from OpenCV's classic (5, 5) refinement, this rule 0.13 px (docs/detection.md). ``clear_fraction`` caps it where something else (a ChArUco marker)
    starts closer than half a square from the corner: the window stays within 70 % of that gap,
    since a window that reached the marker's corner pulled corners 0.2 px off.
    """
    if not np.isfinite(square_px):
        return 5
    return int(np.clip(round(min(1 / 6.5, 0.7 * clear_fraction) * square_px), 2, 40))
