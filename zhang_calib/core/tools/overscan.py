"""Overscan: how much wider CG must be rendered so that redistorting it fills the plate.

Undistorting a plate with barrel distortion pushes its edges outwards, so the ideal (pinhole) image that
covers the whole plate is larger than the plate. The overscan factor s is the smallest scale of the plate
frame, about the frame centre, that contains the undistorted frame edges.

The overscanned render camera keeps fx, fy and the optical axis, and grows the frame symmetrically:
W_o = W + 2 a, H_o = H + 2 b (a, b whole pixels), so cx_o = cx + a and cy_o = cy + b. In Blender terms
(docs/stmaps.md) this is: resolution and sensor size scaled by
s = W_o / W (horizontal sensor fit; H_o / H for a vertical fit), lens kept, shift divided by s.

A fisheye can see 90 degrees from its axis and more, which no pinhole image holds: the ideal image of
such a plate is infinitely large. For those, `fov_camera` makes the overscanned camera for a chosen
field of view instead: it holds every plate pixel whose ray is within half that angle of the axis, and
the plate pixels beyond it are left out of the maps (core/tools/stmap.py). `frame_field_of_view` says how
much the lens sees.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..lens.distortion import FISHEYE, family, full_vector
from ..errors import CalibrationError, InputError
from ..lens.projection import pixels_from_normalised
from ..types import Calibration
from ..lens.undistort import distort_pixels, fold_radius_squared, pixels_from_rays, rays_from_pixels, undistort_pixels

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
        fov_deg: the field of view the camera was made to hold (`fov_camera`), degrees; None when it
            holds the whole plate.
    """

    factor: float
    size: tuple[int, int]
    K: np.ndarray
    plate_size: tuple[int, int]
    fov_deg: float | None = None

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


def ray_angles(cal: Calibration, groups: list[np.ndarray]) -> list[tuple[np.ndarray, np.ndarray]]:
    """For each (N, 2) group of pixels, (theta (N,), ok (N,)): its rays' angles from the axis, degrees,
    and whether the lens has a ray there (rays_from_pixels).

    A polynomial, division or anamorphic lens inverts every pixel on its own (a Newton solve each, or a
    formula), so the groups go through it in one call, the same angles as one call each; a fisheye's
    inverse iterates its whole call together, so each group keeps its own."""
    K, full = np.asarray(cal.K, float), full_vector(cal.model, cal.distortion)
    together = family(cal.model) != FISHEYE and len(groups) > 1
    calls = [np.concatenate(groups)] if together else groups
    out = []
    for pixels in calls:
        rays, ok = rays_from_pixels(K, full, np.asarray(pixels, float).reshape(-1, 2), cal.model)
        out.append((np.degrees(np.arccos(np.clip(rays[:, 2], -1.0, 1.0))), ok))
    if not together:
        return out
    theta, ok = out[0]
    bounds = np.cumsum([0] + [len(g) for g in groups])
    return [(theta[i:j], ok[i:j]) for i, j in zip(bounds[:-1], bounds[1:])]


def frame_pixels(cal: Calibration, per_edge: int = 512) -> list[np.ndarray]:
    """The pixels `frame_field_of_view` measures, in three groups: the left, right, top and bottom edge
    through the principal point; the top-left and bottom-right corners; `frame_edge_pixels`."""
    w, h = (int(x) for x in cal.image_size)
    cx, cy = float(cal.K[0][2]), float(cal.K[1][2])
    return [np.array([[0, cy], [w - 1, cy], [cx, 0], [cx, h - 1]], float), np.array([[0, 0], [w - 1, h - 1]], float),
            frame_edge_pixels((w, h), per_edge)]


def frame_figures(angles: list[tuple[np.ndarray, np.ndarray]]) -> dict[str, float]:
    """`frame_field_of_view` from `ray_angles` of `frame_pixels`."""
    (axis, axis_ok), (corners, corners_ok), (edge, edge_ok) = angles
    left, right, top, bottom = np.where(axis_ok, axis, np.nan)
    corners, edge = np.where(corners_ok, corners, np.nan), np.where(edge_ok, edge, np.nan)
    return {"horizontal": float(left + right), "vertical": float(top + bottom),
            "diagonal": float(corners.sum()), "max_from_axis": float(np.nanmax(edge)) if np.isfinite(edge).any()
            else float("nan")}


