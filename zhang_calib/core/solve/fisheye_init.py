"""A start for the fisheye model where Zhang's pinhole closed form has none: an equidistant lens.

Zhang's closed form needs each view's board-to-pixel homography, and a fisheye photo has none: its
straight lines are curves, and a board that reaches 90 degrees from the axis has no pinhole image at
all. What a fisheye does keep is the angle of each ray. So this start assumes the simplest fisheye,
the equidistant one (theta_d = theta, no k), with the principal point at the frame centre, and only
searches its one unknown, f (pixels per radian):

1. For a trial f, every observed pixel becomes a unit ray: theta = |u - c| / f around the centre.
2. A plane seen by a central camera maps to rays by a homography, ray ~ H [X, Y, 1], whatever the
   rays' angle, so the direct linear transform on the rays (ray x H b = 0) gives H per view. With the
   rays calibrated, H = lambda [r1 r2 t] (Zhang's section 3.1 with K = I), and the sign of lambda is
   the one that puts the board in front along its rays.
3. The trial f is scored by how far the rays of the board's points through those poses fall from the
   observed rays, in pixels (angle times f). Too wide or too narrow an f bends the rays so that no
   plane fits them; the right one leaves only the lens's departure from equidistance.

f is searched over lenses of 60 to 300 degrees across the frame diagonal, then refined by golden
section. The result starts the refinement as an equidistant fisheye; the linear distortion estimate
(core/solve/distortion_estimate.py) then adds k1..k4. Nothing here needs the board to be in front of the
image plane, which is why it works on the full-frame and circular fisheye photos that OpenCV's
fisheye::calibrate fails on: its start goes through undistorted pinhole points and homographies.
"""
from __future__ import annotations

import numpy as np

from ..lens.camera_model import StackedPoints
from ..errors import DegenerateGeometryError
from ..rotation import matrix_to_rodrigues

#: Trial lenses for the coarse search, degrees across the frame diagonal.
FOV_SEARCH_DEG = (60.0, 300.0)
COARSE_STEPS = 25
#: Golden-section steps after the coarse search: the bracket shrinks by 0.618 a step.
GOLDEN_STEPS = 30


def rays_equidistant(image: np.ndarray, f: float, centre: np.ndarray, aspect: float = 1.0) -> np.ndarray:
    """(..., 3) unit rays of (..., 2) pixels through an equidistant lens of f pixels per radian (fy = f
    / aspect), centred on `centre` (2,)."""
    d = (np.asarray(image, float) - centre) / [f, f / aspect]
    theta = np.hypot(d[..., 0], d[..., 1])
    with np.errstate(invalid="ignore", divide="ignore"):
        c = np.where(theta > 0, np.sin(theta) / np.where(theta > 0, theta, 1.0), 1.0)
    return np.stack([d[..., 0] * c, d[..., 1] * c, np.cos(theta)], axis=-1)


