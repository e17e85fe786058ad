"""A calibration carried to another resolution of the same camera: a proxy, or a cropped video mode.

Pixel centres sit at integer coordinates (docs/conventions.md), so scaling an image by s maps pixel
edges to pixel edges: u' + 0.5 = s (u + 0.5). Then fx' = s_x fx, cx' = s_x (cx + 0.5) - 0.5, and the
same in y. Distortion acts on normalised coordinates and does not change.

A crop (x, y, w, h) in the calibration's pixels, the sensor area a video mode reads, moves the
principal point by (-x, -y) first; (x, y) is the crop's top-left corner on pixel edges, so the full
frame is (0, 0, W, H).
"""
from __future__ import annotations

from dataclasses import replace
from fractions import Fraction

import numpy as np

from ..errors import InputError
from ..types import Calibration
from ..validation import pixel_size


def _ratio(w: float, h: float) -> str:
    f = Fraction(int(round(w)), int(round(h))).limit_denominator(100)
    return f"{f.numerator}:{f.denominator}"


def calibration_for_resolution(
    cal: Calibration, size: tuple[int, int], crop: tuple[float, float, float, float] | None = None
) -> Calibration:
    """`cal` for images of `size` (W', H') from the same camera and lens.

    Args:
        cal: the calibration (its image_size is the calibrated resolution).
        size: (W', H') pixels of the clip or proxy.
        crop: (x, y, w, h) in the calibration's pixels: the part of the calibrated frame the new images
            show. None means the whole frame.
    Returns:
        A copy of `cal` with K and image_size for `size` (views and board unchanged).
    Raises:
        InputError: the shapes differ and no crop explains it, or the crop leaves the frame.
    """
    W, H = (int(v) for v in cal.image_size)
    w2, h2 = pixel_size(size, "the clip size")
    x, y, cw, ch = (0.0, 0.0, float(W), float(H)) if crop is None else (float(c) for c in crop)
    if crop is not None:
        if cw <= 0 or ch <= 0 or x < 0 or y < 0 or x + cw > W + 1e-9 or y + ch > H + 1e-9:
            raise InputError(
                f"the crop ({x:g}, {y:g}, {cw:g} x {ch:g}) must lie inside the calibrated {W}x{H} frame"
            )
    sx, sy = w2 / cw, h2 / ch
    # Proxies round their size to whole pixels: allow one pixel of disagreement between the two scales.
    if abs(sx - sy) * min(cw, ch) > 1.0:
        if crop is None:
            raise InputError(
                f"the clip is {w2}x{h2} ({_ratio(w2, h2)}) but the calibration is {W}x{H} ({_ratio(W, H)}): "
                "a different shape usually means the video mode crops the sensor, so the intrinsics cannot "
                "just be scaled; give the crop (x, y, width, height in calibration pixels) the video uses"
            )
        raise InputError(
            f"the crop is {cw:g}x{ch:g} ({_ratio(cw, ch)}) but the clip is {w2}x{h2} ({_ratio(w2, h2)}); "
            "they must have the same shape"
        )
    K = np.array(cal.K, dtype=float)
    K[0, 2] -= x
    K[1, 2] -= y
    S = np.diag([sx, sy, 1.0])
    K_new = S @ K
    K_new[0, 2] = sx * (K[0, 2] + 0.5) - 0.5
    K_new[1, 2] = sy * (K[1, 2] + 0.5) - 0.5
    K_new[0, 1] = sx * K[0, 1]  # skew scales with x (u = fx x + skew y + cx)
    return replace(cal, K=K_new, image_size=(w2, h2))
