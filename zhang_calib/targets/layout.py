"""Where everything goes on a printed pattern sheet, in millimetres: one layout, three writers.

The SVG, PNG and PDF writers draw the same ``Sheet``: black rectangles and discs, text lines and a
100 mm scale bar, in millimetres from the sheet's top-left corner, y down. The pattern's own origin
(the board's outer top-left corner) sits at ``Sheet.board_origin``.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import cv2
import numpy as np

from ..core.errors import InputError
from ..core.patterns import BoardSpec

#: paper name -> (width, height) in mm, portrait.
PAPER_SIZES = {
    "A0": (841.0, 1189.0), "A1": (594.0, 841.0), "A2": (420.0, 594.0), "A3": (297.0, 420.0),
    "A4": (210.0, 297.0), "A5": (148.0, 210.0), "LETTER": (215.9, 279.4), "LEGAL": (215.9, 355.6),
    "TABLOID": (279.4, 431.8),
}
#: white kept free at every paper edge (most printers cannot print there), mm.
PRINTER_MARGIN = 7.0
#: height of the caption under the pattern: settings text and the 100 mm scale bar, mm.
CAPTION_HEIGHT = 14.0
SCALE_BAR_MM = 100.0


class PatternTooLargeError(InputError):
    """The pattern does not fit on the paper; the message names the largest square that does."""


@dataclass(frozen=True)
class Rect:
    x: float
    y: float
    w: float
    h: float


@dataclass(frozen=True)
class Disc:
    cx: float
    cy: float
    r: float
    white: bool = False  # a white dot on a black square (a chessboard's marker)


@dataclass(frozen=True)
class Text:
    x: float
    y: float  # baseline
    size: float  # font size, mm
    text: str


@dataclass
class Sheet:
    """A pattern sheet. Every length in mm, from the sheet's top-left corner, y down.

    Attributes:
        width, height: the paper.
        spec: the pattern drawn.
        board_origin: (x, y) of the board's outer top-left corner (chessboard: one square out from
            the first inner corner; charuco: the corner of its first square; circle grids: one spacing
            out from the first centre).
        rects, discs: black shapes; texts: the caption lines.
    """

    width: float
    height: float
    spec: BoardSpec
    board_origin: tuple[float, float]
    rects: list[Rect] = field(default_factory=list)
    discs: list[Disc] = field(default_factory=list)
    texts: list[Text] = field(default_factory=list)


def paper_size(name: str) -> tuple[float, float]:
    """A paper name (A4, Letter ...) or ``WIDTHxHEIGHT`` in mm (``300x200``) to (w, h) mm, portrait."""
    key = name.strip().upper()
    if key in PAPER_SIZES:
        return PAPER_SIZES[key]
    match = re.fullmatch(r"([0-9.]+)\s*X\s*([0-9.]+)\s*(MM)?", key)
    if match:
        w, h = float(match.group(1)), float(match.group(2))
        if w > 0 and h > 0:
            return (w, h)
    raise InputError(f"unknown paper {name!r}; use one of {', '.join(PAPER_SIZES)} or WIDTHxHEIGHT in mm")


#: A chessboard marker dot's diameter, as a share of the square (OpenCV's radon_checkerboard: a half).
MARKER_SHARE = 0.5


def circle_diameter(spec: BoardSpec) -> float:
    """The printed circle diameter, metres: ``spec.marker``, or half the closest centre distance."""
    if spec.marker is not None:
        return spec.marker
    return 0.5 * spec.square * (math.sqrt(2) if spec.type == "acircles" else 1.0)


def _extent_per_square(spec: BoardSpec) -> tuple[float, float]:
    """The pattern's drawn (width, height) divided by the square size (it scales linearly with it)."""
    if spec.type == "chessboard":
        return (spec.cols + 1, spec.rows + 1)
    if spec.type == "charuco":
        return (spec.cols, spec.rows)
    # Circle grids keep one spacing of white around the outer centres: the blob detector needs it,
    # and circles are narrower than a spacing (BoardSpec checks), so they stay inside.
    across = 2 * (spec.cols - 1) + 1 if spec.type == "acircles" else spec.cols - 1
    return (across + 2, spec.rows - 1 + 2)


def _board_rects(spec: BoardSpec, s: float) -> tuple[list[Rect], list[Disc]]:
    """The pattern's black shapes in mm from its own outer corner; s = square in mm."""
    rects, discs = [], []
    if spec.type == "chessboard":
        for r in range(spec.rows + 1):
            for c in range(spec.cols + 1):
                if (r + c) % 2 == 0:  # the corner square at point 0 is black (detect/ordering.py)
                    rects.append(Rect(c * s, r * s, s, s))
        if spec.markers:  # a square's centre (a, b) in inner-corner units sits at ((a + 1) s, (b + 1) s)
            cells = spec.marker_cells()
            a, b = cells["white dot"]
            discs.append(Disc((a + 1) * s, (b + 1) * s, MARKER_SHARE * s / 2, white=True))
            discs += [Disc((a + 1) * s, (b + 1) * s, MARKER_SHARE * s / 2) for a, b in cells["black dots"]]
    elif spec.type == "charuco":
        rects += _charuco_shapes(spec, s)
    else:
        radius = circle_diameter(spec) * 1000 / 2
        for x, y in spec.object_points() * 1000:
            discs.append(Disc(x + s, y + s, radius))
    return rects, discs


