"""The inverse of the distortion model: distorted normalised (or pixel) coordinates back to ideal ones.

`distortion.distort` maps ideal normalised points to distorted ones (docs/conventions.md). Going back
has no closed form, so this module solves distort(xy) = xd per point with Newton's method on the
analytic Jacobian (`distortion.distort_xy_derivatives`), with a backtracking line search, and reports for
every point whether it converged.

A polynomial model is only a lens inside the radius where it stops being monotonic: past that radius
(strong k3, or k1 < 0 with nothing to hold it), r_d = r * radial(r) turns round and two ideal radii map
to one distorted radius. Such points are marked invalid rather than solved to a meaningless root. The
fold-free region is what mrcal calls the valid-intrinsics region; `valid_ideal` tests it.

Every function takes the model's name (core/lens/distortion.py), default "brown", the formula every
polynomial model shares. The division models use the same Newton solver on their own formula. The
fisheye is inverted on its ray angle (core/lens/fisheye.py), and its *ideal* normalised point (X/Z, Y/Z)
exists only for rays in front of the camera: a pixel whose ray is at or beyond 90 degrees from the axis
has no pinhole image and comes back not ok. `rays_from_pixels` and `pixels_from_rays` work on rays
instead and hold every direction the lens sees. The anamorphic models are defined undistorting, as 3DE
defines them: undistorting is their formula, and distorting is their Newton solve
(core/lens/anamorphic.py), which also says where they fold.
"""
from __future__ import annotations

import math

import numpy as np

from . import anamorphic, division, fisheye
from .camera_model import lens
from .distortion import (ANAMORPHIC, DIVISION, FISHEYE, POLYNOMIAL, anamorphic_values, distort, distort_xy_derivatives,
                         family, fisheye_k)
from .projection import normalised_from_pixels, pixels_from_normalised

#: Convergence threshold on |distort(xy) - xd|, normalised units. 1e-12 is about 1e-8 px at f = 5000.
DEFAULT_TOL = 1e-12
#: Newton iterations allowed per point. Well inside the valid region it needs 3 to 6.
DEFAULT_MAX_ITER = 60
#: Points are solved in chunks of this many, to bound memory on 24-megapixel maps.
CHUNK = 1 << 18


def fold_radius_squared(full: np.ndarray, model: str = "brown") -> float:
    """Where the radial part of the model folds back, as an ideal (pinhole) radius squared.

    Args:
        full: FULL_ORDER coefficients.
        model: the model `full` belongs to.
    Returns:
        The smallest s = r^2 > 0 with d(r radial(r))/dr = 1 + 3 k1 s + 5 k2 s^2 + 7 k3 s^3 + 9 k4 s^4 = 0
        (normalised units squared), or inf if the radial model is monotonic everywhere. For the division
        models, `division.fold_radius_squared`; for the fisheye, tan^2 of its `max_theta` (inf when that
        is 90 degrees or more: every pinhole point is then inside).
    """
    kind = family(model)
    if kind == ANAMORPHIC:  # not radially symmetric: its fold is found point by point (anamorphic.py)
        return float("inf")
    if kind == DIVISION:
        return division.fold_radius_squared(float(full[0]), float(full[1]))
    if kind == FISHEYE:
        top = fisheye.max_theta(fisheye_k(full))
        return math.tan(top) ** 2 if top < math.pi / 2 else float("inf")
    k1, k2, _p1, _p2, k3, k4 = (float(c) for c in full[:6])
    # numpy.roots wants the highest power first; trailing zero leading coefficients are dropped by it.
    coefficients = np.trim_zeros([9 * k4, 7 * k3, 5 * k2, 3 * k1, 1.0], "f")
    if len(coefficients) < 2:
        return float("inf")
    roots = np.roots(coefficients)
    real = roots[(np.abs(roots.imag) <= 1e-9 * np.maximum(1.0, np.abs(roots.real))) & (roots.real > 0)]
    return float(real.real.min()) if len(real) else float("inf")


