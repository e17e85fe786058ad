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
    grid = p.add_argument_group("a lens-grid chart (docs/lens-grid.md): a chessboard with marker dots that fills "
                                "the frame at a distance, and reaches past it")
    grid.add_argument("--fill-frame", action="store_true",
                      help="size the chessboard from the lens and the distance (with --focal-mm, --sensor-mm, "
                      "--distance, --image-size); --cols, --rows and --square are then computed")
    grid.add_argument("--focal-mm", type=float, help="the lens's focal length, mm")
    grid.add_argument("--sensor-mm", type=float, help="the width of the sensor area the image covers, mm")
    grid.add_argument("--distance", help="from the camera to the chart, e.g. 2m or 150cm")
    grid.add_argument("--image-size", metavar="WxH", help="the image's size in pixels, e.g. 1920x1080 (its aspect)")
    grid.add_argument("--squares-across", type=int, default=30, help="squares across the frame (default 30)")
    p.add_argument("-o", "--output", required=True, metavar="SHEET.svg|.png|.pdf")
    p.add_argument("--paper", default="A4", help="A0-A5, Letter, Legal, Tabloid or WIDTHxHEIGHT in mm (default A4)")
    p.add_argument("--dpi", type=float, default=300.0, help="for PNG: dots per inch (default 300)")
    add_force_argument(p)
    p.set_defaults(run=run)


_CHART_ONLY = ("focal_mm", "sensor_mm", "distance", "image_size")


def _chart(args: argparse.Namespace):
    """The lens-grid chart --fill-frame asks for, or the refusal naming what is missing or extra."""
    from ..core.errors import InputError
    from ..core.patterns import parse_length
    from ..targets.lens_grid_chart import lens_grid_chart

    if args.pattern != "chessboard":
        raise InputError("--fill-frame makes a chessboard with marker dots: use `pattern chessboard --fill-frame`")
    given = [f"--{n}" for n in ("cols", "rows", "square") if getattr(args, n, None) is not None]
    if given or getattr(args, "board", None):
        raise InputError(f"--fill-frame computes the chessboard's size; drop {' '.join(given) or '--board'}")
    missing = [f"--{n.replace('_', '-')}" for n in _CHART_ONLY if getattr(args, n) is None]
    if missing:
        raise InputError(f"--fill-frame needs {', '.join(missing)}")
    try:
        size = tuple(int(v) for v in args.image_size.lower().split("x"))
    except ValueError:
        size = ()
    if len(size) != 2:
        raise InputError(f"--image-size is WIDTHxHEIGHT in pixels, e.g. 1920x1080, not {args.image_size!r}")
    return lens_grid_chart(args.focal_mm, args.sensor_mm, parse_length(args.distance) if any(
        c.isalpha() for c in args.distance) else _bare_distance(args.distance), size, args.squares_across)


def _bare_distance(text: str) -> float:
    from ..core.errors import InputError

    raise InputError(f"--distance needs a unit, e.g. 2m or 150cm, not {text!r}")


def run(args: argparse.Namespace) -> int:
    from ..core.errors import InputError
    from ..targets import write_pattern

    if args.fill_frame:
        plan = _chart(args)
        spec = plan.spec
        paper = args.paper if args.paper != "A4" else (
            f"{plan.chart_m[0] * 1000 + 40:.0f}x{plan.chart_m[1] * 1000 + 60:.0f}")  # the chart, its margins, caption
        print(plan.describe())
    else:
        extra = [f"--{n.replace('_', '-')}" for n in _CHART_ONLY if getattr(args, n) is not None]
        if extra:
            raise InputError(f"{' '.join(extra)} only apply with --fill-frame")
        spec, paper = spec_from_args(args), args.paper
    sheet, board_json = write_pattern(spec, args.output, paper=paper, dpi=args.dpi, overwrite=args.force)
    print(f"wrote {sheet} ({spec.describe()}) and {board_json}")
    print(f"print it at 100 % (no 'fit to page'), then check the 100 mm bar; detect with --board {board_json}")
    return 0