def _charuco_shapes(spec: BoardSpec, s: float) -> list[Rect]:
    from ..detect.charuco import make_board  # OpenCV places the markers, so print and detector agree

    board = make_board(spec)
    corners = np.asarray(board.getObjPoints(), dtype=float)[:, :, :2] * 1000  # (markers, 4, 2) mm
    ids = np.asarray(board.getIds()).reshape(-1)
    with_marker = {(int(cx // s), int(cy // s)) for cx, cy in corners.mean(axis=1)}
    rects = [Rect(c * s, r * s, s, s) for r in range(spec.rows) for c in range(spec.cols)
             if (c, r) not in with_marker]
    bits_n = board.getDictionary().markerSize + 2  # the marker's bits plus its one-bit black border
    m = spec.marker * 1000
    cell = m / bits_n
    for quad, marker_id in zip(corners, ids):
        bits = cv2.aruco.generateImageMarker(board.getDictionary(), int(marker_id), bits_n, borderBits=1)
        x0, y0 = quad[0]
        for row in range(bits_n):
            col = 0
            while col < bits_n:  # one rectangle per run of black bits keeps the SVG small
                if bits[row, col] == 0:
                    start = col
                    while col < bits_n and bits[row, col] == 0:
                        col += 1
                    rects.append(Rect(x0 + start * cell, y0 + row * cell, (col - start) * cell, cell))
                else:
                    col += 1
    return rects


def board_shapes(spec: BoardSpec) -> tuple[tuple[float, float], list[Rect], list[Disc]]:
    """The pattern alone: its (width, height) in mm and its black shapes, from its outer corner."""
    s = spec.square * 1000
    per = _extent_per_square(spec)
    rects, discs = _board_rects(spec, s)
    return (per[0] * s, per[1] * s), rects, discs


def layout_sheet(spec: BoardSpec, paper: str = "A4") -> Sheet:
    """Lay the pattern out on the paper, turning the paper to landscape if that is what fits.

    Raises:
        PatternTooLargeError: it fits neither way; the message gives the largest square that fits.
    """
    portrait = paper_size(paper)
    per = _extent_per_square(spec)
    s = spec.square * 1000
    best = None
    for w, h in (portrait, portrait[::-1]):
        room = (w - 2 * PRINTER_MARGIN, h - 2 * PRINTER_MARGIN - CAPTION_HEIGHT)
        largest = min(room[0] / per[0], room[1] / per[1])
        if best is None or largest > best[0]:
            best = (largest, (w, h), room)
    largest, (w, h), room = best
    if max(portrait) - 2 * PRINTER_MARGIN < SCALE_BAR_MM:
        raise PatternTooLargeError(f"paper {paper} is too small for the {SCALE_BAR_MM:.0f} mm scale bar")
    if s > largest + 1e-9:
        fit = math.floor(largest * 10) / 10
        raise PatternTooLargeError(
            f"{spec.describe()} needs {per[0] * s:.1f} x {per[1] * s:.1f} mm, but {paper} leaves at most "
            f"{room[0]:.1f} x {room[1]:.1f} mm inside its {PRINTER_MARGIN:.0f} mm margins; the largest square "
            f"that fits is {fit:.1f} mm (or choose a larger --paper)"
        )
    if w < SCALE_BAR_MM + 2 * PRINTER_MARGIN:  # portrait fits the board but not the bar: turn it
        w, h = h, w
    size, rects, discs = board_shapes(spec)
    ox = (w - size[0]) / 2
    oy = PRINTER_MARGIN + (h - 2 * PRINTER_MARGIN - CAPTION_HEIGHT - size[1]) / 2
    sheet = Sheet(w, h, spec, (ox, oy))
    sheet.rects = [Rect(r.x + ox, r.y + oy, r.w, r.h) for r in rects]
    sheet.discs = [Disc(d.cx + ox, d.cy + oy, d.r, d.white) for d in discs]
    _caption(sheet)
    return sheet


def _caption(sheet: Sheet) -> None:
    """The settings in words, then a 100 mm bar with 10 mm ticks to check the print's scale."""
    spec = sheet.spec
    x = PRINTER_MARGIN
    top = sheet.height - PRINTER_MARGIN - CAPTION_HEIGHT
    sheet.texts.append(Text(x, top + 4.0, 3.0, "zhang_calib pattern: " + spec.describe()))
    options = _cli_options(spec)
    sheet.texts.append(Text(x, top + 7.5, 2.4, "detect with: " + options))
    bar_y = top + 12.4
    sheet.rects.append(Rect(x, bar_y, SCALE_BAR_MM, 0.6))
    for i in range(11):
        tall = 3.0 if i % 5 == 0 else 1.8
        left = min(max(x + i * 10 - 0.15, x), x + SCALE_BAR_MM - 0.3)  # ticks stay within the bar
        sheet.rects.append(Rect(left, bar_y - tall + 0.6, 0.3, tall))
    sheet.texts.append(Text(x + SCALE_BAR_MM + 3, bar_y + 0.6, 2.4,
                            f"{SCALE_BAR_MM:.0f} mm: if this bar is not {SCALE_BAR_MM:.0f} mm, the print is scaled"))


def _cli_options(spec: BoardSpec) -> str:
    """The command-line options that describe this pattern (what board.json says, for people)."""
    mm = lambda metres: f"{metres * 1000:.3f}".rstrip("0").rstrip(".") + "mm"  # noqa: E731
    if spec.type == "charuco":
        text = (f"--pattern charuco --squares-x {spec.cols} --squares-y {spec.rows} --square {mm(spec.square)} "
                f"--marker {mm(spec.marker)} --dictionary {spec.dictionary}")
        return text + (" --legacy" if spec.legacy else "")
    text = f"--pattern {spec.type} --cols {spec.cols} --rows {spec.rows} --square {mm(spec.square)}"
    text += " --markers" if spec.markers else ""
    return text + (f" --marker {mm(spec.marker)}" if spec.marker is not None else "")
