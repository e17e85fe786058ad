"""Where the lens is known: projection uncertainty across the frame, coverage, the trusted region.

Two uncertainties are mapped, on a grid over the whole frame (a point every `grid_step` px) and at the
four frame corners (docs/theory.md, "Where the lens is known"):

- `projection_std_px`: the standard deviation, in pixels, of the pixel to which the calibrated lens
  maps a *fixed ray in the camera frame*, in its worst direction (the square root of the largest
  eigenvalue of that pixel's 2 x 2 covariance, as mrcal reports it). It is J_g Sigma_g J_g^T, with
  Sigma_g the covariance of K and the distortion with the poses marginalised (the inverse Schur
  complement) and J_g = d pixel / d (K, distortion) at that ray.
- `projection_std_aligned_px`: what is left after the best small camera rotation re-aligns the
  perturbed lens to the nominal one over the covered region (the convex hull of every observed
  corner). A match-move solves the camera's rotation again, so an error a small rotation absorbs
  (most of the principal point's own uncertainty) does no harm. Linearised: the rotation fitted by
  least squares to a perturbation d g is w = -(A^T A)^-1 A^T B d g, with A and B the stacked
  d pixel / d rotation and d pixel / d g over the region's grid points, so the aligned Jacobian is
  M = J_g - J_w (A^T A)^-1 A^T B and its covariance M Sigma_g M^T.

Where the lens is **trusted** is decided from these maps, the model doubt, the data nearby and the
image circle by core/trust/trusted_region.py, and stored once in the quality object as a grid of
booleans (`quality["trusted"]["mask"]`); `trusted_mask` reads it per pixel.
The covariance is the one the calibration reports: wider than pixel noise's where the views disagree
(core/trust/view_jackknife.py).
"""
from __future__ import annotations

import math
import threading

import numpy as np

from . import trusted_region
from ..lens import image_circle
from ..lens.camera_model import GLOBAL_NAMES, global_vector, project_camera_points
from ..lens.distortion import FISHEYE, family, full_vector
from ..lens.observed_hull import inside_hull, observed_pixels
from ..options import TRUST_THRESHOLD_PX
from ..lens.projection import normalised_from_pixels
from ..rotation import cross_matrices, rodrigues_batch
from ..types import Calibration
from ..lens.undistort import rays_from_pixels, undistort_normalised

#: The coverage grid: the frame cut into this many cells, columns x rows.
COVERAGE_CELLS = (10, 10)
#: The uncertainty grid's spacing grows with the frame, within these bounds (pixels).
GRID_STEP_RANGE = (16, 32)


def grid_step(size: tuple[int, int]) -> int:
    """The uncertainty grid's spacing for a frame of `size`: about 40 points across, 16-32 px apart.
    The std varies slowly over a frame; each point costs an undistortion and a covariance product."""
    low, high = GRID_STEP_RANGE
    return int(min(high, max(low, math.ceil(max(size) / 40))))


def grid(size: tuple[int, int], step: int | None = None):
    """The grid's points: (origin (x0, y0), step, xs (nx,), ys (ny,)); points are cell centres, pixels."""
    w, h = size
    step = step or grid_step(size)
    x0 = y0 = step / 2.0 - 0.5
    xs = np.arange(x0, w - 0.5, step)
    ys = np.arange(y0, h - 0.5, step)
    return (x0, y0), step, xs, ys


def grid_and_corners(size: tuple[int, int]):
    """(origin, step, X (ny, nx): the grid's x, pixels (nx * ny + 4, 2): the grid's points row by row,
    then the four frame corners (`frame_corners`)): what `assess` turns into rays at once."""
    origin, step, xs, ys = grid(size)
    X, Y = np.meshgrid(xs, ys)
    return origin, step, X, np.concatenate([np.column_stack([X.ravel(), Y.ravel()]), frame_corners(size)])


