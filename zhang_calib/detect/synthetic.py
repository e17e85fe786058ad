"""Synthetic photos of a pattern with exactly known point positions, for tests and benchmarks.

Made the careful way (docs/detection.md): the pattern raster is warped at ``supersample`` times the
final size, then area-averaged down. Pixel centres stay aligned: a final pixel x covers the fine
pixels s x .. s x + s - 1, whose centre is x_fine = s x + (s - 1) / 2 (1.5 for s = 4). An image warped
straight to its final size aliases, and its edges then move by up to half a pixel.
"""
from __future__ import annotations

import cv2
import numpy as np

from ..core.patterns import BoardSpec


def pose_homography(K: np.ndarray, rvec, tvec) -> np.ndarray:
    """(3, 3) homography from board metres (X, Y, Z=0) to pixels: K [r1 r2 t]."""
    R, _ = cv2.Rodrigues(np.asarray(rvec, dtype=float).reshape(3, 1))
    return K @ np.column_stack([R[:, 0], R[:, 1], np.asarray(tvec, dtype=float).reshape(3)])


def apply_homography(H: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(N, 2) board metres to (N, 2) pixels."""
    p = np.column_stack([points, np.ones(len(points))]) @ H.T
    return p[:, :2] / p[:, 2:3]


def render_view(board_image: np.ndarray, px_per_m: float, origin_m: tuple[float, float], H: np.ndarray,
                size: tuple[int, int], supersample: int = 4, background: int = 160) -> np.ndarray:
    """Warp a pattern raster into a photo.

    Args:
        board_image: (h, w) uint8, e.g. from ``targets.render_pattern`` or ``CharucoBoard.generateImage``.
        px_per_m: its pixels per metre; origin_m: the board coordinates of its top-left pixel *edge*, so
            a board point b sits at (b - origin_m) px_per_m - 0.5 in its pixel-centre coordinates.
        H: (3, 3) board metres -> final pixels (pixel-centre convention).
        size: (W, H) of the photo.
    Returns:
        (H, W) uint8.
    """
    s = float(supersample)
    fine_from_final = np.array([[s, 0, (s - 1) / 2], [0, s, (s - 1) / 2], [0, 0, 1]])
    metres_from_board_px = np.array([[1 / px_per_m, 0, 0.5 / px_per_m + origin_m[0]],
                                     [0, 1 / px_per_m, 0.5 / px_per_m + origin_m[1]], [0, 0, 1]])
    M = fine_from_final @ H @ metres_from_board_px
    width, height = size
    fine = cv2.warpPerspective(board_image, M, (width * supersample, height * supersample), flags=cv2.INTER_LINEAR,
                               borderMode=cv2.BORDER_CONSTANT, borderValue=background)
    return cv2.resize(fine, (width, height), interpolation=cv2.INTER_AREA)


def add_noise(image: np.ndarray, sigma: float, seed: int, blur_sigma: float = 0.0) -> np.ndarray:
    """Optional lens blur (Gaussian, px) and sensor noise (grey levels), seeded."""
    out = image.astype(np.float32)
    if blur_sigma > 0:
        out = cv2.GaussianBlur(out, (0, 0), blur_sigma)
    if sigma > 0:
        out += np.random.default_rng(seed).normal(0.0, sigma, out.shape).astype(np.float32)
    return np.clip(out + 0.5, 0, 255).astype(np.uint8)


def charuco_raster(spec: BoardSpec, px_per_square: int) -> tuple[np.ndarray, float, tuple[float, float]]:
    """OpenCV's own ``CharucoBoard.generateImage`` (no margin) with its px_per_m and origin (0, 0)."""
    from .charuco import make_board

    size = (spec.cols * px_per_square, spec.rows * px_per_square)
    image = make_board(spec).generateImage(size, marginSize=0, borderBits=1)
    return image, px_per_square / spec.square, (0.0, 0.0)