def frame_field_of_view(cal: Calibration, per_edge: int = 512) -> dict[str, float]:
    """What the lens sees across the plate, degrees (through its model's rays).

    Returns:
        {"horizontal": angle from the axis to the left plus to the right edge, along the principal
        point's row; "vertical": the same along its column; "diagonal": to the top-left plus the
        bottom-right corner; "max_from_axis": the largest angle from the axis of any edge pixel}.
        An edge pixel without a ray (past the model's valid region) makes its figure NaN.
    """
    return frame_figures(ray_angles(cal, frame_pixels(cal, per_edge)))


def _circle_of_rays(cal: Calibration, theta: float, count: int) -> np.ndarray:
    """(count, 2) ideal (pinhole) pixels of the rays at angle `theta` (radians, < 90 degrees) from the
    axis that land inside the plate."""
    K = np.asarray(cal.K, float)
    full = full_vector(cal.model, cal.distortion)
    azimuth = np.linspace(0, 2 * np.pi, count, endpoint=False)
    rays = np.column_stack([np.sin(theta) * np.cos(azimuth), np.sin(theta) * np.sin(azimuth),
                            np.full(count, np.cos(theta))])
    plate, ok = pixels_from_rays(K, full, rays, cal.model)
    w, h = cal.image_size
    ok &= (plate[:, 0] >= 0) & (plate[:, 0] <= w - 1) & (plate[:, 1] >= 0) & (plate[:, 1] <= h - 1)
    return pixels_from_normalised(K, rays[ok, :2] / rays[ok, 2:])


def undistorted_frame_bounds(cal: Calibration, per_edge: int = 512,
                             max_theta: float | None = None) -> tuple[float, float, float, float]:
    """The bounding box of the undistorted plate's outermost pixel centres, in ideal pixels.

    The plate's edges are undistorted point by point. Where the model folds inside the frame, the
    edge samples past the fold have no preimage; the fold circle's own image bounds the region then.

    Args:
        cal: the calibration; per_edge: samples along each edge.
        max_theta: radians below 90 degrees: bound only the plate pixels whose ray is within this
            angle of the axis (the circle of rays at max_theta bounds the rest), for `fov_camera`.
    Returns:
        (u_min, u_max, v_min, v_max), pixels of the plate-sized ideal image.
    Raises:
        CalibrationError: no point of the frame edge can be undistorted, or (a fisheye, no max_theta)
            the frame reaches 90 degrees from the axis, where no pinhole image reaches.
    """
    full = full_vector(cal.model, cal.distortion)
    K = np.asarray(cal.K, float)
    edge = frame_edge_pixels(cal.image_size, per_edge)
    ideal, ok = undistort_pixels(K, full, edge, model=cal.model)
    if max_theta is not None:
        rays, _ = rays_from_pixels(K, full, edge, cal.model)
        ok &= rays[:, 2] > math.cos(max_theta)
        points = [ideal[ok], _circle_of_rays(cal, max_theta, 4 * per_edge)]
    elif family(cal.model) == FISHEYE and not ok.all():
        seen = frame_field_of_view(cal, per_edge)
        reach = (f"this fisheye sees {seen['max_from_axis']:.0f} degrees from its axis at the frame's edge"
                 if math.isfinite(seen["max_from_axis"]) else "this fisheye's frame edge lies past what its model holds")
        across = (f" ({seen['diagonal']:.0f} degrees across the diagonal)" if math.isfinite(seen["diagonal"]) else "")
        raise CalibrationError(
            f"{reach}{across}; no rectilinear (pinhole) image holds 90 degrees or more: undistort to a chosen field "
            "of view (--fov, e.g. 120, with stmap or a Nuke export), or render CG through Cycles' fisheye camera")
    else:
        points = [ideal[ok]]
    fold_r2 = fold_radius_squared(full, cal.model)
    if max_theta is None and not ok.all() and math.isfinite(fold_r2):
        angle = np.linspace(0, 2 * np.pi, 4 * per_edge, endpoint=False)
        r = math.sqrt(fold_r2) * (1 - 1e-9)
        circle = np.column_stack([r * np.cos(angle), r * np.sin(angle)])
        circle_px = pixels_from_normalised(K, circle)
        distorted, valid = distort_pixels(K, full, circle_px, model=cal.model)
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


