"""A calibrated fisheye as Cycles' FISHEYE_LENS_POLYNOMIAL camera, and that camera's own projection.

Cycles' polynomial fisheye (intern/cycles/kernel/camera/projection.h,
fisheye_lens_polynomial_to_direction) maps a point of the sensor, in millimetres from its centre, to a
ray: with r the point's distance from the centre,

    theta = -(k0 + k1 r + k2 r^2 + k3 r^3 + k4 r^4)      (radians from the view axis)

and the ray's azimuth is the point's. Rays with |theta| > fisheye_fov / 2 render black. The sensor is
`sensor_width` wide under a horizontal fit and as tall as the frame's shape (pixel aspect included)
makes it (intern/cycles/blender/camera.cpp, blender_camera_sync), so a pixel is sensor_width / W
millimetres wide and (pixel_aspect_y / pixel_aspect_x) times that tall.

In OpenCV pixels (integer centres, y down) a ray at angle theta and azimuth psi therefore lands at
u = cx_c + r(theta) cos(psi) / m_x, v = cy_c + r(theta) sin(psi) / m_y, with m_x, m_y the millimetres per
pixel and r(theta) the polynomial's inverse. Our fisheye puts it at u = cx + fx theta_d(theta) cos(psi),
v = cy + fy theta_d(theta) sin(psi). They agree when
- m_y / m_x = fx / fy: pixel_aspect_y / pixel_aspect_x = fx / fy, the pinhole cameras' rule;
- r(theta) = m_x fx theta_d(theta): the polynomial is fitted (`fit_polynomial`), since its inverse is
  not the Kannala-Brandt series. The fit has k0 = 0, so the optical axis is exact;
- (cx_c, cy_c) = (cx, cy): Cycles offsets a panoramic camera's sensor by its shift, in units of the
  frame's own width and height (not of the fitted side as for a perspective camera):
  cx = (W - 1)/2 - shift_x W, cy = (H - 1)/2 + shift_y H. This is how `blender_camera_viewplane` treats
  a panorama and what renders show (tests/blender/test_fisheye_render.py, docs/wide-lenses.md).
Skew has no place in the camera and is refused.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..lens import fisheye
from ..lens.distortion import FISHEYE, family, fisheye_k, full_vector
from ..errors import InputError
from ..lens.observed_hull import observed_hull_mask
from ..lens.undistort import rays_from_pixels
from ..validation import check_sensor_mm, pixel_size

#: Rays sampled along the fitted range of angles.
FIT_SAMPLES = 2000
#: The polynomial's degree in r: Cycles has k1..k4 (k0, the constant, is held at 0).
DEGREE = 4
#: Lawson's reweighting rounds, which turn the least-squares fit into (nearly) the minimax one.
LAWSON_ROUNDS = 30


@dataclass
class CyclesFisheyeSettings:
    """What a Blender camera and its scene need to render through the calibrated fisheye in Cycles.

    Attributes:
        polynomial: (k0, k1, k2, k3, k4), `fisheye_polynomial_k0..k4`; theta in radians, r in mm.
        fisheye_fov: radians; Cycles renders black beyond half of it from the axis.
        sensor_width, sensor_height: millimetres; the fit is HORIZONTAL (sensor_width spans W pixels).
        shift_x, shift_y: the principal point, in frame widths and heights (module docstring).
        resolution_x, resolution_y, pixel_aspect_x, pixel_aspect_y: the render settings.
        lens: millimetres, what `lens` is set to: f at the axis (the polynomial decides the rest).
    """

    polynomial: tuple[float, float, float, float, float]
    fisheye_fov: float
    sensor_width: float
    sensor_height: float
    shift_x: float
    shift_y: float
    resolution_x: int
    resolution_y: int
    pixel_aspect_x: float
    pixel_aspect_y: float
    lens: float

    @property
    def mm_per_pixel(self) -> tuple[float, float]:
        """(m_x, m_y): the sensor's millimetres per pixel across and down."""
        m_x = self.sensor_width / self.resolution_x
        return m_x, m_x * self.pixel_aspect_y / self.pixel_aspect_x

    @property
    def centre(self) -> tuple[float, float]:
        """(cx, cy): the pixel of the view axis, OpenCV's convention."""
        w, h = self.resolution_x, self.resolution_y
        return (w - 1) / 2.0 - self.shift_x * w, (h - 1) / 2.0 + self.shift_y * h

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass
class PolynomialFit:
    """The Cycles camera for a calibration, and how far its pixels are from the calibration's.

    Attributes:
        settings: the camera.
        theta_max: the largest ray angle fitted, radians (the trusted region's farthest pixel).
        trusted_rms_px, trusted_max_px: the error over the trusted region's pixels; None without one.
        frame_max_px: the worst error over the frame's pixels whose ray the calibration holds.
        frame_theta_deg: the largest ray angle in the frame, degrees (its field of view is twice it).
    """

    settings: CyclesFisheyeSettings
    theta_max: float
    trusted_rms_px: float | None
    trusted_max_px: float | None
    frame_max_px: float
    frame_theta_deg: float


