"""A Sheet (or the pattern alone) as pixels, and PNG files that carry their DPI.

Shapes are drawn with exact area coverage (a pixel half covered by a square is 50 % grey), so a
rendered pattern is a faithful, alias-free picture: tests detect it and compare with the layout.
Pixel j covers [j, j+1) in pixel units, that is [j, j+1) / px_per_mm millimetres.
"""
from __future__ import annotations

import struct
import zlib

import cv2
import numpy as np

from ..core.errors import InputError
from ..core.patterns import BoardSpec
from .layout import Disc, Rect, Sheet, board_shapes

#: refuse rasters larger than this many pixels on a side (an A0 sheet at 600 dpi is 28000).
MAX_SIDE_PX = 30000


def _coverage_1d(a: float, b: float) -> tuple[int, np.ndarray]:
    """First pixel index and the covered fraction of each pixel for the interval [a, b) in pixels."""
    start, stop = int(np.floor(a)), int(np.ceil(b))
    edges = np.arange(start, stop + 1, dtype=float)
    cover = np.clip(np.minimum(edges[1:], b) - np.maximum(edges[:-1], a), 0.0, 1.0)
    return start, cover


def _draw(ink: np.ndarray, rects: list[Rect], discs: list[Disc], scale: float, offset=(0.0, 0.0)) -> None:
    height, width = ink.shape
    ox, oy = offset
    for r in rects:
        x0, cx = _coverage_1d((r.x + ox) * scale, (r.x + ox + r.w) * scale)
        y0, cy = _coverage_1d((r.y + oy) * scale, (r.y + oy + r.h) * scale)
        xs, ys = slice(max(x0, 0), min(x0 + len(cx), width)), slice(max(y0, 0), min(y0 + len(cy), height))
        cx = cx[xs.start - x0:xs.stop - x0]
        cy = cy[ys.start - y0:ys.stop - y0]
        ink[ys, xs] += np.outer(cy, cx)
    for d in discs:
        cx, cy, radius = (d.cx + ox) * scale, (d.cy + oy) * scale, d.r * scale
        xs = np.arange(max(int(cx - radius - 2), 0), min(int(cx + radius + 3), width))
        ys = np.arange(max(int(cy - radius - 2), 0), min(int(cy + radius + 3), height))
        dist = np.hypot(xs[None, :] + 0.5 - cx, ys[:, None] + 0.5 - cy)
        # The coverage of a pixel by the disc's edge, to first order: symmetric, so the centroid is exact.
        cover = np.clip(radius - dist + 0.5, 0.0, 1.0)
        ink[ys[0]:ys[-1] + 1, xs[0]:xs[-1] + 1] += -cover if d.white else cover


def _check_size(width: int, height: int) -> None:
    if max(width, height) > MAX_SIDE_PX:
        raise InputError(f"a {width} x {height} px image is too large; lower --dpi")


def render_pattern(spec: BoardSpec, px_per_square: int, margin_squares: float = 1.0) -> tuple[np.ndarray, float, tuple[float, float]]:
    """The pattern alone, as (H, W) uint8 with a white margin, for synthetic views and tests.

    Returns:
        image; px_per_m, pixels per metre; origin_m, the board coordinates (metres) of the image's
        top-left corner (the pixel edge, not the pixel centre). A board point at b metres sits at
        (b - origin_m) px_per_m - 0.5 in pixel-centre coordinates.
    """
    size_mm, rects, discs = board_shapes(spec)
    s_mm = spec.square * 1000
    scale = px_per_square / s_mm  # px per mm
    margin_mm = margin_squares * s_mm
    width = int(round((size_mm[0] + 2 * margin_mm) * scale))
    height = int(round((size_mm[1] + 2 * margin_mm) * scale))
    _check_size(width, height)
    ink = np.zeros((height, width), np.float64)
    _draw(ink, rects, discs, scale, (margin_mm, margin_mm))
    image = np.clip(255.0 * (1.0 - ink) + 0.5, 0, 255).astype(np.uint8)
    # The board frame's origin relative to the pattern's outer corner (layout.board_origin).
    inner = {"chessboard": s_mm, "charuco": 0.0}.get(spec.type, s_mm)
    origin_m = (-(margin_mm + inner) / 1000, -(margin_mm + inner) / 1000)
    return image, scale * 1000, origin_m


def render_sheet(sheet: Sheet, dpi: float) -> np.ndarray:
    """The whole sheet at ``dpi``, (H, W) uint8 grey."""
    scale = dpi / 25.4
    width, height = int(round(sheet.width * scale)), int(round(sheet.height * scale))
    _check_size(width, height)
    ink = np.zeros((height, width), np.float64)
    _draw(ink, sheet.rects, sheet.discs, scale)
    image = np.clip(255.0 * (1.0 - ink) + 0.5, 0, 255).astype(np.uint8)
    for t in sheet.texts:
        # Hershey Simplex is about 30 px tall per unit of font scale, caps and descenders included.
        cv2.putText(image, t.text, (int(t.x * scale), int(t.y * scale)), cv2.FONT_HERSHEY_SIMPLEX,
                    t.size * scale / 30.0, 0, max(1, int(round(t.size * scale / 15))), cv2.LINE_AA)
    return image


def _chunk(kind: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body) & 0xFFFFFFFF)


def png_with_dpi(image: np.ndarray, dpi: float) -> bytes:
    """PNG bytes with a pHYs chunk saying ``dpi`` (PNG stores pixels per metre)."""
    ok, encoded = cv2.imencode(".png", image)
    if not ok:
        raise InputError("OpenCV could not encode the PNG")
    data = encoded.tobytes()
    per_metre = int(round(dpi / 0.0254))
    phys = _chunk(b"pHYs", struct.pack(">IIB", per_metre, per_metre, 1))
    # The Software text marks the file as ours, so a later write knows it may replace it (core/files.py).
    software = _chunk(b"tEXt", b"Software\x00zhang_calib")
    ihdr_end = 8 + 8 + 13 + 4  # signature, then IHDR's length+type, body and CRC
    return data[:ihdr_end] + phys + software + data[ihdr_end:]


def png_dpi(data: bytes) -> float | None:
    """The DPI a PNG's pHYs chunk states, or None."""
    pos = 8
    while pos + 8 <= len(data):
        length = struct.unpack(">I", data[pos:pos + 4])[0]
        kind = data[pos + 4:pos + 8]
        if kind == b"pHYs":
            x, _, unit = struct.unpack(">IIB", data[pos + 8:pos + 17])
            return x * 0.0254 if unit == 1 else None
        if kind == b"IDAT":
            return None
        pos += 12 + length
    return None
