"""Stereo rectification as ST maps: for each pixel of a rectified image, where to sample the camera's plate.

Rectification turns a pair's cameras so their epipolar lines become the rows of both images
(Bouguet's method, OpenCV's stereoRectify gives the rotations R1, R2 and the new cameras P1, P2). The
rectified pixel (u, v) of a camera is the ray R^T P[:, :3]^-1 (u, v, 1) in the camera's own frame,
which the camera's lens (any model, the fisheye too) maps to its plate: the same lookup as OpenCV's
initUndistortRectifyMap, written as an ST map (core/tools/stmap.py: R = s, G = t from the bottom).
"""
from __future__ import annotations

import numpy as np

from ..lens.distortion import full_vector
from ..lens.undistort import pixels_from_rays
from ..types import Calibration
from .stmap import StMap, inside, map_pixels


def rectify_pixels(cal: Calibration, R_rect: np.ndarray, P_rect: np.ndarray, uv: np.ndarray):
    """Plate pixels (..., 2) of rectified pixels `uv` (..., 2), and whether each has one on the plate.

    Args:
        cal: the camera; R_rect: (3, 3) the rotation from its frame to the rectified one (R1 or R2);
            P_rect: (3, 3) or (3, 4) the rectified camera (P1 or P2; only its first three columns count).
    """
    uv = np.asarray(uv, dtype=float)
    K_new = np.asarray(P_rect, dtype=float)[:3, :3]
    homogeneous = np.concatenate([uv, np.ones(uv.shape[:-1] + (1,))], axis=-1)
    rays = homogeneous @ np.linalg.inv(K_new).T @ np.asarray(R_rect, dtype=float)  # R^T K^-1 x, row vectors
    src, ok = pixels_from_rays(np.asarray(cal.K, float), full_vector(cal.model, cal.distortion), rays, cal.model)
    return src, ok & inside(src, cal.image_size)


def rectify_stmap(cal: Calibration, R_rect: np.ndarray, P_rect: np.ndarray, size: tuple[int, int]) -> StMap:
    """The rectification map of one camera: output the rectified image of `size` (W, H), source its plate.

    Pixels whose ray has no plate pixel (outside the frame, or a ray the lens does not hold) are invalid:
    they hold (-1, -1), which every sampler reads as black.
    """
    w, h = int(size[0]), int(size[1])
    st, valid = map_pixels(lambda grid: rectify_pixels(cal, R_rect, P_rect, grid), (w, h), cal.image_size)
    return StMap("rectify", st, valid, (w, h), tuple(cal.image_size), None)