def theta_of_radius(polynomial, r_mm: np.ndarray) -> np.ndarray:
    """Cycles' ray angle of a sensor radius: -(k0 + k1 r + k2 r^2 + k3 r^3 + k4 r^4), radians."""
    k0, k1, k2, k3, k4 = polynomial
    return -(k0 + r_mm * (k1 + r_mm * (k2 + r_mm * (k3 + r_mm * k4))))


def radius_of_theta(polynomial, theta: np.ndarray, r_guess: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The sensor radius (mm) whose ray is at `theta`, by Newton from `r_guess`; (r, converged)."""
    k0, k1, k2, k3, k4 = polynomial
    r = np.array(r_guess, dtype=float)
    for _ in range(50):
        f = theta_of_radius(polynomial, r) - theta
        slope = -(k1 + r * (2 * k2 + r * (3 * k3 + r * 4 * k4)))
        with np.errstate(divide="ignore", invalid="ignore"):
            step = f / slope
        r = r - np.where(np.isfinite(step), step, 0.0)
        if np.all(np.abs(step[np.isfinite(step)]) < 1e-13):
            break
    return r, np.abs(theta_of_radius(polynomial, r) - theta) < 1e-10


def pixels_of_rays(settings: CyclesFisheyeSettings, rays: np.ndarray) -> np.ndarray:
    """(..., 2) OpenCV pixels at which Cycles' polynomial camera sees (..., 3) camera-frame rays (x right,
    y down, z forward); NaN for a ray it renders black or cannot place."""
    rays = np.asarray(rays, dtype=float)
    rho = np.hypot(rays[..., 0], rays[..., 1])
    theta = np.arctan2(rho, rays[..., 2])
    m_x, m_y = settings.mm_per_pixel
    k1 = settings.polynomial[1]
    r, ok = radius_of_theta(settings.polynomial, theta, -theta / k1 if k1 else theta)
    ok &= (theta <= settings.fisheye_fov / 2) & (r >= 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        c = np.where(rho > 0, r / np.where(rho > 0, rho, 1.0), 0.0)
    cx, cy = settings.centre
    uv = np.stack([cx + rays[..., 0] * c / m_x, cy + rays[..., 1] * c / m_y], axis=-1)
    return np.where(ok[..., None], uv, np.nan)


def rays_of_pixels(settings: CyclesFisheyeSettings, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(..., 3) unit rays Cycles' polynomial camera renders at (..., 2) OpenCV pixels, and whether it
    renders them at all (|theta| <= fisheye_fov / 2): fisheye_lens_polynomial_to_direction."""
    uv = np.asarray(uv, dtype=float)
    m_x, m_y = settings.mm_per_pixel
    cx, cy = settings.centre
    a, b = (uv[..., 0] - cx) * m_x, (uv[..., 1] - cy) * m_y
    r = np.hypot(a, b)
    theta = theta_of_radius(settings.polynomial, r)
    with np.errstate(divide="ignore", invalid="ignore"):
        c = np.where(r > 0, np.sin(theta) / np.where(r > 0, r, 1.0), 0.0)
    rays = np.stack([a * c, b * c, np.cos(theta)], axis=-1)
    return rays, np.abs(theta) <= settings.fisheye_fov / 2


