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
from ..tools.overscan import frame_figures, frame_pixels, ray_angles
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


def _ends(pixels: np.ndarray, along: int, centre: float) -> np.ndarray | None:
    """(2, 2) the ends of `pixels` (a row or a column) on either side of `centre` (coordinate `along`):
    the farthest pixel on each side; None unless both sides have one."""
    if not len(pixels):
        return None
    low, high = pixels[pixels[:, along] <= centre], pixels[pixels[:, along] >= centre]
    if not len(low) or not len(high):
        return None
    return np.array([low[np.argmin(low[:, along])], high[np.argmax(high[:, along])]])


def _trusted_pixels(cal: Calibration) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None] | None:
    """(the trusted region's outline pixels, the ends of its principal row, of its principal column),
    or None without a quality object or with nothing trusted."""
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
    return np.column_stack([xs[rim_x], ys[rim_y]]), _ends(along_row, 0, cal.cx), _ends(along_column, 1, cal.cy)


def _trusted_figures(pixels, theta: np.ndarray) -> dict | None:
    """trusted_field_of_view from `_trusted_pixels` and the angles of those pixels, in that order."""
    if pixels is None:
        return None
    rim, row, column = pixels
    rim_theta, rest = theta[:len(rim)], theta[len(rim):]
    spans = []
    for ends in (row, column):
        if ends is None:
            spans.append(None)
        else:
            spans.append(_finite(np.sum(rest[:2])))
            rest = rest[2:]
    return {"horizontal": spans[0], "vertical": spans[1],
            "max_from_axis": _finite(np.nanmax(rim_theta)) if np.isfinite(rim_theta).any() else None}


def _listed(pixels) -> list[np.ndarray]:
    return [] if pixels is None else [p for p in pixels if p is not None]


def trusted_field_of_view(cal: Calibration) -> dict | None:
    """{"horizontal", "vertical", "max_from_axis"} of the trusted region, degrees (None where the region
    does not reach both sides); None without a quality object or with nothing trusted."""
    pixels = _trusted_pixels(cal)
    return _trusted_figures(pixels, angles_deg(cal, np.concatenate(_listed(pixels) or [np.zeros((0, 2))])))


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
    inside = _trusted_pixels(cal)
    own = _listed(inside)
    frame_px = frame_pixels(cal, per_edge=128)
    angles = ray_angles(cal, own + frame_px)  # one call through the lens, where it inverts pixel by pixel
    theta = np.concatenate([t for t, _ in angles[:len(own)]] or [np.zeros(0)])
    ok = np.concatenate([k for _, k in angles[:len(own)]] or [np.zeros(0, bool)])
    trusted = _trusted_figures(inside, np.where(ok & np.isfinite(theta), theta, np.nan))
    frame_angles = angles[len(own):]
    reach = (trusted or {}).get("max_from_axis")
    circle = (cal.quality or {}).get("image_circle")

    def beyond(value):
        return value is None or reach is None or value > reach + EXTRAPOLATED_DEG

    out = {"trusted": trusted, "image_circle": None}
    if circle:
        seen = circle_field_of_view(cal, circle)
        out["image_circle"] = {**seen, "extrapolated": beyond(seen["max_from_axis"])}
    frame = frame_figures(frame_angles)
    edge_theta, edge_ok = frame_angles[2]
    lit = image_circle.inside(circle, frame_px[2])
    edge_angles = np.where(edge_ok & np.isfinite(edge_theta), edge_theta, np.nan)[lit]
    folds = bool(len(edge_angles) and not np.isfinite(edge_angles).all())
    out["frame"] = {name: _finite(frame[name]) for name in ("horizontal", "vertical", "diagonal", "max_from_axis")}
    out["frame"].update(extrapolated=beyond(out["frame"]["max_from_axis"]), folds=folds)
    return out
