"""How much the lens sees: fields of view of the trusted region, of the image circle and of the frame.

A field of view is only as good as the lens where it is measured. So three are reported apart:

- **the trusted region** (core/trust/trusted_region.py): the angle from the axis to the farthest
  trusted pixel to the left plus to the right, along the principal point's row (horizontal), the
  same along its column (vertical), and the largest angle of any trusted pixel from the axis. This is
  the one figure the photos vouch for.
- **the image circle** (core/lens/image_circle.py), when the photos show one: the largest sum of the
  angles at two opposite points of its rim inside the frame, and the largest angle on the rim.
- **the frame**: edge to edge along the principal point's row and column, and corner to corner
  (core/tools/overscan.py: `frame_field_of_view`); unknown where the model has no ray at the edge
  (it folds back before it).

The image circle's and the frame's figures are *extrapolated* where they reach past the trusted
region (by more than EXTRAPOLATED_DEG): the model's formula, not the photos, gives them then.
Angles are through the calibrated model's rays, degrees; None where a figure does not exist.
"""
from __future__ import annotations

import math

import numpy as np

from . import trusted_region
from ..lens import image_circle
from ..lens.distortion import full_vector
from ..lens.undistort import rays_from_pixels
from ..tools.overscan import frame_edge_pixels, frame_field_of_view
from ..types import Calibration

#: A figure reaching past the trusted region by more than this is extrapolated, degrees.
EXTRAPOLATED_DEG = 0.5
#: The trusted region is judged on about this many pixels.
SAMPLE_PIXELS = 1 << 18


def angles_deg(cal: Calibration, pixels: np.ndarray) -> np.ndarray:
    """(N,) each pixel's ray's angle from the optical axis, degrees; NaN where the lens has no ray."""
    pixels = np.asarray(pixels, float).reshape(-1, 2)
    if not len(pixels):
        return np.zeros(0)
    rays, ok = rays_from_pixels(np.asarray(cal.K, float), full_vector(cal.model, cal.distortion), pixels, cal.model)
    theta = np.degrees(np.arccos(np.clip(rays[:, 2], -1.0, 1.0)))
    return np.where(ok & np.isfinite(theta), theta, np.nan)


def _finite(value) -> float | None:
    return float(value) if value is not None and math.isfinite(value) else None


def _span(cal: Calibration, pixels: np.ndarray, along: int, centre: float) -> float | None:
    """The angle from one end of `pixels` (a row or a column) to the other through the axis: the
    farthest pixel on each side of `centre` (coordinate `along`); None unless both sides have one."""
    if not len(pixels):
        return None
    low, high = pixels[pixels[:, along] <= centre], pixels[pixels[:, along] >= centre]
    if not len(low) or not len(high):
        return None
    ends = np.array([low[np.argmin(low[:, along])], high[np.argmax(high[:, along])]])
    return _finite(np.sum(angles_deg(cal, ends)))


def trusted_field_of_view(cal: Calibration) -> dict | None:
    """{"horizontal", "vertical", "max_from_axis"} of the trusted region, degrees (None where the region
    does not reach both sides); None without a quality object or with nothing trusted."""
    w, h = cal.image_size
    stride = max(1, int(math.ceil(math.sqrt(w * h / SAMPLE_PIXELS))))
    mask = trusted_region.pixel_mask(cal, stride=stride)
    if mask is None or not mask.any():
        return None
    xs = np.arange(0, w, stride, dtype=float)
    ys = np.arange(0, h, stride, dtype=float)
    row = int(np.clip(np.rint(cal.cy / stride), 0, len(ys) - 1))
    column = int(np.clip(np.rint(cal.cx / stride), 0, len(xs) - 1))
    along_row = np.column_stack([xs[mask[row]], np.full(mask[row].sum(), cal.cy)])
    along_column = np.column_stack([np.full(mask[:, column].sum(), cal.cx), ys[mask[:, column]]])
    # The farthest trusted pixels from the axis lie on the region's outline: judge those only.
    inner = mask.copy()
    inner[1:-1, 1:-1] = mask[1:-1, 1:-1] & mask[:-2, 1:-1] & mask[2:, 1:-1] & mask[1:-1, :-2] & mask[1:-1, 2:]
    rim_y, rim_x = np.nonzero(mask & ~inner)
    theta = angles_deg(cal, np.column_stack([xs[rim_x], ys[rim_y]]))
    return {"horizontal": _span(cal, along_row, 0, cal.cx), "vertical": _span(cal, along_column, 1, cal.cy),
            "max_from_axis": _finite(np.nanmax(theta)) if np.isfinite(theta).any() else None}


def circle_field_of_view(cal: Calibration, circle: dict) -> dict:
    """{"across", "max_from_axis"} of the image circle's rim inside the frame, degrees (None if unknown)."""
    w, h = cal.image_size
    angle = np.linspace(0, 2 * np.pi, 720, endpoint=False)
    (cx, cy), r = circle["centre_px"], circle["radius_px"]
    rim = np.column_stack([cx + r * np.cos(angle), cy + r * np.sin(angle)])
    framed = (rim[:, 0] >= 0) & (rim[:, 0] <= w - 1) & (rim[:, 1] >= 0) & (rim[:, 1] <= h - 1)
    theta = np.full(len(rim), np.nan)
    theta[framed] = angles_deg(cal, rim[framed])
    opposite = np.roll(theta, -len(rim) // 2)
    across = theta + opposite
    return {"across": _finite(np.nanmax(across)) if np.isfinite(across).any() else None,
            "max_from_axis": _finite(np.nanmax(theta)) if np.isfinite(theta).any() else None}


def fields_of_view(cal: Calibration) -> dict:
    """{"trusted": trusted_field_of_view or None, "image_circle": {...} or None, "frame": {"horizontal",
    "vertical", "diagonal", "max_from_axis", "extrapolated": bool, "folds": bool}} (module docstring)."""
    trusted = trusted_field_of_view(cal)
    reach = (trusted or {}).get("max_from_axis")
    circle = (cal.quality or {}).get("image_circle")

    def beyond(value):
        return value is None or reach is None or value > reach + EXTRAPOLATED_DEG

    out = {"trusted": trusted, "image_circle": None}
    if circle:
        seen = circle_field_of_view(cal, circle)
        out["image_circle"] = {**seen, "extrapolated": beyond(seen["max_from_axis"])}
    frame = frame_field_of_view(cal, per_edge=128)
    edge = frame_edge_pixels(cal.image_size, 128)
    lit = image_circle.inside(circle, edge)
    edge_angles = angles_deg(cal, edge[lit])
    folds = bool(len(edge_angles) and not np.isfinite(edge_angles).all())
    out["frame"] = {name: _finite(frame[name]) for name in ("horizontal", "vertical", "diagonal", "max_from_axis")}
    out["frame"].update(extrapolated=beyond(out["frame"]["max_from_axis"]), folds=folds)
    return out