def equidistant_intrinsics(width: int, height: int, fisheye_fov: float, shift_x: float = 0.0,
                           shift_y: float = 0.0) -> np.ndarray:
    """(3, 3) K of Cycles' FISHEYE_EQUIDISTANT camera as our fisheye model with k = 0.

    Cycles (fisheye_to_direction) spreads fisheye_fov over the frame's width and, separately, over its
    height: theta = (fisheye_fov / 2) |(2 (u_s - 1/2), 2 (v_s - 1/2))|, with u_s, v_s the frame
    coordinates 0..1 offset by the shift. So fx = W / fisheye_fov and fy = H / fisheye_fov pixels per
    radian (an elliptical image unless W = H), centred like the polynomial camera (module docstring).
    """
    w, h = pixel_size((width, height))
    return np.array([[w / fisheye_fov, 0.0, (w - 1) / 2.0 - shift_x * w],
                     [0.0, h / fisheye_fov, (h - 1) / 2.0 + shift_y * h], [0.0, 0.0, 1.0]])


def _check(cal) -> None:
    if family(cal.model) != FISHEYE:
        raise InputError(
            f"Cycles' fisheye camera is made from a fisheye calibration; this one is {cal.model!r} "
            "(calibrate with --model fisheye)")
    if abs(cal.skew) > 1e-9 * cal.fx:
        raise InputError("the calibration has skew, which Cycles' fisheye camera cannot show; calibrate with "
                         "the skew fixed at 0")


def _plate_grid(size, step: int):
    w, h = size
    u, v = np.meshgrid(np.arange(0, w, step, dtype=float), np.arange(0, h, step, dtype=float))
    edge_u = np.concatenate([np.arange(w), np.arange(w), np.zeros(h), np.full(h, w - 1.0)])
    edge_v = np.concatenate([np.zeros(w), np.full(w, h - 1.0), np.arange(h), np.arange(h)])
    return np.column_stack([np.concatenate([u.ravel(), edge_u]), np.concatenate([v.ravel(), edge_v])])


FIT_OVER = ("trusted", "frame")