def frame_corners(size: tuple[int, int]) -> np.ndarray:
    """(4, 2) the centres of the frame's corner pixels: top-left, top-right, bottom-left, bottom-right."""
    w, h = size
    return np.array([[0.0, 0.0], [w - 1.0, 0.0], [0.0, h - 1.0], [w - 1.0, h - 1.0]])


def rays(cal: Calibration, pixels: np.ndarray):
    """(N, 3) camera-frame rays the lens maps to (N, 2) `pixels`, and (N,) whether each exists: z = 1
    for the pinhole models; unit rays for a fisheye, whose rays reach 90 degrees from the axis and past.

    The last few answers are kept (`_known_rays`): auto's chosen lens is turned into rays of the same
    grid by its quality maps and again by the model doubt (an undistortion of every grid point)."""
    K = np.asarray(cal.K, float)
    full = full_vector(cal.model, cal.distortion)
    pixels = np.asarray(pixels, float)
    key = _rays_key(cal.model, K, full, pixels) if pixels.size <= 2 * KNOWN_RAYS_POINTS else None
    with _known_rays_lock:
        known = _known_rays.get(key) if key is not None else None
    if known is not None:
        return known[0].copy(), known[1].copy()
    if family(cal.model) == FISHEYE:
        out = rays_from_pixels(K, full, pixels, cal.model)
    else:
        xy, ok = undistort_normalised(normalised_from_pixels(K, pixels), full, model=cal.model)
        out = np.column_stack([xy, np.ones(len(xy))]), ok
    if key is not None:
        with _known_rays_lock:
            while len(_known_rays) >= KNOWN_RAYS:
                _known_rays.pop(next(iter(_known_rays)))
            _known_rays[key] = (out[0].copy(), out[1].copy())
    return out


def known_rays(cal: Calibration, pixels: np.ndarray):
    """`rays(cal, pixels)` if it is among the answers kept, else None (nothing is solved)."""
    key = _rays_key(cal.model, np.asarray(cal.K, float), full_vector(cal.model, cal.distortion),
                    np.asarray(pixels, float))
    with _known_rays_lock:
        known = _known_rays.get(key)
    return None if known is None else (known[0].copy(), known[1].copy())


def _rays_key(model: str, K: np.ndarray, full: np.ndarray, pixels: np.ndarray) -> tuple:
    """What an answer of `rays` depends on, exactly: the model, K, its coefficients and the pixels."""
    return model, K.tobytes(), full.tobytes(), pixels.shape, pixels.tobytes()


#: How many answers of `rays` are kept, the oldest dropped first (auto's candidates: 5 to 10), for at
#: most this many pixels each (a quality grid holds about 1,200 of a VGA frame, 2,000 of a 4K one).
KNOWN_RAYS, KNOWN_RAYS_POINTS = 12, 10000
_known_rays: dict = {}
_known_rays_lock = threading.Lock()


def _worst_std(cov: np.ndarray) -> np.ndarray:
    """sqrt of the largest eigenvalue of each (N, 2, 2) symmetric covariance."""
    a, b, c = cov[:, 0, 0], cov[:, 0, 1], cov[:, 1, 1]
    return np.sqrt(np.maximum((a + c) / 2 + np.sqrt(((a - c) / 2) ** 2 + b * b), 0.0))


