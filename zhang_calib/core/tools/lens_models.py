"""Other tools' lens distortion models, written in our normalised coordinates so they can be compared.

Every function here takes our normalised coordinates (x, y) = ((u - cx)/fx, (v - cy)/fy), y down
(docs/conventions.md), and returns our normalised coordinates. What differs between tools is:

- **the direction of the closed form.** Blender's POLYNOMIAL and DIVISION, OpenCV and COLMAP *distort*
  (ideal -> distorted); Blender's NUKE model and the 3DEqualizer models *undistort* (distorted -> ideal).
  The other direction has no closed form in any of them and is solved numerically (`invert`).
- **the coordinates the coefficients live in.** libmv's NUKE model divides pixels by half the larger
  image side; 3DE divides centimetres on the filmback by half the filmback diagonal. Both are a uniform
  scale of our normalised coordinates, passed here as `scale` (model units per normalised unit).
- **the y axis.** 3DE's coordinates point y up; only its decentering terms notice.

Sources (cited in docs/conventions.md): libmv's distortion_models.h/.cc in Blender's source (POLYNOMIAL,
DIVISION, NUKE, BROWN), COLMAP's src/colmap/sensor/models.h (SIMPLE_RADIAL, RADIAL, OPENCV, FULL_OPENCV,
OPENCV_FISHEYE), and 3DEqualizer's Lens Distortion Plugin Kit (ldpk_radial_decentered_distortion.h,
ldpk_classic_3de_mixed_distortion.h, tde4_ldp_radial_deg_8.h).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..errors import InputError

#: The closed form maps ideal -> distorted.
DISTORT = "distort"
#: The closed form maps distorted -> ideal.
UNDISTORT = "undistort"


def _radial(x, y, coefficients):
    r2 = x * x + y * y
    poly = np.zeros_like(r2)
    for c in reversed(coefficients):
        poly = (poly + c) * r2
    return r2, 1.0 + poly


def polynomial(x, y, p, scale=1.0):
    """Blender's POLYNOMIAL (libmv ApplyPolynomialDistortionModel with p1 = p2 = 0): distorts.

    x_d = x (1 + k1 r^2 + k2 r^4 + k3 r^6), p = (k1, k2, k3).
    """
    _, radial = _radial(x, y, p)
    return x * radial, y * radial


def division(x, y, p, scale=1.0):
    """Blender's DIVISION (libmv ApplyDivisionDistortionModel): distorts, r the *ideal* radius.

    x_d = x / (1 + k1 r^2 + k2 r^4), p = (k1, k2).
    """
    _, radial = _radial(x, y, p)
    return x / radial, y / radial


def nuke(x, y, p, scale=1.0):
    """Blender's NUKE (libmv InvertNukeDistortionModel): undistorts, in units of half the larger side.

    With (a, b) = (x_d, y_d) * scale and r_d^2 = a^2 + b^2: ideal = (a, b) / (1 + k1 r_d^2 + k2 r_d^4)
    / scale, p = (k1, k2), scale = fx / (max(W, H / pixel_aspect) / 2) (see `nuke_scale`).
    """
    a, b = x * scale, y * scale
    _, radial = _radial(a, b, p)
    return a / radial / scale, b / radial / scale


def brown(x, y, p, scale=1.0):
    """Our brown4 formula, which is Blender's BROWN and OpenCV's 5-term model (k4 = 0): distorts.

    p = (k1, k2, p1, p2, k3, k4) in our (OpenCV's) convention; Blender's BROWN writes the tangential
    pair as (p2, -p1) in its y-up frame (core/tools/blender_camera.py).
    """
    k1, k2, p1, p2, k3, k4 = p
    r2, radial = _radial(x, y, (k1, k2, k3, k4))
    two_xy = 2.0 * x * y
    return (x * radial + p1 * two_xy + p2 * (r2 + 2.0 * x * x),
            y * radial + p1 * (r2 + 2.0 * y * y) + p2 * two_xy)


def opencv5(x, y, p, scale=1.0):
    """OpenCV's 5-coefficient model, p = (k1, k2, p1, p2, k3): distorts."""
    k1, k2, p1, p2, k3 = p
    return brown(x, y, (k1, k2, p1, p2, k3, 0.0))


def colmap_simple_radial(x, y, p, scale=1.0):
    """COLMAP SIMPLE_RADIAL, p = (k,): x_d = x (1 + k r^2). Distorts."""
    return polynomial(x, y, (p[0],))


def colmap_radial(x, y, p, scale=1.0):
    """COLMAP RADIAL, p = (k1, k2): x_d = x (1 + k1 r^2 + k2 r^4). Distorts."""
    return polynomial(x, y, (p[0], p[1]))


def colmap_opencv(x, y, p, scale=1.0):
    """COLMAP OPENCV, p = (k1, k2, p1, p2): OpenCV's formula without k3. Distorts."""
    k1, k2, p1, p2 = p
    return brown(x, y, (k1, k2, p1, p2, 0.0, 0.0))


def colmap_full_opencv(x, y, p, scale=1.0):
    """COLMAP FULL_OPENCV, p = (k1, k2, p1, p2, k3, k4, k5, k6): OpenCV's rational model. Distorts.

    radial = (1 + k1 r^2 + k2 r^4 + k3 r^6) / (1 + k4 r^2 + k5 r^4 + k6 r^6), tangential as OpenCV.
    """
    k1, k2, p1, p2, k3, k4, k5, k6 = p
    r2, numerator = _radial(x, y, (k1, k2, k3))
    _, denominator = _radial(x, y, (k4, k5, k6))
    radial = numerator / denominator
    two_xy = 2.0 * x * y
    return (x * radial + p1 * two_xy + p2 * (r2 + 2.0 * x * x),
            y * radial + p1 * (r2 + 2.0 * y * y) + p2 * two_xy)


def colmap_opencv_fisheye(x, y, p, scale=1.0):
    """COLMAP OPENCV_FISHEYE, p = (k1, k2, k3, k4): theta = atan(r), theta_d = theta (1 + k1 theta^2 +
    k2 theta^4 + k3 theta^6 + k4 theta^8), x_d = x theta_d / r. Distorts."""
    r = np.hypot(x, y)
    theta = np.arctan(r)
    t2 = theta * theta
    theta_d = theta * (1.0 + t2 * (p[0] + t2 * (p[1] + t2 * (p[2] + t2 * p[3]))))
    factor = np.where(r > 1e-12, theta_d / np.where(r > 1e-12, r, 1.0), 1.0)
    return x * factor, y * factor


def tde_radial4(x, y, p, scale=1.0):
    """3DE4 Radial - Standard, Degree 4 (LDPK radial_decentered_distortion, cylindric bending 0):
    undistorts, in diagonally normalised coordinates with y up.

    With (a, b) = (x_d, -y_d) * scale, r^2 = a^2 + b^2 and p = (c2, u1, v1, c4, u3, v3):
        a_u = a (1 + c2 r^2 + c4 r^4) + (r^2 + 2 a^2)(u1 + u3 r^2) + 2 a b (v1 + v3 r^2)
        b_u = b (1 + c2 r^2 + c4 r^4) + (r^2 + 2 b^2)(v1 + v3 r^2) + 2 a b (u1 + u3 r^2)
    and ideal = (a_u, -b_u) / scale; scale = focal / half the filmback diagonal (`tde_scale`).
    """
    c2, u1, v1, c4, u3, v3 = p
    a, b = x * scale, -y * scale
    r2 = a * a + b * b
    radial = 1.0 + r2 * (c2 + c4 * r2)
    u = u1 + u3 * r2
    v = v1 + v3 * r2
    a_u = a * radial + (r2 + 2.0 * a * a) * u + 2.0 * a * b * v
    b_u = b * radial + (r2 + 2.0 * b * b) * v + 2.0 * a * b * u
    return a_u / scale, -b_u / scale


def tde_classic(x, y, p, scale=1.0):
    """3DE Classic LD Model (LDPK classic_3de_mixed_distortion, anamorphic squeeze 1): undistorts,
    in diagonally normalised coordinates with y up.

    With (a, b) = (x_d, -y_d) * scale and p = (ld, cx, cy, qu) (Distortion, Curvature X, Curvature Y,
    Quartic Distortion):
        a_u = a (1 + ld a^2 + (ld + cx) b^2 + qu (a^2 + b^2)^2)
        b_u = b (1 + (ld + cy) a^2 + ld b^2 + qu (a^2 + b^2)^2)
    and ideal = (a_u, -b_u) / scale.
    """
    ld, cx, cy, qu = p
    a, b = x * scale, -y * scale
    a2, b2 = a * a, b * b
    quartic = qu * (a2 + b2) ** 2
    a_u = a * (1.0 + ld * a2 + (ld + cx) * b2 + quartic)
    b_u = b * (1.0 + (ld + cy) * a2 + ld * b2 + quartic)
    return a_u / scale, -b_u / scale


def tde_fisheye8(x, y, p, scale=1.0):
    """3DE4 Radial - Fisheye, Degree 8 (LDPK tde4_ldp_radial_deg_8): undistorts, in diagonally
    normalised coordinates (radially symmetric, so y up or down is the same).

    The distorted point is taken as an equisolid-angle projection and made plain (pinhole) first, then
    a radial polynomial acts on the plain point. With f = scale (the focal length in diagonally
    normalised units), (a, b) = (x_d, y_d) * scale, r = |(a, b)| and p = (c2, c4, c6, c8):
        phi = 2 asin(r / (2 f)),   r_plain = f tan(phi),   (a_p, b_p) = (a, b) r_plain / r
        (a_u, b_u) = (a_p, b_p) (1 + c2 r_p^2 + c4 r_p^4 + c6 r_p^6 + c8 r_p^8),  r_p = r_plain
    and ideal = (a_u, b_u) / scale. LDPK clips where the projection ends (r >= 2 f, phi >= 90 degrees)
    and beyond r_plain = 5 or |(a_u, b_u)| = 50; there it is no lens, so those points come back NaN.
    """
    a, b = x * scale, y * scale
    r = np.hypot(a, b)
    arg = r / (2.0 * scale)
    with np.errstate(invalid="ignore", divide="ignore"):
        phi = 2.0 * np.arcsin(np.minimum(arg, 1.0))
        r_plain = scale * np.tan(phi)
        factor = np.where(r > 0.0, r_plain / np.where(r > 0.0, r, 1.0), 1.0)
    held = (arg < 0.9999) & (phi < np.pi / 2 - 1e-5) & (r_plain <= 5.0)
    a_p, b_p = a * factor, b * factor
    r2 = a_p * a_p + b_p * b_p
    poly = 1.0 + r2 * (p[0] + r2 * (p[1] + r2 * (p[2] + r2 * p[3])))
    a_u, b_u = a_p * poly, b_p * poly
    held &= np.hypot(a_u, b_u) <= 50.0
    return np.where(held, a_u / scale, np.nan), np.where(held, b_u / scale, np.nan)


def tde_fisheye8_start(xy_ideal, p, scale=1.0):
    """Where to start inverting `tde_fisheye8`: the equisolid-angle image of the ideal point, without
    the polynomial (the pinhole point itself may lie past where the projection ends)."""
    r = np.hypot(xy_ideal[..., 0], xy_ideal[..., 1])
    r_esa = 2.0 * np.sin(np.arctan(r) / 2.0)
    factor = np.where(r > 0.0, r_esa / np.where(r > 0.0, r, 1.0), 1.0)
    return xy_ideal * factor[..., None]


@dataclass(frozen=True)
class LensModel:
    """A lens distortion formula of another tool.

    Attributes:
        name: our name for it, e.g. "tde-radial4".
        label: what the tool calls it, e.g. "3DE4 Radial - Standard, Degree 4".
        parameters: the coefficient names, in the order `function` takes them.
        direction: DISTORT or UNDISTORT: which way the closed form goes.
        function: f(x, y, p, scale) -> (x', y'), arrays of any (equal) shape, normalised units.
        start: g(xy, p, scale) -> (..., 2), where the numerical inverse starts (default: at xy).
    """

    name: str
    label: str
    parameters: tuple[str, ...]
    direction: str
    function: Callable
    start: Callable | None = None

    def _invert(self, xy, p, scale):
        start = None if self.start is None else self.start(np.asarray(xy, dtype=float), p, scale)
        return invert(lambda q: self.closed_form(q, p, scale), xy, start=start)

    def closed_form(self, xy: np.ndarray, p, scale: float = 1.0) -> np.ndarray:
        """(..., 2) normalised points through the closed form (its own direction)."""
        xy = np.asarray(xy, dtype=float)
        a, b = self.function(xy[..., 0], xy[..., 1], tuple(float(c) for c in p), scale)
        return np.stack([a, b], axis=-1)

    def distort(self, xy_ideal: np.ndarray, p, scale: float = 1.0):
        """(..., 2) ideal -> ((..., 2) distorted, (...) bool converged), normalised units."""
        if self.direction == DISTORT:
            out = self.closed_form(xy_ideal, p, scale)
            return out, np.all(np.isfinite(out), axis=-1)
        return self._invert(xy_ideal, p, scale)

    def undistort(self, xy_distorted: np.ndarray, p, scale: float = 1.0):
        """(..., 2) distorted -> ((..., 2) ideal, (...) bool converged), normalised units."""
        if self.direction == UNDISTORT:
            out = self.closed_form(xy_distorted, p, scale)
            return out, np.all(np.isfinite(out), axis=-1)
        return self._invert(xy_distorted, p, scale)


MODELS: dict[str, LensModel] = {m.name: m for m in (
    LensModel("blender-polynomial", "Blender POLYNOMIAL", ("k1", "k2", "k3"), DISTORT, polynomial),
    LensModel("blender-division", "Blender DIVISION", ("division_k1", "division_k2"), DISTORT, division),
    LensModel("blender-nuke", "Blender NUKE", ("nuke_k1", "nuke_k2"), UNDISTORT, nuke),
    LensModel("blender-brown", "Blender BROWN", ("k1", "k2", "p1", "p2", "k3", "k4"), DISTORT, brown),
    LensModel("opencv", "OpenCV (k1 k2 p1 p2 k3)", ("k1", "k2", "p1", "p2", "k3"), DISTORT, opencv5),
    LensModel("colmap-simple-radial", "COLMAP SIMPLE_RADIAL", ("k",), DISTORT, colmap_simple_radial),
    LensModel("colmap-radial", "COLMAP RADIAL", ("k1", "k2"), DISTORT, colmap_radial),
    LensModel("colmap-opencv", "COLMAP OPENCV", ("k1", "k2", "p1", "p2"), DISTORT, colmap_opencv),
    LensModel("colmap-full-opencv", "COLMAP FULL_OPENCV", ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6"),
              DISTORT, colmap_full_opencv),
    LensModel("colmap-opencv-fisheye", "COLMAP OPENCV_FISHEYE", ("k1", "k2", "k3", "k4"), DISTORT,
              colmap_opencv_fisheye),
    LensModel("tde-radial4", "3DE4 Radial - Standard, Degree 4",
              ("Distortion - Degree 2", "U - Degree 2", "V - Degree 2", "Quartic Distortion - Degree 4",
               "U - Degree 4", "V - Degree 4"), UNDISTORT, tde_radial4),
    LensModel("tde-classic", "3DE Classic LD Model", ("Distortion", "Curvature X", "Curvature Y",
                                                       "Quartic Distortion"), UNDISTORT, tde_classic),
    LensModel("tde-fisheye8", "3DE4 Radial - Fisheye, Degree 8",
              ("Distortion - Degree 2", "Quartic Distortion - Degree 4", "Degree 6", "Degree 8"), UNDISTORT,
              tde_fisheye8, tde_fisheye8_start),
)}


def lens_model(name: str) -> LensModel:
    """The LensModel called `name`, or an InputError naming the ones we know."""
    try:
        return MODELS[name]
    except KeyError:
        raise InputError(f"unknown lens model {name!r}; choose one of {', '.join(MODELS)}") from None


def nuke_scale(fx: float, image_size, pixel_aspect: float = 1.0) -> float:
    """libmv NUKE model units per normalised unit: fx / (max(W, int(H / pixel_aspect)) / 2).

    Blender hands libmv the clip height times 1/pixel_aspect, truncated to an integer
    (tracking_cameraIntrinscisOptionsFromTracking), and the NUKE model divides by half the larger side.
    """
    w, h = int(image_size[0]), int(image_size[1])
    half = max(w, int(h * (1.0 / pixel_aspect))) / 2.0
    return float(fx) / half


def tde_scale(focal_cm: float, filmback_cm) -> float:
    """3DE diagonally normalised units per normalised unit: focal / (half the filmback diagonal)."""
    w, h = float(filmback_cm[0]), float(filmback_cm[1])
    return float(focal_cm) / (np.hypot(w, h) / 2.0)


#: Newton on a numerical Jacobian: the step of the central differences, normalised units.
_FD_STEP = 1e-6
INVERT_TOL = 1e-12


def invert(function: Callable[[np.ndarray], np.ndarray], target: np.ndarray, max_iter: int = 50,
           start: np.ndarray | None = None):
    """Solve function(q) = target point by point, by Newton's method with a central-difference Jacobian.

    Args:
        function: (N, 2) -> (N, 2), normalised units.
        target: (..., 2) normalised points.
        max_iter: Newton iterations.
        start: (..., 2) where to start (default: at the target).
    Returns:
        q: (..., 2) the solutions; ok: (...) bool, |function(q) - target| <= INVERT_TOL.
    """
    target = np.asarray(target, dtype=float)
    flat = target.reshape(-1, 2)
    q = flat.copy() if start is None else np.array(start, dtype=float).reshape(-1, 2)
    h = _FD_STEP
    active = np.all(np.isfinite(flat), axis=1)
    for _ in range(max_iter):
        if not active.any():
            break
        idx = np.flatnonzero(active)
        p = q[idx]
        residual = function(p) - flat[idx]
        done = np.hypot(residual[:, 0], residual[:, 1]) <= INVERT_TOL
        active[idx[done]] = False
        idx, p, residual = idx[~done], p[~done], residual[~done]
        if len(idx) == 0:
            break
        dx = (function(p + [h, 0.0]) - function(p - [h, 0.0])) / (2 * h)
        dy = (function(p + [0.0, h]) - function(p - [0.0, h])) / (2 * h)
        det = dx[:, 0] * dy[:, 1] - dy[:, 0] * dx[:, 1]
        bad = ~(np.abs(det) > 1e-300)
        det = np.where(bad, 1.0, det)
        step_x = (dy[:, 1] * residual[:, 0] - dy[:, 0] * residual[:, 1]) / det
        step_y = (-dx[:, 1] * residual[:, 0] + dx[:, 0] * residual[:, 1]) / det
        q[idx, 0] -= step_x
        q[idx, 1] -= step_y
        active[idx[bad | ~np.all(np.isfinite(q[idx]), axis=1)]] = False
    residual = function(q) - flat
    ok = np.hypot(residual[:, 0], residual[:, 1]) <= INVERT_TOL * 10
    ok &= np.all(np.isfinite(q), axis=1)
    return q.reshape(target.shape), ok.reshape(target.shape[:-1])
