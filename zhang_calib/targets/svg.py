"""A Sheet as SVG at exact physical size: width/height in mm, and a viewBox in mm."""
from __future__ import annotations

from xml.sax.saxutils import escape

from .layout import Sheet


def _n(value: float) -> str:
    return f"{value:.4f}".rstrip("0").rstrip(".")


def sheet_to_svg(sheet: Sheet) -> str:
    """The SVG document; one viewBox unit is one millimetre."""
    out = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        "<!-- written by zhang_calib -->",  # so a later write knows it may replace this file (core/files.py)
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{_n(sheet.width)}mm" height="{_n(sheet.height)}mm" '
        f'viewBox="0 0 {_n(sheet.width)} {_n(sheet.height)}">',
        f"<title>{escape(sheet.spec.describe())}</title>",
        f'<rect x="0" y="0" width="{_n(sheet.width)}" height="{_n(sheet.height)}" fill="#ffffff"/>',
        f'<g id="pattern" fill="#000000" data-board-origin="{_n(sheet.board_origin[0])} '
        f'{_n(sheet.board_origin[1])}">',
    ]
    out += [f'<rect x="{_n(r.x)}" y="{_n(r.y)}" width="{_n(r.w)}" height="{_n(r.h)}"/>' for r in sheet.rects]
    out += [f'<circle cx="{_n(d.cx)}" cy="{_n(d.cy)}" r="{_n(d.r)}"' + (' fill="#ffffff"/>' if d.white else "/>")
            for d in sheet.discs]
    out.append("</g>")
    out.append('<g id="caption" fill="#000000" font-family="Helvetica, Arial, sans-serif">')
    out += [f'<text x="{_n(t.x)}" y="{_n(t.y)}" font-size="{_n(t.size)}">{escape(t.text)}</text>'
            for t in sheet.texts]
    out.append("</g>")
    out.append("</svg>")
    return "\n".join(out) + "\n"