def rotation_jacobian(d_point: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(N, 2, 3) d pixel / d w for a small camera rotation w (points p -> p + w x p = p - [p]x w)."""
    return -(d_point @ cross_matrices(points))


def aligning_operator(d_g: np.ndarray, d_rotation: np.ndarray) -> np.ndarray | None:
    """(3, 11) T such that w = -T d g is the rotation that best re-aligns a lens perturbed by d g, by
    least squares over the region whose Jacobians are given.

    Args:
        d_g: (M, 2, 11) d pixel / d g at the region's rays; d_rotation: (M, 2, 3) d pixel / d rotation.
    Returns:
        T = (A^T A)^-1 A^T B, or None when the region is too small to fix a rotation (under 2 rays).
    """
    if len(d_g) < 2:
        return None
    A = d_rotation.reshape(-1, 3)
    B = d_g.reshape(-1, d_g.shape[-1])
    return np.linalg.solve(A.T @ A, A.T @ B)


def projection_std(d_g: np.ndarray, covariance: np.ndarray) -> np.ndarray:
    """(N,) worst-direction std, pixels, of pixels whose (N, 2, 11) derivatives by g are `d_g`."""
    # One (2N, 11) x (11, 11) product, then each pixel's 2 x 2: a batch of tiny products is slower.
    spread = (d_g.reshape(-1, d_g.shape[-1]) @ covariance).reshape(d_g.shape)
    return _worst_std(np.einsum("nik,njk->nij", spread, d_g))


def aligned(d_g: np.ndarray, d_rotation: np.ndarray, align: np.ndarray) -> np.ndarray:
    """(N, 2, 11) the aligned derivatives M = J_g - J_w T (module docstring)."""
    return d_g - (d_rotation.reshape(-1, 3) @ align).reshape(d_g.shape)


def coverage_cell_centres(size: tuple[int, int]) -> np.ndarray:
    """(rows, cols, 2) the pixel at the centre of each COVERAGE_CELLS cell."""
    w, h = size
    cols, rows = COVERAGE_CELLS
    X, Y = np.meshgrid((np.arange(cols) + 0.5) * w / cols - 0.5, (np.arange(rows) + 0.5) * h / rows - 0.5)
    return np.stack([X, Y], axis=-1)


def _farthest_seen(cal: Calibration, circle) -> float:
    """The distance from the principal point to the farthest pixel the lens lights in the frame."""
    centre = np.array([cal.cx, cal.cy])
    corners = frame_corners(cal.image_size)
    if not circle:
        return float(np.max(np.linalg.norm(corners - centre, axis=1)))
    w, h = cal.image_size
    angle = np.linspace(0, 2 * np.pi, 720, endpoint=False)
    rim = np.column_stack([circle["centre_px"][0] + circle["radius_px"] * np.cos(angle),
                           circle["centre_px"][1] + circle["radius_px"] * np.sin(angle)])
    rim = np.column_stack([np.clip(rim[:, 0], 0, w - 1), np.clip(rim[:, 1], 0, h - 1)])
    seen = np.concatenate([rim, corners[image_circle.inside(circle, corners)]])
    return float(np.max(np.linalg.norm(seen - centre, axis=1)))


def coverage(cal: Calibration, observed: np.ndarray, circle: dict | None = None) -> dict:
    """The share of COVERAGE_CELLS holding a corner, the radius reached, and the spread of board tilts.

    Cells whose centre lies outside the image circle (`circle`, when the photos show one) show no
    picture: they are left out of the share ("inside" says which count). radius_fraction: the largest
    distance of an observed corner from the principal point over the distance to the farthest pixel
    the lens lights (a frame corner, or the image circle's rim). tilt_deg: each view's board normal
    against the optical axis.
    """
    w, h = cal.image_size
    cols, rows = COVERAGE_CELLS
    covered = np.zeros((rows, cols), bool)
    if len(observed):
        cx = np.clip((observed[:, 0] + 0.5) * cols / w, 0, cols - 1).astype(int)
        cy = np.clip((observed[:, 1] + 0.5) * rows / h, 0, rows - 1).astype(int)
        covered[cy, cx] = True
    inside = image_circle.inside(circle, coverage_cell_centres(cal.image_size))
    centre = np.array([cal.cx, cal.cy])
    farthest = _farthest_seen(cal, circle)
    reached = float(np.max(trusted_region.lengths(observed[:, 0] - centre[0], observed[:, 1] - centre[1]))) \
        if len(observed) else 0.0
    # A board's tilt is the angle between its normal (R's third column) and the optical axis: acos |R33|.
    rotations = rodrigues_batch(np.array([np.asarray(v.rvec, float).reshape(3) for v in cal.views]).reshape(-1, 3))[0]
    tilts = np.degrees(np.arccos(np.minimum(1.0, np.abs(rotations[:, 2, 2])))).tolist()
    return {
        "cells": [cols, rows],
        "covered": covered.astype(int).tolist(),
        "inside": inside.astype(int).tolist(),
        "covered_fraction": float((covered & inside).sum() / max(int(inside.sum()), 1)),
        "radius_fraction": reached / farthest if farthest > 0 else 0.0,
        "radius_px": reached,
        "tilt_deg": [float(min(tilts)), float(np.median(tilts)), float(max(tilts))] if tilts else [0.0, 0.0, 0.0],
    }


def grid_layout(values: np.ndarray, origin, step) -> dict:
    """A grid of values as the quality object stores it: rows along y, None where unknown."""
    rounded = np.round(values, 5).astype(object)
    rounded[~np.isfinite(values)] = None
    return {"step_px": int(step), "origin": [float(origin[0]), float(origin[1])], "values": rounded.tolist()}


def assess(cal: Calibration, covariance: np.ndarray, threshold_px: float = TRUST_THRESHOLD_PX,
           circle: dict | None = None, trusted: bool = True, data: Calibration | None = None) -> dict:
    """The `quality` object of a calibration (docs/formats.md) but for model choice, outliers and advice.

    Args:
        cal: the calibration (K, distortion, views with their residuals).
        covariance: (11, 11) covariance of the global parameters (uncertainty.Uncertainty.covariance,
            or whichever covariance the calibration reports).
        threshold_px: the aligned std above which a pixel is not trusted.
        circle: the image circle the photos show (core/lens/image_circle.py), or None.
        trusted: also judge the trusted region (False: the maps only, for a model auto may not choose).
        data: the calibration whose views saw the board, for a lens without views of its own (one
            interpolated between stations); None: `cal` itself.
    Returns:
        {"covariance" (names, matrix of the free parameters), "projection_std_px",
        "projection_std_aligned_px", "corner_std_px", "corner_std_aligned_px", "coverage", "trusted"
        (core/trust/trusted_region.py), and "image_circle" when there is one}; a grid point the lens
        cannot reach (past a fold) holds None.
    """
    g = global_vector(np.asarray(cal.K, float), full_vector(cal.model, cal.distortion))
    origin, step, X, pixels = grid_and_corners(cal.image_size)
    n_grid = X.size
    all_rays, ok = rays(cal, pixels)
    _, d_g, d_point = project_camera_points(g, all_rays[ok], model=cal.model)
    d_rotation = rotation_jacobian(d_point, all_rays[ok])
    data = cal if data is None else data
    every = observed_pixels(data, inliers_only=False)  # the trusted region's reach needs the outliers too
    observed = every[np.concatenate([np.asarray(v.inlier, bool) for v in data.views if len(v.point_ids)])] \
        if len(every) else every
    region = inside_hull(observed, pixels[ok]) & (np.flatnonzero(ok) < n_grid)
    align = aligning_operator(d_g[region], d_rotation[region])
    fixed = np.full(len(pixels), np.nan)
    fixed[ok] = projection_std(d_g, covariance)
    moved = np.full(len(pixels), np.nan)
    if align is not None:
        moved[ok] = projection_std(aligned(d_g, d_rotation, align), covariance)
    maps = {"projection_std_px": fixed[:n_grid].reshape(X.shape),
            "projection_std_aligned_px": moved[:n_grid].reshape(X.shape)}
    at_corners = {"projection_std_px": fixed[n_grid:], "projection_std_aligned_px": moved[n_grid:]}
    cover = coverage(cal, observed, circle)
    free = [i for i in range(len(GLOBAL_NAMES)) if covariance[i, i] > 0]
    out = {
        "covariance": {"names": [GLOBAL_NAMES[i] for i in free],
                       "matrix": covariance[np.ix_(free, free)].tolist()},
        "projection_std_px": grid_layout(maps["projection_std_px"], origin, step),
        "projection_std_aligned_px": grid_layout(maps["projection_std_aligned_px"], origin, step),
        "corner_std_px": [None if not np.isfinite(v) else float(v) for v in at_corners["projection_std_px"]],
        "corner_std_aligned_px": [None if not np.isfinite(v) else float(v)
                                  for v in at_corners["projection_std_aligned_px"]],
        "coverage": cover,
    }
    if circle:
        out["image_circle"] = dict(circle)
    if trusted:
        out["trusted"] = trusted_region.region(cal, out, threshold_px, data, every)
    return out


def trusted_mask(cal: Calibration, size: tuple[int, int] | None = None,
                 threshold_px: float | None = None) -> np.ndarray | None:
    """(H, W) bool: the pixels of the frame where the lens is trusted; None without a quality object.

    The one answer every consumer reads: the stored grid `quality["trusted"]["mask"]`, per pixel
    (core/trust/trusted_region.py: `pixel_mask`), judged again at `threshold_px` if one is given.
    """
    return trusted_region.pixel_mask(cal, size, threshold_px)


def map_trust(cal: Calibration, stmap, threshold_px: float | None = None) -> np.ndarray | None:
    """(H_out, W_out) bool: the output pixels of an ST map whose plate pixel is trusted; None without a
    quality object. Redistort maps output plate pixels; undistort maps read them (the source)."""
    mask = trusted_mask(cal, threshold_px=threshold_px)
    if mask is None:
        return None
    if stmap.direction == "redistort":
        return mask & stmap.valid
    from ..tools.stmap import pixels_from_st

    source = np.rint(pixels_from_st(stmap.st, stmap.source_size)).astype(int)
    w, h = stmap.source_size
    inside = stmap.valid & (source[..., 0] >= 0) & (source[..., 0] < w) & (source[..., 1] >= 0) & (source[..., 1] < h)
    trusted = np.zeros(stmap.valid.shape, bool)
    trusted[inside] = mask[source[..., 1][inside], source[..., 0][inside]]
    return trusted


def untrusted_corners_sentence(cal: Calibration, threshold_px: float | None = None) -> str | None:
    """'frame corners +/- 35 px: the board never reached them; shoot it there', or None when every frame
    corner is trusted (or nothing is known)."""
    quality = cal.quality
    if not quality or "corner_std_aligned_px" not in quality:
        return None
    threshold = quality["trusted"]["threshold_px"] if threshold_px is None else threshold_px
    mask = trusted_mask(cal, threshold_px=threshold)
    w, h = cal.image_size
    names = ("top-left", "top-right", "bottom-left", "bottom-right")
    corners = frame_corners((w, h))
    lit = image_circle.inside(quality.get("image_circle"), corners)  # a black corner is nobody's to shoot
    doubts = quality.get("corner_model_doubt_px") or [None] * 4
    bad = [(name, std, doubt) for (x, y), name, std, doubt, seen in zip(corners.astype(int), names,
                                                                       quality["corner_std_aligned_px"], doubts, lit)
           if seen and (std is None or std > threshold or not mask[y, x])]
    if not bad:
        return None

    def figure(value):
        return "folds" if value is None else f"{value:.2g}" if value < 10 else f"{value:.0f}"

    known = " / ".join(figure(std) for _, std, _ in bad)
    which = ", ".join(name for name, _, _ in bad)
    doubt = ""
    if "corner_model_doubt_px" in quality and quality.get("model_doubt", {}).get("models"):
        doubt = f", the models the photos cannot tell apart {' / '.join(figure(d) for _, _, d in bad)} px apart"
    return f"frame corners ({which}) +/- {known} px{doubt}: the board never reached them; shoot it there"
