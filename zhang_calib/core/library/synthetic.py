"""A synthetic zoom lens, for tests and benchmarks: an 18-55 mm kit zoom on an APS-C body whose
focal length breathes with focus, whose principal point drifts and whose distortion turns from barrel
at the wide end to pincushion at the long end, smoothly but not linearly.
"""
from __future__ import annotations

import numpy as np

from ..synthetic import random_scene
from ..types import Calibration, Observations
from .settings import LensSettings

IMAGE_SIZE = (1200, 800)
SENSOR_MM = 23.5
ZOOM_RANGE = (18.0, 55.0)


def zoom_truth(focal_mm: float, focus_m: float = 2.0, image_size=IMAGE_SIZE, centre_drift: float = 1.0
               ) -> tuple[np.ndarray, np.ndarray]:
    """(K (3, 3), full (6,) FULL_ORDER brown coefficients) of the lens at a setting, for a frame of
    `image_size` (a smaller one is the same lens on a coarser sensor: the drift scales with it);
    `centre_drift` scales how far the principal point moves over the range (0: it stays put)."""
    W, H = image_size
    scale = W / IMAGE_SIZE[0]
    t = (focal_mm - ZOOM_RANGE[0]) / (ZOOM_RANGE[1] - ZOOM_RANGE[0])
    breathing = 1.0 + 0.03 / focus_m  # closer focus, longer focal length (a lens that breathes)
    fx = focal_mm * W / SENSOR_MM * breathing * (1.0 + 0.004 * t * (1 - t))
    drift = scale * centre_drift
    K = np.array([[fx, 0.0, (W - 1) / 2 + scale * 6.0 + drift * 10.0 * t],
                  [0.0, fx * 1.0005, (H - 1) / 2 - scale * 4.0 + drift * 8.0 * t * t],
                  [0.0, 0.0, 1.0]])
    # About 3% barrel at the frame corner at 18 mm, 0.5% pincushion at 55 mm: a kit zoom's.
    k1 = -0.065 + 0.09 * t - 0.015 * t * t + 0.004 / focus_m
    k2 = 0.03 - 0.035 * t + 0.01 * t * t
    k3 = -0.005 + 0.005 * t
    p1, p2 = 3e-4 - 2e-4 * t, -2e-4 + 1e-4 * t
    return K, np.array([k1, k2, p1, p2, k3, 0.0])


def truth_calibration(focal_mm: float, focus_m: float = 2.0, image_size=IMAGE_SIZE) -> Calibration:
    """The true lens at a setting, as a view-less brown Calibration."""
    from ..lens.distortion import as_dict
    from ..types import Board

    K, full = zoom_truth(focal_mm, focus_m, image_size)
    return Calibration(tuple(image_size), "brown", K, as_dict("brown", full), Board(np.zeros((0, 2))), 0.0, {}, [],
                       {"K": K, "distortion": as_dict("brown", full)})


def zoom_station(focal_mm: float, rng: np.random.Generator, focus_m: float = 2.0, n_views: int = 20,
                 noise_px: float = 0.3, image_size=IMAGE_SIZE, board=(9, 6), board_fraction: float = 0.7,
                 spread: float = 0.3, centre_drift: float = 1.0) -> tuple[LensSettings, Observations]:
    """(the settings, observations of a cols x rows board) shot at one setting of the lens; board_fraction
    and spread as core/synthetic.random_scene takes them, centre_drift as zoom_truth."""
    K, full = zoom_truth(focal_mm, focus_m, image_size, centre_drift)
    obs, _, _ = random_scene(n_views, board[0], board[1], rng, noise_px=noise_px, image_size=image_size, K=K, full=full,
                             board_fraction=board_fraction, spread=spread)
    return LensSettings(focal_mm, focus_m), obs
