"""Text that fits the sidebar: measured in Blender's own UI font, wrapped instead of cut off.

Blender cuts a label that is wider than its widget and ends it with an ellipsis ("left01.j..."). At
the default sidebar width (291 px) a sentence of about 35 characters is all a row holds. Every label
of our panels goes through `label` or `wrap`, which measure the text with `blf` at the UI's scale
against the room the row gives it and wrap long sentences onto more rows.

`FIT_LOG` records each measurement of the latest redraw (text, needed px, available px); the
real-Blender UI test reads it to assert that nothing was cut at the default width.
"""
from __future__ import annotations

import blf

#: Width a panel's content loses to the region's margins, the panel's own margins and the category
#: tabs, px at UI scale 1 (measured in Blender 4.3.2's sidebar at UI scale 1.04: a 291 px region gives
#: its buttons 235 px).
PANEL_CHROME_PX = 54
#: What a box takes from its content's width (its padding on both sides), px at UI scale 1.
BOX_INDENT_PX = 12
#: Padding Blender puts on each side of a label's text, px at UI scale 1.
LABEL_PAD_PX = 5
#: An icon with its gap, px at UI scale 1.
ICON_PX = 22
#: Width assumed when there is no region (background mode), px: Blender's default sidebar.
DEFAULT_REGION_PX = 291

#: [(text, needed px, available px)] of the labels drawn since `begin_redraw`.
FIT_LOG: list[tuple[str, float, float]] = []
#: The photo list's rows as the latest redraw drew them (their fits are in FIT_LOG too), in list order.
ROW_LOG: list[str] = []


def ui_scale(context) -> float:
    system = context.preferences.system
    return (system.ui_scale or 1.0) * (getattr(system, "pixel_size", 1.0) or 1.0)


def _font_points(context) -> float:
    style = context.preferences.ui_styles[0]
    widget = getattr(style, "widget_label", None) or style.widget  # 4.2 / 5.0
    return float(widget.points)


def text_px(context, text: str) -> float:
    """The width of `text` in the UI's label font, pixels."""
    blf.size(0, _font_points(context) * ui_scale(context))
    return float(blf.dimensions(0, text)[0])


def content_px(context) -> float:
    """The width a panel row offers its content, pixels."""
    region = getattr(context, "region", None)
    width = region.width if region is not None and region.width > 1 else DEFAULT_REGION_PX
    return width - PANEL_CHROME_PX * ui_scale(context)


def room_px(context, fraction: float = 1.0, icon: bool = False, indent_px: float = 0.0) -> float:
    """The room for a label's text in a column `fraction` of the row wide, pixels."""
    scale = ui_scale(context)
    return fraction * (content_px(context) - indent_px * scale) - 2 * LABEL_PAD_PX * scale - (ICON_PX * scale if icon else 0)


ELLIPSIS = "\u2026"


def elide(context, text: str, room: float, keep_from: int = 0) -> str:
    """`text` as it fits `room` px: whole, or with its middle replaced by an ellipsis. The part from
    `keep_from` on (what tells it apart from its neighbours, e.g. after a prefix they share) is kept
    whole while it fits, then as much of the start as fits before the ellipsis; a tail too long for
    the room keeps its end ("\u2026_17.jpg")."""
    if text_px(context, text) <= room:
        return text
    tail = text[keep_from:] if 0 < keep_from < len(text) else text[-1:]
    while len(tail) > 1 and text_px(context, ELLIPSIS + tail) > room:
        tail = tail[1:]
    head = ""
    for ch in text[:len(text) - len(tail)]:
        if text_px(context, head + ch + ELLIPSIS + tail) > room:
            break
        head += ch
    return head + ELLIPSIS + tail


def begin_redraw() -> None:
    """Start a new FIT_LOG and ROW_LOG (the first panel of the tab calls it)."""
    FIT_LOG.clear()
    ROW_LOG.clear()


def label(layout, context, text: str, icon: str = "NONE", fraction: float = 1.0, indent_px: float = 0.0):
    """One label, its fit recorded in FIT_LOG."""
    FIT_LOG.append((text, text_px(context, text), room_px(context, fraction, icon != "NONE", indent_px)))
    return layout.label(text=text, icon=icon)


def lines(context, text: str, fraction: float = 1.0, icon: bool = False, indent_px: float = 0.0) -> list[str]:
    """`text` broken at spaces into lines that each fit. A single word too long for a line (a long photo
    name) has its middle elided: Blender would cut its end, where photos' names differ."""
    room = room_px(context, fraction, icon, indent_px)
    out, current = [], ""
    for word in text.split():
        if text_px(context, word) > room:
            word = elide(context, word, room, len(word) // 2)
        candidate = f"{current} {word}" if current else word
        if current and text_px(context, candidate) > room:
            out.append(current)
            current = word
        else:
            current = candidate
    if current:
        out.append(current)
    return out or [""]


def wrap(layout, context, text: str, icon: str = "NONE", fraction: float = 1.0, indent_px: float = 0.0) -> None:
    """`text` as as many labels as it needs, the icon on the first and room kept for it on the others."""
    column = layout.column(align=True)
    for i, line in enumerate(lines(context, text, fraction, icon != "NONE", indent_px)):
        label(column, context, line, icon if i == 0 else ("BLANK1" if icon != "NONE" else "NONE"), fraction, indent_px)
