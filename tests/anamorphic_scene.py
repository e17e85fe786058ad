"""Synthetic anamorphic lenses made by 3DE's own code: views of a board through LDPK's
tde4_ldp_anamorphic_deg_4_rotate_squeeze_xy (tests/ldpk.py), and that lens's ST map, for the tests
and bench/anamorphic.py.

The camera is 3DE's: a pinhole with the pixel aspect `squeeze` (fx = fy / squeeze, core/tools/tde.py maps
it), and LDPK's model in its own diagonally normalised coordinates distorts the pinhole's image: a board
point goes through the pose and K to its ideal pixel, then to 3DE unit coordinates, LDPK's `distort`, and
back to pixels, where the noise is added.
"""
from __future__ import annotations

import numpy as np

import ldpk
from zhang_calib.core.synthetic import random_scene
from zhang_calib.core.tools.tde import tde_camera_from_intrinsics
from zhang_calib.core.types import Observations, View

MODEL = "3DE4 Anamorphic - Standard, Degree 4"
#: The lens, in LDPK's parameters (diagonally normalised coordinates): a barrel stronger across than down,
#: the mumps of anamorphic lenses (the Cx22, Cy22 terms), and a lens rotation of a fifth of a degree.
LDPK_LENS = {"Cx02 - Degree 2": -0.055, "Cy02 - Degree 2": -0.025, "Cx22 - Degree 2": 0.012,
             "Cy22 - Degree 2": -0.018, "Cx04 - Degree 4": 0.006, "Cy04 - Degree 4": 0.003,
             "Cx24 - Degree 4": -0.002, "Cy24 - Degree 4": 0.0015, "Cx44 - Degree 4": 0.001,
             "Cy44 - Degree 4": -0.0008, "Lens Rotation": 0.2, "Squeeze-X": 1.0, "Squeeze-Y": 1.0}
SIZE = (1600, 1200)


def true_camera(squeeze: float) -> np.ndarray:
    """K of the true camera: fy 1500 px, fx = fy / squeeze, the principal point off the centre."""
    fy = 1500.0
    return np.array([[fy / squeeze, 0.0, (SIZE[0] - 1) / 2 + 6.5], [0.0, fy, (SIZE[1] - 1) / 2 - 4.5], [0.0, 0.0, 1.0]])


def ldpk_parameters(K: np.ndarray) -> dict[str, float]:
    """LDPK's built-in parameters of the camera K (3DE's camera: core/tools/tde.py) and the lens."""
    cam = tde_camera_from_intrinsics(K, SIZE)
    return {"tde4_focal_length_cm": cam.focal_cm, "tde4_filmback_width_cm": cam.filmback_cm[0],
            "tde4_filmback_height_cm": cam.filmback_cm[1],
            "tde4_lens_center_offset_x_cm": cam.lens_center_offset_cm[0],
            "tde4_lens_center_offset_y_cm": cam.lens_center_offset_cm[1], "tde4_pixel_aspect": cam.pixel_aspect,
            **LDPK_LENS}


def ldpk_distort(K: np.ndarray, ideal_px: np.ndarray) -> np.ndarray:
    """Ideal pinhole pixels (camera K) to the plate's pixels through LDPK's lens."""
    distorted, _ = ldpk.evaluate(MODEL, "distort", ldpk.unit_from_pixels(ideal_px, SIZE), ldpk_parameters(K))
    return ldpk.pixels_from_unit(distorted, SIZE)


def ldpk_scene(squeeze: float, n_views: int, rng: np.random.Generator, noise_px: float = 0.3, cols: int = 11,
               rows: int = 8):
    """Views of a board through the LDPK lens of `squeeze`: (observations, true K)."""
    K = true_camera(squeeze)
    pinhole, _, _ = random_scene(n_views, cols, rows, rng, noise_px=0.0, image_size=SIZE, K=K,
                                 full=np.zeros(6), model="none", board_fraction=0.55, spread=0.3)
    views = []
    for view in pinhole.views:
        uv = ldpk_distort(K, view.image_points)
        inside = (uv[:, 0] > 2) & (uv[:, 0] < SIZE[0] - 3) & (uv[:, 1] > 2) & (uv[:, 1] < SIZE[1] - 3)
        uv = uv + rng.normal(0.0, noise_px, uv.shape)
        views.append(View(view.name, uv[inside], view.point_ids[inside]))
    return Observations(SIZE, pinhole.board, views), K


def map_error(cal, K_true: np.ndarray, step: int = 8) -> np.ndarray:
    """(N,) how far our calibration's undistort ST map samples the plate from where LDPK's lens says, pixels,
    at the pixels of a grid over the ideal image of the true camera: both maps made for that one render
    camera (core/tools/stmap.py: plate = K distort(K_ideal^-1 ideal)). NaN where ours has no value."""
    from zhang_calib.core.lens.distortion import full_vector
    from zhang_calib.core.lens.undistort import distort_pixels

    xs, ys = np.arange(0, SIZE[0], step, dtype=float), np.arange(0, SIZE[1], step, dtype=float)
    ideal = np.stack(np.meshgrid(xs, ys), -1).reshape(-1, 2)
    truth = ldpk_distort(K_true, ideal)
    ours, ok = distort_pixels(cal.K, full_vector(cal.model, cal.distortion), ideal, K_ideal=K_true, model=cal.model)
    inside = (truth[:, 0] >= -0.5) & (truth[:, 0] <= SIZE[0] - 0.5) & (truth[:, 1] >= -0.5) & (truth[:, 1] <= SIZE[1] - 0.5)
    error = np.where(ok, np.linalg.norm(ours - truth, axis=1), np.nan)
    return error[inside]