def _ray_homographies(board: np.ndarray, rays: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """(n, 3, 3) H with rays ~ H [X, Y, 1], by DLT on (n, m, 2) board points and (n, m, 3) rays.

    The board points are normalised (zero mean, unit spread) for the solve and the result is mapped
    back; the rays are unit vectors already.
    """
    n, m, _ = board.shape
    w = valid.astype(float)
    count = w.sum(axis=1, keepdims=True)
    centre = (board * w[..., None]).sum(axis=1) / count
    spread = np.sqrt((((board - centre[:, None]) ** 2).sum(-1) * w).sum(axis=1) / count[:, 0])
    b = (board - centre[:, None]) / spread[:, None, None]
    B = np.concatenate([b, np.ones((n, m, 1))], axis=-1)  # (n, m, 3)
    x, y, z = rays[..., 0:1], rays[..., 1:2], rays[..., 2:3]
    zero = np.zeros_like(B)
    # Rows of [ray]x (H B) = 0 in the 9 unknowns of H, row-major: three rows per point, rank two.
    rows = np.stack([
        np.concatenate([zero, -z * B, y * B], axis=-1),
        np.concatenate([z * B, zero, -x * B], axis=-1),
        np.concatenate([-y * B, x * B, zero], axis=-1),
    ], axis=2) * w[..., None, None]
    _, _, Vt = np.linalg.svd(rows.reshape(n, 3 * m, 9), full_matrices=False)
    Hn = Vt[:, -1].reshape(n, 3, 3)
    T = np.zeros((n, 3, 3))  # board -> normalised board
    T[:, 0, 0] = T[:, 1, 1] = 1.0 / spread
    T[:, :2, 2] = -centre / spread[:, None]
    T[:, 2, 2] = 1.0
    return Hn @ T


def poses_from_ray_homographies(H: np.ndarray, board: np.ndarray, rays: np.ndarray, valid: np.ndarray):
    """(n, 6) poses (rvec, tvec) and (n, 3, 3) rotations from ray homographies H = lambda [r1 r2 t].

    lambda's size makes |r1| = 1 (Zhang's section 3.1); its sign puts the board's points in front
    along their observed rays (positive depth), which a fisheye needs since a ray may point backwards.
    """
    scale = 1.0 / np.linalg.norm(H[:, :, 0], axis=1)
    B = np.concatenate([board, np.ones(board.shape[:2] + (1,))], axis=-1)
    depth = np.einsum("nij,nmj,nmi->nm", H, B, rays)
    sign = np.where((np.sign(depth) * valid).sum(axis=1) < 0, -1.0, 1.0)
    A = H * (scale * sign)[:, None, None]
    r1, r2, t = A[:, :, 0], A[:, :, 1], A[:, :, 2]
    M = np.stack([r1, r2, np.cross(r1, r2)], axis=2)
    U, _, Vt = np.linalg.svd(M)
    flip = np.linalg.det(U @ Vt) < 0
    U[flip, :, 2] *= -1.0
    R = U @ Vt
    rvecs = np.array([matrix_to_rodrigues(r) for r in R])
    return np.concatenate([rvecs, t], axis=1), R


def angular_misfit(f: float, pts: StackedPoints, centre: np.ndarray, aspect: float = 1.0):
    """How well an equidistant lens of f pixels per radian explains every view.

    Returns:
        (RMS of the angle between observed and posed rays times f, pixels; the (n, 6) poses).
    """
    n, m = pts.n_views, pts.per_view
    board = pts.board.reshape(n, m, 2)
    valid = pts.valid.reshape(n, m)
    rays = rays_equidistant(pts.image.reshape(n, m, 2), f, centre, aspect)
    H = _ray_homographies(board, rays, valid)
    poses, R = poses_from_ray_homographies(H, board, rays, valid)
    posed = np.einsum("nij,nmj->nmi", R[:, :, :2], board) + poses[:, None, 3:]
    posed /= np.linalg.norm(posed, axis=-1, keepdims=True)
    cosine = np.clip(np.einsum("nmi,nmi->nm", posed, rays), -1.0, 1.0)
    angle = np.arccos(cosine)[valid]
    return float(f * np.sqrt(np.mean(angle * angle))), poses


def equidistant_start(pts: StackedPoints, image_size, centre: np.ndarray | None = None,
                      f_fixed: float | None = None, aspect: float = 1.0):
    """The equidistant fisheye that best explains the views, and each view's pose.

    Args:
        pts: the stacked observations.
        image_size: (W, H) pixels.
        centre: (2,) principal point, pixels; default the frame centre ((W-1)/2, (H-1)/2).
        f_fixed: use this f (pixels per radian) instead of searching for it.
        aspect: fx / fy, when known (1 otherwise).
    Returns:
        K: (3, 3) with fx = f, fy = f / aspect, no skew; poses: (n, 6) rows (rvec, tvec);
        misfit: the angular RMS at f, pixels (`angular_misfit`).
    Raises:
        DegenerateGeometryError: no trial lens explains the views (no finite misfit).
    """
    w, h = (float(s) for s in image_size)
    centre = np.array([(w - 1) / 2, (h - 1) / 2]) if centre is None else np.asarray(centre, float)
    if f_fixed is not None:
        misfit, poses = angular_misfit(f_fixed, pts, centre, aspect)
        return _K(f_fixed, centre, aspect), poses, misfit
    half_diagonal = 0.5 * np.hypot(w, h)
    fov = np.radians(np.linspace(*FOV_SEARCH_DEG, COARSE_STEPS))
    trials = half_diagonal / (0.5 * fov)  # f that puts the frame corner at fov / 2
    scores = np.array([angular_misfit(f, pts, centre, aspect)[0] for f in trials])
    if not np.isfinite(scores).any():
        raise DegenerateGeometryError(
            "no equidistant fisheye explains these views, so the fisheye has no start; check the board "
            "settings (counts, square size) and that every view shows the board")
    best = int(np.nanargmin(scores))
    lo, hi = trials[min(best + 1, len(trials) - 1)], trials[max(best - 1, 0)]  # trials fall with fov
    f = _golden_section(lambda f: angular_misfit(f, pts, centre, aspect)[0], lo, hi)
    misfit, poses = angular_misfit(f, pts, centre, aspect)
    return _K(f, centre, aspect), poses, misfit


def _K(f: float, centre: np.ndarray, aspect: float) -> np.ndarray:
    return np.array([[f, 0.0, centre[0]], [0.0, f / aspect, centre[1]], [0.0, 0.0, 1.0]])


def _golden_section(cost, lo: float, hi: float) -> float:
    """The minimum of a unimodal `cost` on [lo, hi], to a bracket 0.618^GOLDEN_STEPS of its width."""
    ratio = (np.sqrt(5.0) - 1.0) / 2.0
    a, b = lo, hi
    c, d = b - ratio * (b - a), a + ratio * (b - a)
    fc, fd = cost(c), cost(d)
    for _ in range(GOLDEN_STEPS):
        if fc < fd or not np.isfinite(fd):
            b, d, fd = d, c, fc
            c = b - ratio * (b - a)
            fc = cost(c)
        else:
            a, c, fc = c, d, fd
            d = a + ratio * (b - a)
            fd = cost(d)
    return float((a + b) / 2.0)