def reachable_radius(full: np.ndarray, fold_r2: float, model: str = "brown") -> float:
    """A distorted radius (normalised) that no point inside the fold radius reaches: a polynomial
    model's radial part is increasing up to its fold, so r_d <= r_f radial(r_f) there, and the
    tangential terms add at most 3 (|p1| + |p2|) r_f^2. inf for other families or without a fold.

    Distorted points beyond it have no valid preimage: the inverse marks them at once instead of
    letting Newton's method search for one until its iteration limit.
    """
    if family(model) != POLYNOMIAL or not math.isfinite(fold_r2):
        return math.inf
    k1, k2, p1, p2, k3, k4 = (float(c) for c in full[:6])
    s = fold_r2
    radial = 1 + k1 * s + k2 * s * s + k3 * s ** 3 + k4 * s ** 4
    return math.sqrt(s) * abs(radial) + 3 * (abs(p1) + abs(p2)) * s


def valid_ideal(xy: np.ndarray, full: np.ndarray, fold_r2: float | None = None, model: str = "brown") -> np.ndarray:
    """Whether ideal normalised points lie where the model is one-to-one.

    Args:
        xy: (..., 2) ideal normalised coordinates.
        full: FULL_ORDER coefficients.
        fold_r2: `fold_radius_squared(full, model)`, if already known.
        model: the model `full` belongs to.
    Returns:
        (...) bool: inside the radial fold radius and with a positive Jacobian determinant (the
        tangential terms can fold the plane too, which the radial check alone would miss).
    """
    if family(model) == ANAMORPHIC:
        flat = np.asarray(xy, dtype=float).reshape(-1, 2)
        _, _, ok = anamorphic.distort_parts(*anamorphic_values(model, full), flat[:, 0], flat[:, 1])
        return ok.reshape(np.shape(xy)[:-1])
    if fold_r2 is None:
        fold_r2 = fold_radius_squared(full, model)
    flat = np.asarray(xy, dtype=float).reshape(-1, 2)
    r2 = np.einsum("ij,ij->i", flat, flat)
    ok = np.isfinite(r2) & (r2 < fold_r2)
    (a, b), (c, d) = _point_jacobian(np.where(ok[:, None], flat, 0.0), full, model)
    det = a * d - b * c
    return (ok & (det > 0)).reshape(np.shape(xy)[:-1])


def _point_jacobian(xy: np.ndarray, full: np.ndarray, model: str):
    """((dxd/dx, dxd/dy), (dyd/dx, dyd/dy)) at (N, 2) ideal points, each (N,): `distort_jacobians`'
    d_xy without the coefficients' derivatives, which neither the solve nor the fold test needs."""
    _, d_xy, _ = distort_xy_derivatives(model, xy[:, 0], xy[:, 1], full, ())
    return d_xy


def _solve_chunk(xd, full, fold_r2, tol, max_iter, model):
    """Newton with backtracking for one (N, 2) chunk of distorted points; see undistort_normalised."""
    xy = xd.copy()  # the distorted point is the usual start: exact for no distortion, close for mild
    # Starting outside the fold radius would converge to the wrong branch; start at its edge instead.
    if np.isfinite(fold_r2):
        r2 = np.einsum("ij,ij->i", xy, xy)
        too_far = r2 >= fold_r2
        xy[too_far] *= np.sqrt(0.9 * fold_r2 / r2[too_far])[:, None]
    residual = distort(xy, full, model) - xd
    err = np.hypot(residual[:, 0], residual[:, 1])
    converged = err <= tol
    active = ~converged & np.isfinite(err)
    for _ in range(max_iter):
        idx = np.flatnonzero(active)
        if len(idx) == 0:
            break
        p = xy[idx]
        (j00, j01), (j10, j11) = _point_jacobian(p, full, model)
        det = j00 * j11 - j01 * j10
        singular = ~(np.abs(det) > 1e-300)
        det = np.where(singular, 1.0, det)
        r = residual[idx]
        step = np.empty_like(p)
        step[:, 0] = (j11 * r[:, 0] - j01 * r[:, 1]) / det
        step[:, 1] = (-j10 * r[:, 0] + j00 * r[:, 1]) / det
        # Backtrack: halve the step until the residual shrinks and the point stays unfolded.
        scale = np.ones(len(idx))
        accepted = np.zeros(len(idx), bool)
        new_p = p.copy()
        new_res = r.copy()
        new_err = err[idx].copy()
        for _halving in range(30):
            todo = ~accepted
            if not todo.any():
                break
            cand = p[todo] - scale[todo, None] * step[todo]
            cand_res = distort(cand, full, model) - xd[idx[todo]]
            cand_err = np.hypot(cand_res[:, 0], cand_res[:, 1])
            inside = np.einsum("ij,ij->i", cand, cand) < fold_r2
            good = (cand_err < err[idx[todo]]) & inside & np.isfinite(cand_err)
            where = np.flatnonzero(todo)[good]
            new_p[where] = cand[good]
            new_res[where] = cand_res[good]
            new_err[where] = cand_err[good]
            accepted[where] = True
            scale[todo] *= 0.5
        xy[idx] = new_p
        residual[idx] = new_res
        err[idx] = new_err
        done = new_err <= tol
        converged[idx[done]] = True
        # A point that cannot improve (no descent step, singular Jacobian) stops unconverged.
        stuck = (~accepted | singular) & ~done
        active[idx[done | stuck]] = False
    return xy, converged, err


