"""Projection uncertainty of a fisheye, through camera_model.project_camera_points, against Monte Carlo.

The projection-uncertainty maps (the quality figures) push the intrinsics' covariance through
d uv / d g of fixed camera-frame rays. For a 200 degree lens the rays of the frame's corners are past
90 degrees from the axis, where only the ray form of the fisheye (core/lens/fisheye.py) has a projection.
Here the predicted worst-direction std of each ray's pixel is compared with the spread of that pixel
over repeated calibrations with fresh noise (same boards, same truth).

Tolerances: with 60 trials a standard deviation is estimated to about 9%; the median ratio must be
within 15% of 1 and 90% of the rays within 35%.
"""
import numpy as np
import pytest

from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.solve.stages import measure_uncertainty, prepare, refine, seed
from zhang_calib.core.lens.camera_model import project_camera_points
from zhang_calib.core.lens.distortion import full_vector
from zhang_calib.core.synthetic import fisheye_scene
from zhang_calib.core.types import Observations, View
from zhang_calib.core.lens.undistort import rays_from_pixels

NOISE = 0.3


def worst_direction_std(cov: np.ndarray) -> np.ndarray:
    """(N,) sqrt of the largest eigenvalue of (N, 2, 2) covariances."""
    return np.sqrt(np.linalg.eigvalsh(cov)[:, -1])


@pytest.mark.slow
def test_predicted_projection_std_of_a_200_degree_fisheye_matches_monte_carlo():
    rng = np.random.default_rng(77)
    clean, K, k = fisheye_scene(20, 9, 6, rng, fov_deg=200.0, noise_px=0.0)
    options = CalibrationOptions(model="fisheye")

    def noisy():
        views = [View(v.name, v.image_points + rng.normal(0, NOISE, v.image_points.shape), v.point_ids)
                 for v in clean.views]
        return Observations(clean.image_size, clean.board, views)

    # The prediction, from one calibration: cov(g) = sigma^2 C S^-1 C^T with C the parametrisation.
    problem = prepare(noisy(), options)
    fit = refine(problem, seed(problem))
    stats = measure_uncertainty(problem, fit)
    columns = fit.param.columns
    cov_g = stats.sigma_px ** 2 * columns @ np.linalg.inv(fit.result.schur) @ columns.T
    W, H = clean.image_size
    u, v = np.meshgrid(np.linspace(0, W - 1, 9), np.linspace(0, H - 1, 7))
    pixels = np.column_stack([u.ravel(), v.ravel()])
    g_true = np.r_[K[0, 0], K[1, 1], 0.0, K[0, 2], K[1, 2], full_vector("fisheye", dict(zip(("k1", "k2", "k3", "k4"), k)))]
    rays, ok = rays_from_pixels(K, g_true[5:], pixels, "fisheye")
    assert ok.all() and (rays[:, 2] < 0).sum() >= 4  # the frame's corners are past 90 degrees
    _, d_g, _ = project_camera_points(fit.result.g, rays, model="fisheye")
    predicted = worst_direction_std(d_g @ cov_g @ d_g.transpose(0, 2, 1))

    seen = []
    for _ in range(60):
        p = prepare(noisy(), options)
        g = refine(p, seed(p)).result.g
        seen.append(project_camera_points(g, rays, model="fisheye")[0])
    seen = np.array(seen)  # (trials, N, 2)
    centred = seen - seen.mean(axis=0)
    actual = worst_direction_std(np.einsum("tni,tnj->nij", centred, centred) / (len(seen) - 1))
    ratio = predicted / actual
    print(f"predicted / Monte Carlo std over {len(ratio)} rays: median {np.median(ratio):.3f}, "
          f"range {ratio.min():.3f}-{ratio.max():.3f}; corner std {predicted[[0, 8, -9, -1]].round(3)} px")
    assert abs(np.median(ratio) - 1.0) < 0.15
    assert np.quantile(np.abs(ratio - 1.0), 0.9) < 0.35
