"""Model doubt: how far apart the lens models lie that the photos cannot tell apart.

The projection std (core/trust/quality.py) says how well the photos pin down the chosen model's
parameters, *if that model is the right one*. When `--model auto` finds other candidates whose
held-out error is within noise of the chosen one's (core/trust/model_choice.py: `rivals`), the data
cannot decide between them either, and where their lenses differ the lens is not known, however
small the std. mrcal calls this the projection difference between models (mrcal-show-projection-diff)
and says plainly that a lean model's own uncertainty is optimistic.

The difference is measured as a match-move would feel it: each pixel of the grid is turned into the
chosen model's ray, the rival model projects that ray, and the rival is first turned by the small
camera rotation that best lines it up with the chosen model over the covered region (the convex hull
of the observed corners: a solve finds the rotation again), as for the aligned std. The rotation is
fitted by Gauss-Newton on the pixel differences, ALIGN_ITERATIONS steps from none.

`model_doubt_px` is, at each grid point, the largest such difference over the rivals, pixels; None
where no rival projects the chosen ray (past a rival's fold, or a fisheye ray past 90 degrees for a
pinhole rival: no plausible lens there).
"""
from __future__ import annotations

import numpy as np

from .quality import grid_layout, frame_corners, grid, rays, rotation_jacobian
from ..lens.camera_model import global_vector, project_camera_points
from ..lens.distortion import full_vector
from ..lens.observed_hull import inside_hull, observed_pixels
from ..lens.undistort import pixels_from_rays
from ..rotation import rodrigues_to_matrix
from ..types import Calibration

#: Gauss-Newton steps of the aligning rotation; the rotation is tiny, two already agree to 1e-6 px.
ALIGN_ITERATIONS = 3


def aligned_difference(rival: Calibration, camera_rays: np.ndarray, pixels: np.ndarray,
                       region: np.ndarray) -> np.ndarray:
    """(N,) pixels between `pixels` and where the rival lens, turned by the rotation that best aligns it
    over `region`, projects the rays the chosen lens gives them; NaN where the rival cannot.

    Args:
        rival: the other model's calibration (same frame).
        camera_rays: (N, 3) the chosen lens's rays of `pixels`; pixels: (N, 2).
        region: (N,) bool, the points the rotation is fitted over (fewer than 2: no rotation).
    """
    K = np.asarray(rival.K, float)
    full = full_vector(rival.model, rival.distortion)
    g = global_vector(K, full)
    R = np.eye(3)
    for _ in range(ALIGN_ITERATIONS):
        turned = camera_rays @ R.T
        uv, ok = pixels_from_rays(K, full, turned, rival.model)
        use = region & ok
        if use.sum() < 2:
            break
        _, _, d_point = project_camera_points(g, turned[use], model=rival.model)
        A = rotation_jacobian(d_point, turned[use]).reshape(-1, 3)
        e = (uv[use] - pixels[use]).reshape(-1)
        w = np.linalg.lstsq(A, -e, rcond=None)[0]
        R = rodrigues_to_matrix(w) @ R
    uv, ok = pixels_from_rays(K, full, camera_rays @ R.T, rival.model)
    return np.where(ok, np.hypot(*(uv - pixels).T), np.nan)


def measure(chosen: Calibration, rivals: dict[str, Calibration]) -> dict:
    """The quality object's model-doubt entries for `chosen` against `rivals` ({model: calibration}).

    Returns:
        {"model_doubt_px": the grid (quality.grid's layout, None where unknown), "corner_model_doubt_px":
        [top-left, top-right, bottom-left, bottom-right] (None where unknown), "model_doubt": {"models":
        the rivals' names, "worst_px": {model: its largest difference over the covered region}}}; with
        no rivals the grid holds zeros (nothing the photos cannot tell apart).
    """
    origin, step, xs, ys = grid(chosen.image_size)
    X, Y = np.meshgrid(xs, ys)
    n_grid = X.size
    pixels = np.concatenate([np.column_stack([X.ravel(), Y.ravel()]), frame_corners(chosen.image_size)])
    camera_rays, ok = rays(chosen, pixels)
    covered = inside_hull(observed_pixels(chosen), pixels) & ok & (np.arange(len(pixels)) < n_grid)
    worst = np.zeros(len(pixels))
    by_model = {}
    for name, rival in rivals.items():
        difference = np.full(len(pixels), np.nan)
        difference[ok] = aligned_difference(rival, camera_rays[ok], pixels[ok], covered[ok])
        with np.errstate(invalid="ignore"):
            worst = np.fmax(worst, difference)
        inside = difference[covered]
        by_model[name] = float(np.nanmax(inside)) if np.isfinite(inside).any() else None
    worst[~ok] = np.nan  # the chosen lens has no ray there: no doubt to state
    return {
        "model_doubt_px": grid_layout(worst[:n_grid].reshape(X.shape), origin, step),
        "corner_model_doubt_px": [None if not np.isfinite(v) else float(v) for v in worst[n_grid:]],
        "model_doubt": {"models": list(rivals), "worst_px": by_model},
    }