def undistort_normalised(
    xd: np.ndarray, full: np.ndarray, tol: float = DEFAULT_TOL, max_iter: int = DEFAULT_MAX_ITER,
    model: str = "brown",
):
    """Invert the distortion model point by point.

    Args:
        xd: (..., 2) distorted normalised coordinates.
        full: FULL_ORDER coefficients.
        tol: convergence threshold on |distort(xy) - xd|, normalised units.
        max_iter: Newton iterations per point.
        model: the model `full` belongs to (module docstring).
    Returns:
        xy: (..., 2) ideal normalised coordinates (meaningless where `ok` is False);
        ok: (...) bool, True where Newton converged to within `tol` *and* the solution lies in the
            fold-free region (`valid_ideal`). False means no trustworthy preimage exists: the point is
            beyond what the lens model can produce (for the fisheye: its ray is at or beyond 90 degrees
            from the axis), or the iteration failed.
    """
    full = np.asarray(full, dtype=float)
    xd = np.asarray(xd, dtype=float)
    if family(model) == FISHEYE:
        rays, ok = fisheye.rays_from_distorted(xd, fisheye_k(full))
        ok &= rays[..., 2] > 0
        with np.errstate(divide="ignore", invalid="ignore"):
            xy = rays[..., :2] / np.where(ok, rays[..., 2], 1.0)[..., None]
        return xy, ok
    if family(model) == ANAMORPHIC:  # the model's own direction: a formula, no solve
        p, rescaled = anamorphic_values(model, full)
        with np.errstate(invalid="ignore", over="ignore"):
            x, y = anamorphic.undistort_parts(p, rescaled, xd[..., 0], xd[..., 1])
            ok = anamorphic.undistorted_ok(p, rescaled, xd[..., 0], xd[..., 1])
        return np.stack([x, y], axis=-1), ok & np.isfinite(x) & np.isfinite(y)
    shape = xd.shape[:-1]
    flat = xd.reshape(-1, 2)
    fold_r2 = fold_radius_squared(full, model)
    xy = np.empty_like(flat)
    ok = np.zeros(len(flat), bool)
    if not np.any(full):
        finite = np.all(np.isfinite(flat), axis=1)
        return flat.reshape(xd.shape).copy(), finite.reshape(shape)
    reach = reachable_radius(full, fold_r2, model)
    for start in range(0, len(flat), CHUNK):
        part = flat[start : start + CHUNK]
        finite = np.all(np.isfinite(part), axis=1)
        if math.isfinite(reach):  # past every point the model can produce: nothing to solve
            finite &= np.einsum("ij,ij->i", part, part) <= reach * reach
        sol = np.full_like(part, np.nan)
        conv = np.zeros(len(part), bool)
        if finite.any():
            s, c, _ = _solve_chunk(part[finite], full, fold_r2, tol, max_iter, model)
            sol[finite] = s
            conv[finite] = c
        valid = conv & valid_ideal(np.where(conv[:, None], sol, 0.0), full, fold_r2, model)
        xy[start : start + CHUNK] = sol
        ok[start : start + CHUNK] = valid
    return xy.reshape(xd.shape), ok.reshape(shape)


def undistort_pixels(
    K: np.ndarray,
    full: np.ndarray,
    uv: np.ndarray,
    K_ideal: np.ndarray | None = None,
    tol: float = DEFAULT_TOL,
    max_iter: int = DEFAULT_MAX_ITER,
    model: str = "brown",
):
    """Distorted pixels to ideal pinhole pixels.

    Args:
        K: (3, 3) camera matrix of the distorted image.
        full: FULL_ORDER coefficients.
        uv: (..., 2) distorted pixels, OpenCV's integer-centre convention.
        K_ideal: (3, 3) camera matrix of the ideal image (e.g. an overscanned one); defaults to K.
        tol, max_iter, model: as in `undistort_normalised`.
    Returns:
        uv_ideal: (..., 2) pixels in the ideal image; ok: (...) bool as in `undistort_normalised`.
    """
    xy, ok = undistort_normalised(normalised_from_pixels(K, np.asarray(uv, float)), full, tol, max_iter, model)
    return pixels_from_normalised(K if K_ideal is None else K_ideal, xy), ok


