"""Printable calibration patterns: SVG, PNG (with its DPI) and PDF sheets, and the board.json beside them.

``write_pattern(spec, "board.svg", paper="A4")`` lays the pattern out (layout.py), writes it in the
format the file's extension names, and writes ``board.json`` next to it, which ``detect --board``
reads, so detection uses exactly the printed settings.
"""
from __future__ import annotations

import os
from pathlib import Path

from ..core.errors import InputError
from ..core.files import check_outputs, write_bytes
from ..core.patterns import BOARD_FORMAT, BoardSpec, load_board_json, save_board_json
from .layout import PatternTooLargeError, Sheet, layout_sheet, paper_size
from .pdf import sheet_to_pdf
from .raster import png_with_dpi, render_pattern, render_sheet
from .svg import sheet_to_svg

__all__ = ["PatternTooLargeError", "Sheet", "layout_sheet", "paper_size", "render_pattern",
           "write_pattern", "board_json_path"]

FORMATS = (".svg", ".png", ".pdf")
#: What each sheet format is, as core/files.file_kind words it.
SHEET_KINDS = {".svg": "an SVG image", ".png": "a PNG image", ".pdf": "a PDF"}
BOARD_KIND = f"a {BOARD_FORMAT} file"


def board_json_path(sheet_path: str | os.PathLike) -> Path:
    """Where the board.json of a sheet goes: ``board.svg`` -> ``board.json``, ``a.png`` -> ``a.json``."""
    return Path(sheet_path).with_suffix(".json")


def _same_board(json_path: Path, spec: BoardSpec) -> bool:
    """True when `json_path` already describes exactly `spec`."""
    try:
        return load_board_json(json_path) == spec
    except InputError:
        return False


def _described(json_path: Path) -> str:
    try:
        return load_board_json(json_path).describe()
    except InputError:
        return "one we cannot read"


def write_pattern(spec: BoardSpec, path: str | os.PathLike, *, paper: str = "A4", dpi: float = 300.0,
                  overwrite: bool = False) -> tuple[Path, Path]:
    """Write the sheet (format from the extension) and its board.json; returns both paths.

    Raises:
        InputError: unknown extension, a bad DPI, an existing file that is not ours or a board.json of
            another board (unless ``overwrite``), or the sheet and its board.json being one file.
        PatternTooLargeError: the pattern does not fit the paper.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        raise InputError(f"cannot write {path.name}: the extension must be one of {', '.join(FORMATS)}")
    if not (30 <= dpi <= 2400):
        raise InputError(f"--dpi {dpi:g} is out of range; printers use 150 to 1200")
    json_path = board_json_path(path)
    # A sheet or board.json of ours is replaced; anything else only with `overwrite` (--force).
    check_outputs([(path, SHEET_KINDS[suffix], "the sheet"), (json_path, BOARD_KIND, "the board file")],
                  force=overwrite)
    if not overwrite and json_path.exists() and not _same_board(json_path, spec):
        # The SVG, PNG and PDF of one board share their board.json; one of another board describes a
        # sheet printed already, which detect --board must still read right.
        raise InputError(f"{json_path} describes another board ({_described(json_path)}), maybe one printed "
                         "already; pass --force to replace it, or choose another name")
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