def fit_polynomial(cal, region: np.ndarray | None = None, sensor_mm: float = 36.0,
                   samples: int = 40_000, fit_over: str = "trusted") -> PolynomialFit:
    """Fit Cycles' fisheye polynomial to a fisheye calibration over the trusted region.

    The polynomial is fitted to the ray angle as a function of sensor radius, over the angles from the
    axis to the trusted region's farthest pixel, by linear least squares weighted so that each sample's
    angle error counts as the pixel error it makes (angle error times d(pixels)/d(theta) =
    fx theta_d'(theta)); Lawson's reweighting then lowers the worst of those errors (on a calibrated
    120 degree lens, from 0.115 to 0.042 px), since the worst pixel is what a render shows. The errors are then measured by placing every sampled plate pixel's ray through the
    fitted polynomial, exactly as Cycles inverts it, against that pixel.

    Args:
        cal: a fisheye Calibration, skew 0.
        region: (H, W) bool mask of the trusted pixels; None for the convex hull of the observed
            corners (core/lens/observed_hull.py), or the whole frame for a calibration without views.
        sensor_mm: the sensor width, millimetres (the polynomial's units follow it; the pixels do not).
        samples: about how many plate pixels to measure on.
        fit_over: "trusted" (out to the trusted region's farthest pixel; the frame beyond is the lens's
            extrapolation) or "frame" (out to the frame's farthest pixel: worse where the board was seen,
            better at the frame's edge).
    Returns:
        The PolynomialFit.
    Raises:
        InputError: not a fisheye calibration, skew, a region of the wrong shape, or an unknown fit_over.
    """
    _check(cal)
    if fit_over not in FIT_OVER:
        raise InputError(f"fit the fisheye polynomial over 'trusted' or 'frame', not {fit_over!r}")
    w, h = pixel_size(cal.image_size)
    check_sensor_mm(sensor_mm)
    K = np.asarray(cal.K, dtype=float)
    full = full_vector(cal.model, cal.distortion)
    k = fisheye_k(full)
    step = max(1, int(round(math.sqrt(w * h / samples))))
    pixels = _plate_grid((w, h), step)
    rays, ok = rays_from_pixels(K, full, pixels, cal.model)
    pixels, rays = pixels[ok], rays[ok]
    theta = np.arccos(np.clip(rays[:, 2], -1.0, 1.0))
    trusted = _trusted(cal, region, pixels, (w, h))
    use_trusted = fit_over == "trusted" and trusted is not None and trusted.any()
    theta_max = float(theta[trusted].max()) if use_trusted else float(theta.max())

    pixel_aspect_x, pixel_aspect_y = (1.0, cal.fx / cal.fy) if cal.fx >= cal.fy else (cal.fy / cal.fx, 1.0)
    m_x = sensor_mm / w
    polynomial = _fit(k, cal.fx, m_x, theta_max)
    settings = CyclesFisheyeSettings(
        polynomial=polynomial,
        fisheye_fov=float(min(2 * math.pi, 2 * fisheye.max_theta(k) + 1e-3)),
        sensor_width=float(sensor_mm),
        sensor_height=float(sensor_mm * h * pixel_aspect_y / (w * pixel_aspect_x)),
        shift_x=float(((w - 1) / 2.0 - cal.cx) / w),
        shift_y=float((cal.cy - (h - 1) / 2.0) / h),
        resolution_x=w,
        resolution_y=h,
        pixel_aspect_x=float(pixel_aspect_x),
        pixel_aspect_y=float(pixel_aspect_y),
        lens=float(cal.fx * m_x),
    )
    error = np.hypot(*(pixels_of_rays(settings, rays) - pixels).T)
    error[~np.isfinite(error)] = np.inf
    t_rms = t_max = None
    if trusted is not None and trusted.any():
        t_rms = float(np.sqrt(np.mean(error[trusted] ** 2)))
        t_max = float(error[trusted].max())
    return PolynomialFit(settings, theta_max, t_rms, t_max, float(error.max()), float(np.degrees(theta.max())))


def _trusted(cal, region, pixels, size):
    w, h = size
    if region is None:
        if not cal.views:
            return None
        region = observed_hull_mask(cal)
    mask = np.asarray(region, dtype=bool)
    if mask.shape != (h, w):
        raise InputError(f"the trusted region must be an (H, W) = ({h}, {w}) mask, not shape {mask.shape}")
    index = np.clip(np.rint(pixels).astype(int), 0, [w - 1, h - 1])
    return mask[index[:, 1], index[:, 0]]


def _fit(k: np.ndarray, fx: float, m_x: float, theta_max: float) -> tuple[float, ...]:
    """(k0 = 0, k1..k4) with theta ~ -(k1 r + ... + k4 r^4), r = m_x fx theta_d(theta) (module docstring),
    the worst pixel error made small by Lawson's algorithm (least squares reweighted by each sample's
    error, which converges to the minimax fit)."""
    theta = np.linspace(0.0, theta_max, FIT_SAMPLES)
    r = m_x * fx * fisheye.theta_d(theta, k)
    to_pixels = fx * fisheye.theta_d_slope(theta, k)  # pixels per radian of angle error
    scale = max(float(r.max()), 1e-9)  # fit in r / scale, so the columns are of one size
    design = np.stack([(r / scale) ** p for p in range(1, DEGREE + 1)], axis=-1)
    lawson = np.ones_like(theta)
    best, best_error = None, np.inf
    for _ in range(LAWSON_ROUNDS):
        weight = to_pixels * np.sqrt(lawson)
        coefficients = np.linalg.lstsq(design * weight[:, None], -theta * weight, rcond=None)[0]
        error = np.abs(design @ coefficients + theta) * to_pixels
        if error.max() < best_error:
            best, best_error = coefficients, float(error.max())
        if not best_error > 0:
            break
        lawson *= error / np.sum(lawson * error) * len(error)
    return (0.0,) + tuple(float(c / scale**p) for p, c in enumerate(best, start=1))
