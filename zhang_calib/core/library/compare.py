"""Two lenses compared the way a match-move sees them: after the small camera rotation that best
re-aligns one to the other over a region (core/trust/quality.py explains why a rotation is free).

`aligned_difference` takes the ray lens A sends through each pixel, finds the rotation w that brings
lens B's projections of those rays closest to the pixels over the region (Gauss-Newton on w), and
returns how far B then lands from each pixel.
"""
from __future__ import annotations

import numpy as np

from ..lens.camera_model import global_vector, project_camera_points
from ..lens.distortion import full_vector
from ..rotation import rodrigues_to_matrix
from ..trust.quality import rays, rotation_jacobian
from ..types import Calibration

#: Gauss-Newton steps for the aligning rotation (the rotation is small: it converges in two or three).
ALIGN_ITERATIONS = 6


def aligned_difference(a: Calibration, b: Calibration, pixels: np.ndarray, region: np.ndarray | None = None
                       ) -> np.ndarray:
    """(N,) pixels: how far lens `b` puts the rays lens `a` sends through `pixels`, after the best rotation.

    Args:
        a, b: two lenses of one image size.
        pixels: (N, 2) pixel positions.
        region: (N,) bool, the pixels the rotation is fitted over (None: all); NaN where `a` has no ray.
    """
    pixels = np.asarray(pixels, float).reshape(-1, 2)
    points, ok = rays(a, pixels)
    use = ok if region is None else ok & np.asarray(region, bool)
    g = global_vector(np.asarray(b.K, float), full_vector(b.model, b.distortion))
    w = np.zeros(3)
    if use.sum() >= 2:
        for _ in range(ALIGN_ITERATIONS):
            turned = points[use] @ rodrigues_to_matrix(w).T
            uv, _, d_point = project_camera_points(g, turned, model=b.model)
            J = rotation_jacobian(d_point, turned).reshape(-1, 3)
            step = np.linalg.lstsq(J, (uv - pixels[use]).reshape(-1), rcond=None)[0]
            w = w - step
            if np.linalg.norm(step) < 1e-12:
                break
    out = np.full(len(pixels), np.nan)
    uv = project_camera_points(g, points[ok] @ rodrigues_to_matrix(w).T, model=b.model)[0]
    out[ok] = np.linalg.norm(uv - pixels[ok], axis=1)
    return out