def fold_inside_frame(cal: Calibration, per_edge: int = 512) -> str | None:
    """Where a polynomial or division lens folds back inside the frame, as a phrase for messages ("42
    px from the principal point, before the frame's edge"); None when the whole frame edge has an
    undistorted place (a fisheye's own limits are judged by `undistorted_frame_bounds`)."""
    if family(cal.model) == FISHEYE:
        return None
    full = full_vector(cal.model, cal.distortion)
    K = np.asarray(cal.K, float)
    _, ok = undistort_pixels(K, full, frame_edge_pixels(cal.image_size, per_edge), model=cal.model)
    fold_r2 = fold_radius_squared(full, cal.model)
    if ok.all() or not math.isfinite(fold_r2):
        return None
    # The fold's ideal radius through the lens: how far from the principal point the plate is folded.
    edge = pixels_from_normalised(K, np.array([[math.sqrt(fold_r2) * (1 - 1e-9), 0.0]]))
    folded, _ = distort_pixels(K, full, edge, model=cal.model)
    radius = float(np.hypot(*(folded[0] - K[:2, 2])))
    share = 100.0 * (1.0 - ok.mean())
    return f"{radius:.0f} px from the principal point, so {share:.0f}% of the frame's edge has no undistorted place"


def required_overscan(cal: Calibration, per_edge: int = 512, max_theta: float | None = None) -> float:
    """The overscan factor s >= 1 the calibration needs.

    A render s times the plate's size, centred on the plate's centre ((W-1)/2, (H-1)/2), has pixel
    centres out to (s W - 1)/2 from it; s is the smallest factor for which they reach the undistorted
    plate edges (`undistorted_frame_bounds`, with its max_theta) on both axes. No distortion gives
    exactly 1.
    """
    u_min, u_max, v_min, v_max = undistorted_frame_bounds(cal, per_edge, max_theta)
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
                hint = ("a rectilinear image of a fisheye this wide is mostly its edges: undistort to a chosen "
                        "field of view (--fov, e.g. 120, with stmap or a Nuke export), or render CG through Cycles' fisheye camera"
                        if family(cal.model) == FISHEYE else
                        "the lens model is extreme near the frame edges; give --overscan explicitly if you "
                        "really want a render that large")
                raise InputError(
                    f"this distortion needs an overscan of {factor:.2f}, more than {MAX_AUTO_OVERSCAN:g}: {hint}")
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


#: A rectilinear image cannot hold 180 degrees; past about 150 it is mostly stretched edges.
MAX_FOV_DEG = 179.0


def fov_camera(cal: Calibration, fov_deg: float) -> OverscanCamera:
    """The overscanned pinhole camera that holds the plate out to `fov_deg` of field of view.

    Every plate pixel whose ray is within fov_deg / 2 of the optical axis lands inside its frame (and
    some beyond, in the frame's corners); the others are left out of the maps built with it. fx, fy and
    the principal point are the plate's, as for every overscan camera, so Blender's overscan recipe
    applies unchanged.

    Args:
        cal: the plate's calibration (any model; a fisheye is what needs it).
        fov_deg: degrees, above 0 and below 180.
    Raises:
        InputError: a field of view of 180 degrees or more, or not a number.
    """
    try:
        fov = float(fov_deg)
    except (TypeError, ValueError):
        raise InputError(f"the field of view must be a number of degrees, not {fov_deg!r}") from None
    if not 0.0 < fov <= MAX_FOV_DEG:
        raise InputError(
            f"a rectilinear image holds less than 180 degrees of field of view; choose --fov between 1 and "
            f"{MAX_FOV_DEG:g} (120 to 150 is practical), not {fov:g}")
    factor = required_overscan(cal, max_theta=math.radians(fov / 2))
    return replace(overscan_camera(cal, factor), fov_deg=fov)
