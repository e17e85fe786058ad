"""The Kannala-Brandt fisheye model (OpenCV's cv::fisheye), written on rays so that it holds rays at and
beyond 90 degrees from the optical axis (180-220 degree lenses).

For a ray (X, Y, Z) in the camera frame (x right, y down, z forward; any length):

    rho = sqrt(X^2 + Y^2)
    theta = atan2(rho, Z)                            the ray's angle from the optical axis, 0..pi
    theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8)
    (x_d, y_d) = theta_d (X, Y) / rho                the distorted normalised point
    u = fx x_d + skew y_d + cx,  v = fy y_d + cy

For Z > 0 this is cv2.fisheye.projectPoints exactly: OpenCV writes theta = atan(r), r = rho / Z, which
is the same angle; it cannot express a ray with Z <= 0, which this form can. An equidistant lens is
k = 0 (theta_d = theta), so fx is then the pixels per radian of ray angle.

The model is a lens only while theta_d grows with theta: past the first zero of d theta_d / d theta
(`max_theta`), two ray angles give one image radius. Rays beyond it are invalid, as a polynomial
model's points past its fold are (core/lens/undistort.py).

Coefficients: (4,) arrays (k1, k2, k3, k4). Inside the calibration they sit in the FULL_ORDER slots of
the same names (core/lens/distortion.py), with p1 = p2 = 0.
"""
from __future__ import annotations

import numpy as np

#: The coefficient names, in OpenCV's cv::fisheye order.
COEFFICIENTS = ("k1", "k2", "k3", "k4")
#: Below this rho / |Z| a ray is treated as on the axis: the derivatives take their limits there.
_AXIS = 1e-8
#: Newton iterations for inverting theta_d(theta); it needs 4 to 8 inside the valid range.
_NEWTON_STEPS = 50


def _poly(t2, k):
    """theta_d / theta as a function of theta^2."""
    return 1.0 + t2 * (k[0] + t2 * (k[1] + t2 * (k[2] + t2 * k[3])))


def theta_d(theta: np.ndarray, k) -> np.ndarray:
    """theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8), radians; any shape."""
    return theta * _poly(theta * theta, k)


def theta_d_slope(theta: np.ndarray, k) -> np.ndarray:
    """d theta_d / d theta = 1 + 3 k1 theta^2 + 5 k2 theta^4 + 7 k3 theta^6 + 9 k4 theta^8."""
    t2 = theta * theta
    return 1.0 + t2 * (3 * k[0] + t2 * (5 * k[1] + t2 * (7 * k[2] + t2 * 9 * k[3])))


def max_theta(k, limit: float = np.pi) -> float:
    """The largest ray angle the model holds, radians: the first theta in (0, limit] where theta_d
    stops growing (d theta_d / d theta = 0), or `limit` when it grows all the way."""
    k = np.asarray(k, dtype=float)
    # d theta_d / d theta is a polynomial in s = theta^2: 9 k4 s^4 + 7 k3 s^3 + 5 k2 s^2 + 3 k1 s + 1.
    coefficients = np.trim_zeros([9 * k[3], 7 * k[2], 5 * k[1], 3 * k[0], 1.0], "f")
    if len(coefficients) < 2:
        return float(limit)
    roots = np.roots(coefficients)
    real = roots.real[(np.abs(roots.imag) <= 1e-9 * np.maximum(1.0, np.abs(roots.real))) & (roots.real > 0)]
    if len(real) == 0:
        return float(limit)
    return float(min(limit, np.sqrt(real.min())))


