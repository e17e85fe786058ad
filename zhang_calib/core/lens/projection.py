"""The camera model: board points through T_cam_board, distortion and K to pixels."""
from __future__ import annotations

import numpy as np

from .camera_model import lens
from ..rotation import rodrigues_to_matrix


#: A skew below this share of fx is none: Blender, Nuke, 3DE and COLMAP cameras have no skew at all.
SKEW_TOLERANCE = 1e-9


def has_skew(K: np.ndarray) -> bool:
    """True when the (3, 3) K has a skew that a camera without one (Blender's, Nuke's ...) cannot show."""
    K = np.asarray(K, dtype=float)
    return abs(K[0, 1]) > SKEW_TOLERANCE * abs(K[0, 0])


def board_to_3d(object_points: np.ndarray) -> np.ndarray:
    """(N, 2) board points in metres to (N, 3) with Z = 0."""
    return np.column_stack([object_points, np.zeros(len(object_points))])


def project(K: np.ndarray, full: np.ndarray, rvec: np.ndarray, tvec: np.ndarray, X: np.ndarray,
            model: str = "brown"):
    """Project points to pixels.

    Args:
        K: (3, 3) camera matrix.
        full: distortion coefficients in distortion.FULL_ORDER.
        rvec, tvec: (3,) each, T_cam_board.
        X: (N, 3) points in board coordinates (metres), or (N, 2) on the Z = 0 plane.
        model: the lens model `full` belongs to (core/lens/distortion.py); "brown" for every polynomial one.
    Returns:
        (N, 2) pixels, OpenCV's integer-centre convention.
    """
    if X.shape[1] == 2:
        X = board_to_3d(X)
    Xc = X @ rodrigues_to_matrix(rvec).T + tvec
    xd, yd = lens(model, Xc[:, 0], Xc[:, 1], Xc[:, 2], np.asarray(full, dtype=float))
    return pixels_from_normalised(K, np.stack([xd, yd], axis=-1))


def pixels_from_normalised(K: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """(..., 2) normalised (already distorted) coordinates to pixels through K."""
    u = K[0, 0] * xy[..., 0] + K[0, 1] * xy[..., 1] + K[0, 2]
    v = K[1, 1] * xy[..., 1] + K[1, 2]
    return np.stack([u, v], axis=-1)


def normalised_from_pixels(K: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """(..., 2) pixels to (still distorted) normalised coordinates: the inverse of K."""
    y = (uv[..., 1] - K[1, 2]) / K[1, 1]
    x = (uv[..., 0] - K[0, 2] - K[0, 1] * y) / K[0, 0]
    return np.stack([x, y], axis=-1)