def distort_pixels(K: np.ndarray, full: np.ndarray, uv_ideal: np.ndarray, K_ideal: np.ndarray | None = None,
                   model: str = "brown"):
    """Ideal pinhole pixels to distorted pixels (the forward model), with the validity of each.

    Args:
        K: (3, 3) camera matrix of the distorted image.
        full: FULL_ORDER coefficients.
        uv_ideal: (..., 2) pixels of the ideal image.
        K_ideal: (3, 3) camera matrix of the ideal image; defaults to K.
        model: the model `full` belongs to.
    Returns:
        uv: (..., 2) distorted pixels; ok: (...) bool, False where the ideal point is past the fold.
    """
    xy = normalised_from_pixels(K if K_ideal is None else K_ideal, np.asarray(uv_ideal, float))
    full = np.asarray(full, float)
    if family(model) == ANAMORPHIC:  # its Newton solve says where it holds: one solve, not two
        xd, yd, ok = anamorphic.distort_parts(*anamorphic_values(model, full), xy[..., 0], xy[..., 1])
        return pixels_from_normalised(K, np.stack([xd, yd], axis=-1)), ok
    return pixels_from_normalised(K, distort(xy, full, model)), valid_ideal(xy, full, model=model)


def rays_from_pixels(K: np.ndarray, full: np.ndarray, uv: np.ndarray, model: str = "brown",
                     tol: float = DEFAULT_TOL, max_iter: int = DEFAULT_MAX_ITER):
    """Unit rays in the camera frame of distorted pixels: what the lens sees at each pixel.

    Args:
        K: (3, 3) camera matrix; full: FULL_ORDER coefficients; model: the model `full` belongs to.
        uv: (..., 2) pixels, OpenCV's integer-centre convention.
        tol, max_iter: as in `undistort_normalised` (the fisheye's inverse has its own tolerance).
    Returns:
        rays: (..., 3) unit vectors (x right, y down, z forward); a fisheye's reach past 90 degrees
        (z <= 0); ok: (...) bool, False where the pixel has no ray within the model's valid region.
    """
    xd = normalised_from_pixels(K, np.asarray(uv, float))
    full = np.asarray(full, float)
    if family(model) == FISHEYE:
        return fisheye.rays_from_distorted(xd, fisheye_k(full))
    xy, ok = undistort_normalised(xd, full, tol, max_iter, model)
    rays = np.concatenate([xy, np.ones(xy.shape[:-1] + (1,))], axis=-1)
    with np.errstate(invalid="ignore"):
        rays = rays / np.linalg.norm(rays, axis=-1, keepdims=True)
    return rays, ok


def pixels_from_rays(K: np.ndarray, full: np.ndarray, rays: np.ndarray, model: str = "brown"):
    """Distorted pixels of camera-frame rays, with the validity of each: the inverse of `rays_from_pixels`.

    Args:
        K: (3, 3); full: FULL_ORDER coefficients; model: the model `full` belongs to.
        rays: (..., 3) directions in the camera frame (any length).
    Returns:
        uv: (..., 2) pixels; ok: (...) bool, False for a ray the model does not hold: behind the image
        plane for the pinhole models, past `max_theta` for the fisheye, or past a fold.
    """
    rays = np.asarray(rays, dtype=float)
    full = np.asarray(full, float)
    X, Y, Z = rays[..., 0], rays[..., 1], rays[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        xd, yd = lens(model, X, Y, Z, full)
    uv = pixels_from_normalised(K, np.stack([xd, yd], axis=-1))
    if family(model) == FISHEYE:
        ok = np.arctan2(np.hypot(X, Y), Z) < fisheye.max_theta(fisheye_k(full))
    else:
        front = Z > 0
        with np.errstate(divide="ignore", invalid="ignore"):
            xy = np.stack([X, Y], axis=-1) / np.where(front, Z, 1.0)[..., None]
        ok = front & valid_ideal(np.where(front[..., None], xy, 0.0), full, model=model)
    return uv, ok & np.all(np.isfinite(uv), axis=-1)
