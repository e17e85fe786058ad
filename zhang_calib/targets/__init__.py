"""Printable calibration patterns: SVG, PNG (with its DPI) and PDF sheets, and the board.json beside them.

``write_pattern(spec, "board.svg", paper="A4")`` lays the pattern out (layout.py), writes it in the
format the file's extension names, and writes ``board.json`` next to it, which ``detect --board``
reads, so detection uses exactly the printed settings.
"""
from __future__ import annotations

import os
from pathlib import Path

from ..core.errors import InputError
from ..core.files import write_bytes
from ..core.patterns import BoardSpec, load_board_json, save_board_json
from .layout import PatternTooLargeError, Sheet, layout_sheet, paper_size
from .pdf import sheet_to_pdf
from .raster import png_with_dpi, render_pattern, render_sheet
from .svg import sheet_to_svg

__all__ = ["PatternTooLargeError", "Sheet", "layout_sheet", "paper_size", "render_pattern",
           "write_pattern", "board_json_path"]

FORMATS = (".svg", ".png", ".pdf")


def board_json_path(sheet_path: str | os.PathLike) -> Path:
    """Where the board.json of a sheet goes: ``board.svg`` -> ``board.json``, ``a.png`` -> ``a.json``."""
    return Path(sheet_path).with_suffix(".json")


def _same_board(json_path: Path, spec: BoardSpec) -> bool:
    """True when `json_path` already describes exactly `spec`."""
    try:
        return load_board_json(json_path) == spec
    except InputError:
        return False


def write_pattern(spec: BoardSpec, path: str | os.PathLike, *, paper: str = "A4", dpi: float = 300.0,
                  overwrite: bool = False) -> tuple[Path, Path]:
    """Write the sheet (format from the extension) and its board.json; returns both paths.

    Raises:
        InputError: unknown extension, a bad DPI, or files that exist already (unless ``overwrite``).
        PatternTooLargeError: the pattern does not fit the paper.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        raise InputError(f"cannot write {path.name}: the extension must be one of {', '.join(FORMATS)}")
    if not (30 <= dpi <= 2400):
        raise InputError(f"--dpi {dpi:g} is out of range; printers use 150 to 1200")
    json_path = board_json_path(path)
    if not overwrite:
        # The SVG, PNG and PDF of one board share their board.json: an identical one is no conflict.
        existing = [str(p) for p in (path, json_path) if p.exists() and not (p == json_path and _same_board(p, spec))]
        if existing:
            raise InputError(f"{' and '.join(existing)} exist(s) already; pass --force to overwrite")
    sheet = layout_sheet(spec, paper)
    if suffix == ".svg":
        data = sheet_to_svg(sheet).encode("utf-8")
    elif suffix == ".pdf":
        data = sheet_to_pdf(sheet)
    else:
        data = png_with_dpi(render_sheet(sheet, dpi), dpi)
    write_bytes(path, data)
    save_board_json(spec, json_path)
    return path, json_path