def _axis_safe(X, Y, Z):
    """rho, theta, w = theta / rho and the on-axis mask, arrays of the points' shape.

    On the axis (rho <= 1e-8 Z, Z > 0) w is its limit 1 / Z. A ray straight backwards (rho = 0, Z < 0)
    has no image point (every direction of the image circle's rim is as good): w is NaN there.
    """
    rho = np.hypot(X, Y)
    theta = np.arctan2(rho, Z)
    on_axis = (rho <= _AXIS * np.abs(Z)) & (Z > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        w = np.where(on_axis, 1.0 / np.where(on_axis, Z, 1.0),
                     np.where(rho > 0, theta / np.where(rho > 0, rho, 1.0), np.nan))
    return rho, theta, w, on_axis


def distort_rays(X: np.ndarray, Y: np.ndarray, Z: np.ndarray, k) -> tuple[np.ndarray, np.ndarray]:
    """(x_d, y_d) of rays given as X, Y, Z arrays of any (equal) shape (module docstring); NaN for a
    ray straight backwards."""
    _, theta, w, _ = _axis_safe(X, Y, Z)
    s = w * _poly(theta * theta, k)
    return X * s, Y * s


def distort_rays_derivatives(X: np.ndarray, Y: np.ndarray, Z: np.ndarray, k):
    """The distortion of rays and its derivatives.

    Args:
        X, Y, Z: the rays' camera-frame coordinates, arrays of any (equal) shape.
        k: (4,) coefficients (k1, k2, k3, k4).
    Returns:
        (x_d, y_d);
        d_ray: ((dxd/dX, dxd/dY, dxd/dZ), (dyd/dX, dyd/dY, dyd/dZ));
        d_k: for k1..k4 the pair (dxd/dk, dyd/dk).
    """
    rho, theta, w, on_axis = _axis_safe(X, Y, Z)
    t2 = theta * theta
    s = w * _poly(t2, k)  # x_d = s X
    slope = theta_d_slope(theta, k)
    n2 = rho * rho + Z * Z
    # ds/dX = X q, ds/dY = Y q with q = (slope Z / n2 - theta_d / rho) / rho^2; on the axis its limit is
    # (2 k1 - 2/3) / Z^3 (the series of atan), where the formula would cancel to nothing.
    safe_rho = np.where(on_axis, 1.0, rho)
    with np.errstate(divide="ignore", invalid="ignore"):
        q = np.where(on_axis, (2.0 * k[0] - 2.0 / 3.0) / Z**3,
                     (slope * Z / n2 - s) / (safe_rho * safe_rho))
        dz = -slope / n2  # ds/dZ
    xd, yd = X * s, Y * s
    xy_q = X * Y * q
    d_ray = ((s + X * X * q, xy_q, X * dz), (xy_q, s + Y * Y * q, Y * dz))
    powers = [t2, t2 * t2, t2 * t2 * t2, t2 * t2 * t2 * t2]  # d (theta_d / theta) / d k_i
    d_k = tuple((X * w * p, Y * w * p) for p in powers)
    return (xd, yd), d_ray, d_k


def theta_from_theta_d(td: np.ndarray, k, limit: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Invert theta_d(theta) on [0, max_theta(k)] by safeguarded Newton.

    Args:
        td: distorted angles (image radii in normalised units), >= 0, any shape.
        k: (4,) coefficients.
        limit: the largest angle to consider, radians (default `max_theta(k)`).
    Returns:
        theta: same shape, radians; ok: bool, False where td is beyond what the model reaches
        (theta_d(limit)), is not finite, or Newton did not converge to 1e-14.
    """
    td = np.asarray(td, dtype=float)
    top = max_theta(k) if limit is None else float(limit)
    td_top = float(theta_d(np.array(top), k))
    ok = np.isfinite(td) & (td >= 0) & (td <= td_top)
    theta = np.clip(np.where(ok, td, 0.0), 0.0, top)  # theta = theta_d is exact for k = 0
    lo = np.zeros_like(theta)
    hi = np.full_like(theta, top)
    for _ in range(_NEWTON_STEPS):
        f = theta_d(theta, k) - td
        lo = np.where(f < 0, theta, lo)  # theta_d is increasing on [0, top]: keep a bracket
        hi = np.where(f > 0, theta, hi)
        slope = theta_d_slope(theta, k)
        with np.errstate(divide="ignore", invalid="ignore"):
            step = theta - f / slope
        outside = ~np.isfinite(step) | (step <= lo) | (step >= hi)
        new = np.where(outside, 0.5 * (lo + hi), step)
        done = np.abs(new - theta) <= 1e-15 * np.maximum(1.0, theta)
        theta = np.where(ok, new, 0.0)
        if np.all(done | ~ok):
            break
    residual = np.abs(theta_d(theta, k) - td)
    ok &= residual <= 1e-14 * np.maximum(1.0, td)
    return theta, ok


def rays_from_distorted(xd: np.ndarray, k, limit: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Unit rays of distorted normalised points: the inverse of `distort_rays`.

    Args:
        xd: (..., 2) distorted normalised points.
        k: (4,) coefficients; limit: as in `theta_from_theta_d`.
    Returns:
        rays: (..., 3) unit vectors in the camera frame; ok: (...) bool as in `theta_from_theta_d`.
    """
    xd = np.asarray(xd, dtype=float)
    r = np.hypot(xd[..., 0], xd[..., 1])
    theta, ok = theta_from_theta_d(r, k, limit)
    with np.errstate(divide="ignore", invalid="ignore"):
        c = np.where(r > 0, np.sin(theta) / np.where(r > 0, r, 1.0), 1.0)
    rays = np.stack([xd[..., 0] * c, xd[..., 1] * c, np.cos(theta)], axis=-1)
    return rays, ok
