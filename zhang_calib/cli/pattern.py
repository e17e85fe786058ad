"""`python -m zhang_calib pattern chessboard --cols 9 --rows 6 --square 25mm --paper A4 -o board.svg`.

Writes the sheet (SVG, PNG at --dpi, or PDF, from the extension) and board.json beside it, which
`detect --board board.json` reads.
"""
from __future__ import annotations

import argparse

from .outputs import add_force_argument
from .pattern_options import add_pattern_arguments, spec_from_args


def add_parser(sub) -> None:
    p = sub.add_parser(
        "pattern",
        description="Write a pattern sheet at exact physical size, with its settings and a 100 mm scale bar "
        "printed on it, and a board.json beside it for `detect --board`.",
    )
    add_pattern_arguments(p, type_positional=True)
    p.add_argument("-o", "--output", required=True, metavar="SHEET.svg|.png|.pdf")
    p.add_argument("--paper", default="A4", help="A0-A5, Letter, Legal, Tabloid or WIDTHxHEIGHT in mm (default A4)")
    p.add_argument("--dpi", type=float, default=300.0, help="for PNG: dots per inch (default 300)")
    add_force_argument(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..targets import write_pattern

    spec = spec_from_args(args)
    sheet, board_json = write_pattern(spec, args.output, paper=args.paper, dpi=args.dpi, overwrite=args.force)
    print(f"wrote {sheet} ({spec.describe()}) and {board_json}")
    print(f"print it at 100 % (no 'fit to page'), then check the 100 mm bar; detect with --board {board_json}")
    return 0
