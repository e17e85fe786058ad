"""`python -m zhang_calib export CALIBRATION -o OUT [--format ...]`: hand the lens to another tool.

Reads any calibration we understand (exchange/load.py) and writes one of the formats of
exchange/formats.py. `--fidelity` prints, for every target lens model, how many pixels the conversion
costs (exchange/fidelity.py).
"""
from __future__ import annotations

import argparse

from ..core.options import FIT_OVER
from ..exchange.formats import FORMATS
from .outputs import add_force_argument


def _format_help() -> str:
    rows = [f"{f.name} ({'folder' if f.is_folder else '/'.join(f.suffixes)}): {f.description}" for f in FORMATS.values()]
    return "; ".join(rows)


def add_parser(sub) -> None:
    parser = sub.add_parser(
        "export",
        description="Read a calibration (our .json, OpenCV .yaml/.yml/.json/.xml, our Nuke .nk, a 3DE lens "
        ".txt, a COLMAP folder) and write it in another format. The format follows the output's suffix "
        "where that is unambiguous (.json ours, .yaml/.yml/.xml OpenCV, .nk Nuke, .chan Nuke poses, .txt "
        "summary); otherwise give --format. With --fidelity, print every target lens model with its error "
        "in pixels (RMS / max, over the region the board covered and over the whole frame) and a badge.",
    )
    parser.add_argument("calibration", help="the calibration to read")
    parser.add_argument("-o", "--output", help="the file (or, for colmap, the folder) to write")
    parser.add_argument("--format", choices=list(FORMATS), metavar="FORMAT",
                        help="the output format (default: from -o's suffix). " + _format_help())
    parser.add_argument("--fidelity", action="store_true",
                        help="print the fidelity table of every lens conversion (needs no -o)")
    parser.add_argument("--sensor-mm", type=float, default=36.0,
                        help="sensor / filmback / aperture width for Nuke and 3DE, millimetres (default 36)")
    parser.add_argument("--fit-over", choices=FIT_OVER, default="trusted",
                        help="fit lossy lens models over the region the board covered (default) or the whole frame")
    add_force_argument(parser)
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..core.errors import InputError
    from ..core.files import check_output_folder, check_outputs
    from ..exchange.fidelity import fidelity_table, format_table
    from ..exchange.formats import ExportOptions, export_format, format_from_name, save
    from ..core.validation import check_sensor_mm
    from ..exchange.load import load_any

    check_sensor_mm(args.sensor_mm, "--sensor-mm")
    if not args.output and not args.fidelity:
        raise InputError("give -o OUTPUT to export, or --fidelity to see what each lens conversion loses")
    if args.output:
        row = export_format(args.format or format_from_name(args.output))
        # Every file the export makes, checked before any work; a file of ours vouches for those
        # written with it (a Nuke script's maps carry no mark of their own).
        if row.is_folder:
            check_output_folder(args.output, [(f, k, "the export") for f, k in row.side_files(args.output)],
                                [args.calibration], f"the {row.name} folder", args.force)
        else:
            outputs = [(args.output, row.kind, "the export")]
            outputs += [(f, k, "the export's map") for f, k in row.side_files(args.output)]
            check_outputs(outputs, [args.calibration], args.force, written_with_first=True)
    cal = load_any(args.calibration)
    if args.fidelity:
        print(format_table(fidelity_table(cal, fit_over=args.fit_over)), end="")
    if args.output:
        options = ExportOptions(sensor_mm=args.sensor_mm, fit_over=args.fit_over)
        fmt, written = save(cal, args.output, row.name, options)
        print(f"wrote {', '.join(str(p) for p in written)} ({fmt})")
    return 0
