"""Overscan: how much wider CG must be rendered so that redistorting it fills the plate.

Undistorting a plate with barrel distortion pushes its edges outwards, so the ideal (pinhole) image that
covers the whole plate is larger than the plate. The overscan factor s is the smallest scale of the plate
frame, about the frame centre, that contains the undistorted frame edges.

The overscanned render camera keeps fx, fy and the optical axis, and grows the frame symmetrically:
W_o = W + 2 a, H_o = H + 2 b (a, b whole pixels), so cx_o = cx + a and cy_o = cy + b. In Blender terms
(docs/stmaps.md) this is: resolution and sensor size scaled by
s = W_o / W (horizontal sensor fit; H_o / H for a vertical fit), lens kept, shift divided by s.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .distortion import full_vector
from .errors import CalibrationError, InputError
from .projection import pixels_from_normalised
from .types import Calibration
from .undistort import distort_pixels, fold_radius_squared, undistort_pixels

#: An automatic overscan beyond this means the model is not a usable lens near the frame edges.
MAX_AUTO_OVERSCAN = 3.0


@dataclass(frozen=True)
class OverscanCamera:
    """The ideal pinhole camera an overscanned CG render is made with.

    Attributes:
        factor: the overscan asked for (1.0 = none), before rounding to whole pixels.
        size: (W_o, H_o) render resolution in pixels; W_o - W and H_o - H are even.
        K: (3, 3) camera matrix of the render: fx, fy and skew of the plate, cx + (W_o - W)/2,
            cy + (H_o - H)/2, pixels.
        plate_size: (W, H) of the plate.
    """

    factor: float
    size: tuple[int, int]
    K: np.ndarray
    plate_size: tuple[int, int]

    @property
    def scale_x(self) -> float:
        """W_o / W: the sensor-width scale under a horizontal sensor fit."""
        return self.size[0] / self.plate_size[0]

    @property
    def scale_y(self) -> float:
        """H_o / H: the sensor scale under a vertical sensor fit."""
        return self.size[1] / self.plate_size[1]

    @property
    def offset(self) -> tuple[int, int]:
        """(a, b): where the plate's pixel (0, 0) sits in the render, pixels."""
        return ((self.size[0] - self.plate_size[0]) // 2, (self.size[1] - self.plate_size[1]) // 2)


def frame_edge_pixels(size: tuple[int, int], per_edge: int = 512) -> np.ndarray:
    """(4 per_edge, 2) points along the centres of the frame's outermost pixels (0 .. W-1, 0 .. H-1).

    The outermost pixel centres, not the frame's outer extent (-0.5 .. W-0.5): a bilinear sampler
    needs its sample between pixel centres of the render, so that is what the overscan must cover.
    """
    w, h = size
    t = np.linspace(0.0, 1.0, per_edge, endpoint=False)
    x0, x1, y0, y1 = 0.0, w - 1.0, 0.0, h - 1.0
    return np.concatenate(
        [
            np.column_stack([x0 + t * (x1 - x0), np.full_like(t, y0)]),
            np.column_stack([np.full_like(t, x1), y0 + t * (y1 - y0)]),
            np.column_stack([x1 - t * (x1 - x0), np.full_like(t, y1)]),
            np.column_stack([np.full_like(t, x0), y1 - t * (y1 - y0)]),
        ]
    )


def undistorted_frame_bounds(cal: Calibration, per_edge: int = 512) -> tuple[float, float, float, float]:
    """The bounding box of the undistorted plate's outermost pixel centres, in ideal pixels.

    The plate's edges are undistorted point by point. Where the model folds inside the frame, the
    edge samples past the fold have no preimage; the fold circle's own image bounds the region then.

    Returns:
        (u_min, u_max, v_min, v_max), pixels of the plate-sized ideal image.
    Raises:
        CalibrationError: no point of the frame edge can be undistorted.
    """
    full = full_vector(cal.model, cal.distortion)
    K = np.asarray(cal.K, float)
    edge = frame_edge_pixels(cal.image_size, per_edge)
    ideal, ok = undistort_pixels(K, full, edge)
    points = [ideal[ok]]
    fold_r2 = fold_radius_squared(full)
    if not ok.all() and math.isfinite(fold_r2):
        angle = np.linspace(0, 2 * np.pi, 4 * per_edge, endpoint=False)
        r = math.sqrt(fold_r2) * (1 - 1e-9)
        circle = np.column_stack([r * np.cos(angle), r * np.sin(angle)])
        circle_px = pixels_from_normalised(K, circle)
        distorted, valid = distort_pixels(K, full, circle_px)
        w, h = cal.image_size
        inside = valid & (distorted[:, 0] >= 0) & (distorted[:, 0] <= w - 1)
        inside &= (distorted[:, 1] >= 0) & (distorted[:, 1] <= h - 1)
        points.append(circle_px[inside])
    points = np.concatenate(points)
    if len(points) == 0:
        raise CalibrationError(
            "the distortion model folds back before the frame edge everywhere, so the plate cannot be "
            "undistorted; check the coefficients (k1, k2, k3)"
        )
    return (
        float(points[:, 0].min()),
        float(points[:, 0].max()),
        float(points[:, 1].min()),
        float(points[:, 1].max()),
    )


def required_overscan(cal: Calibration, per_edge: int = 512) -> float:
    """The overscan factor s >= 1 the calibration needs.

    A render s times the plate's size, centred on the plate's centre ((W-1)/2, (H-1)/2), has pixel
    centres out to (s W - 1)/2 from it; s is the smallest factor for which they reach the undistorted
    plate edges (`undistorted_frame_bounds`) on both axes. No distortion gives exactly 1.
    """
    u_min, u_max, v_min, v_max = undistorted_frame_bounds(cal, per_edge)
    w, h = cal.image_size
    cu, cv = (w - 1) / 2, (h - 1) / 2
    s_x = (2 * max(cu - u_min, u_max - cu) + 1) / w
    s_y = (2 * max(cv - v_min, v_max - cv) + 1) / h
    return float(max(s_x, s_y, 1.0))


def overscan_camera(cal: Calibration, factor: float | str = "auto") -> OverscanCamera:
    """The overscanned render camera for `cal`.

    Args:
        cal: the plate's calibration.
        factor: "auto" (the `required_overscan`) or a number >= 1.
    Returns:
        The OverscanCamera; its size is rounded up so each side grows by whole, even pixel counts.
    Raises:
        InputError: factor below 1, not a number, or an automatic factor beyond MAX_AUTO_OVERSCAN.
    """
    if isinstance(factor, str):
        if factor != "auto":
            try:
                factor = float(factor)
            except ValueError:
                raise InputError(f"overscan must be 'auto' or a number such as 1.1, not {factor!r}") from None
        else:
            factor = required_overscan(cal)
            if factor > MAX_AUTO_OVERSCAN:
                raise InputError(
                    f"this distortion needs an overscan of {factor:.2f}, more than {MAX_AUTO_OVERSCAN:g}: "
                    "the lens model is extreme near the frame edges; give --overscan explicitly if you "
                    "really want a render that large"
                )
    factor = float(factor)
    if not math.isfinite(factor) or factor < 1.0:
        raise InputError(f"overscan must be at least 1 (1 = none), not {factor:g}")
    w, h = (int(x) for x in cal.image_size)
    # Grow each side by an even count (tiny tolerance so 1.0 stays exactly the plate size).
    grow_x = 2 * math.ceil((factor * w - w) / 2 - 1e-9)
    grow_y = 2 * math.ceil((factor * h - h) / 2 - 1e-9)
    K = np.array(cal.K, dtype=float)
    K[0, 2] += grow_x / 2
    K[1, 2] += grow_y / 2
    return OverscanCamera(factor=factor, size=(w + grow_x, h + grow_y), K=K, plate_size=(w, h))
