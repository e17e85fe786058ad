"""Show Detection's picture: the photo with what detection found and what the calibration makes of it,
readable at a glance. numpy and OpenCV only (no bpy), so it is tested anywhere.

- detected corners: green crosses; reprojected corners (through the calibrated lens): red circles;
- each residual (detected minus reprojected) as a yellow arrow from the reprojected corner, magnified
  by a round factor (1, 2 or 5 times a power of ten) that makes a typical residual about 2 % of the
  picture's diagonal; the factor is written on the picture;
- points the calibration dropped as outliers: magenta;
- where the lens is not trusted (core/trust/quality.py's mask): shaded red, with its border drawn;
- a legend with the photo's name, its RMS and the arrow scale.
"""
from __future__ import annotations

import math

import numpy as np

GREEN = (60, 230, 60)     # BGR, as OpenCV draws
RED = (60, 60, 255)
YELLOW = (0, 230, 255)
MAGENTA = (255, 60, 255)
UNTRUSTED = (40, 40, 200)
#: A typical residual (the 90th percentile) drawn this share of the picture's diagonal long.
ARROW_SHARE = 0.02


def arrow_scale(residuals_px: np.ndarray, size) -> float:
    """The magnification for the residual arrows: 1, 2 or 5 times a power of ten, at least 1."""
    lengths = np.hypot(*np.asarray(residuals_px, float).reshape(-1, 2).T)
    lengths = lengths[np.isfinite(lengths)]
    if not len(lengths) or np.percentile(lengths, 90) <= 0:
        return 1.0
    wanted = ARROW_SHARE * math.hypot(*size) / float(np.percentile(lengths, 90))
    if wanted <= 1:
        return 1.0
    power = 10 ** math.floor(math.log10(wanted))
    return float(max(m * power for m in (1, 2, 5) if m * power <= wanted))


def as_bgr8(picture: np.ndarray) -> np.ndarray:
    """A decoded photo (grey, BGR or BGRA; 8 or 16 bits or float) as (H, W, 3) uint8 BGR."""
    image = np.asarray(picture)
    if image.dtype == np.uint16:
        image = (image >> 8).astype(np.uint8)
    elif image.dtype != np.uint8:
        image = np.clip(np.nan_to_num(image.astype(np.float64)) * 255 + 0.5, 0, 255).astype(np.uint8)
    if image.ndim == 2:
        image = np.repeat(image[..., None], 3, axis=2)
    return np.ascontiguousarray(image[..., :3])


def _shade_untrusted(image: np.ndarray, trusted: np.ndarray) -> None:
    import cv2

    untrusted = ~np.asarray(trusted, bool)
    if not untrusted.any():
        return
    tint = np.array(UNTRUSTED, np.float64)
    image[untrusted] = (0.55 * image[untrusted] + 0.45 * tint).astype(np.uint8)
    contours, _ = cv2.findContours(untrusted.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    cv2.drawContours(image, contours, -1, UNTRUSTED, max(1, round(image.shape[1] / 640)))


def _legend(image: np.ndarray, lines: list[tuple[str, tuple]]) -> None:
    import cv2

    height, width = image.shape[:2]
    scale = max(0.4, width / 1600)
    thickness = max(1, round(scale * 1.5))
    line_height = int(24 * scale * 1.2) + 4
    box_w = max(cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, thickness)[0][0] for text, _ in lines) + 16
    box_h = line_height * len(lines) + 10
    overlay = image[:box_h, :box_w].astype(np.float64)
    image[:box_h, :box_w] = (0.35 * overlay).astype(np.uint8)
    for i, (text, colour) in enumerate(lines):
        y = 8 + line_height * (i + 1) - 6
        cv2.putText(image, text, (8, y), cv2.FONT_HERSHEY_SIMPLEX, scale, colour, thickness, cv2.LINE_AA)


def draw_detection(picture: np.ndarray, view_name: str, detected: np.ndarray, reprojected: np.ndarray | None = None,
                   inlier: np.ndarray | None = None, rms_px: float | None = None,
                   trusted: np.ndarray | None = None) -> tuple[np.ndarray, float | None]:
    """The annotated picture (H, W, 3) uint8 BGR, and the arrow magnification (None without a calibration).

    Args:
        picture: the photo as displayed (detect.read_image).
        view_name: for the legend.
        detected: (N, 2) detected corners, OpenCV pixels.
        reprojected: (N, 2) the same corners through the calibration, or None before calibrating.
        inlier: (N,) bool, False for the points the calibration dropped.
        rms_px: the view's RMS.
        trusted: (H, W) bool, True where the lens is trusted, or None when unknown.
    """
    import cv2

    image = as_bgr8(picture).copy()
    height, width = image.shape[:2]
    if trusted is not None and np.asarray(trusted).shape == (height, width):
        _shade_untrusted(image, trusted)
    arm = max(4, round(max(width, height) / 110))  # the detected cross's half-length
    radius = max(3, 2 * arm // 3)  # the reprojected circle, inside the cross so both can be seen
    thick = max(1, round(max(width, height) / 900))
    detected = np.asarray(detected, float).reshape(-1, 2)
    inlier = np.ones(len(detected), bool) if inlier is None else np.asarray(inlier, bool)
    scale = None
    if reprojected is not None:
        reprojected = np.asarray(reprojected, float).reshape(-1, 2)
        scale = arrow_scale((detected - reprojected)[inlier], (width, height))
        for seen, model, keep in zip(detected, reprojected, inlier):
            tip = model + scale * (seen - model)
            colour = YELLOW if keep else MAGENTA
            if np.all(np.isfinite(tip)):
                cv2.arrowedLine(image, _pt(model), _pt(tip), colour, thick, cv2.LINE_AA, tipLength=0.25)
            cv2.circle(image, _pt(model), radius, RED, thick, cv2.LINE_AA)
    for seen, keep in zip(detected, inlier):
        x, y = _pt(seen)
        colour = GREEN if keep else MAGENTA
        cv2.line(image, (x - arm, y), (x + arm, y), colour, thick, cv2.LINE_AA)
        cv2.line(image, (x, y - arm), (x, y + arm), colour, thick, cv2.LINE_AA)
    title = view_name + (f"   RMS {rms_px:.3f} px, {int(inlier.sum())} points" if rms_px is not None else
                         f"   {len(detected)} points detected")
    lines = [(title, (255, 255, 255)), ("+ detected corner", GREEN)]
    if scale is not None:
        lines += [("o reprojected through the lens", RED), (f"-> residual, drawn x{scale:g}", YELLOW)]
        if not inlier.all():
            lines.append((f"{int((~inlier).sum())} dropped as outliers", MAGENTA))
    if trusted is not None and not np.all(trusted):
        lines.append(("shaded: lens not trusted here", (140, 140, 255)))
    _legend(image, lines)
    return image, scale


def _pt(xy) -> tuple[int, int]:
    return int(round(float(xy[0]))), int(round(float(xy[1])))
