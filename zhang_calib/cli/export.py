"""`python -m zhang_calib export CALIBRATION -o OUT [--format ...]`: hand the lens to another tool.

Reads any calibration we understand (exchange/load.py) and writes one of the formats of
exchange/formats.py. `--fidelity` prints, for every target lens model, how many pixels the conversion
costs (exchange/fidelity.py).
"""
from __future__ import annotations

import argparse

from ..core.options import FIT_OVER
from ..exchange.formats import FORMATS
from ..exchange.rig_formats import RIG_FORMATS
from .outputs import add_force_argument
from .rig_options import add_camera_argument


def _format_help() -> str:
    rows = [f"{f.name} ({'folder' if f.is_folder else '/'.join(f.suffixes)}): {f.description}" for f in FORMATS.values()]
    return "; ".join(rows)


def add_parser(sub) -> None:
    parser = sub.add_parser(
        "export",
        description="Read a calibration (our .json, OpenCV .yaml/.yml/.json/.xml, our Nuke .nk, a 3DE lens "
        ".txt, a COLMAP folder) and write it in another format. The format follows the output's name "
        "where that is unambiguous (.json ours, .yaml/.yml/.xml OpenCV, .nk Nuke, .chan Nuke poses, a name "
        "ending in / a COLMAP folder); a .txt is a 3DE lens or a summary: give --format. With --fidelity, print every target lens model with its error "
        "in pixels (RMS / max, over the region the board covered and over the whole frame) and a badge.",
    )
    parser.add_argument("calibration", help="the calibration to read")
    parser.add_argument("-o", "--output", help="the file (or, for colmap, the folder) to write")
    parser.add_argument("--format", choices=list(dict.fromkeys([*FORMATS, *RIG_FORMATS])), metavar="FORMAT",
                        help="the output format (default: from -o's name). " + _format_help() + ". A rig file "
                        "(calibrate-rig's) without --camera exports as a rig: " + ", ".join(RIG_FORMATS))
    parser.add_argument("--fidelity", action="store_true",
                        help="print the fidelity table of every lens conversion (needs no -o)")
    parser.add_argument("--sensor-mm", type=float, default=36.0,
                        help="sensor / filmback / aperture width for Nuke and 3DE, millimetres (default 36)")
    parser.add_argument("--fit-over", choices=FIT_OVER, default="trusted",
                        help="fit lossy lens models over the region the board covered (default) or the whole frame")
    add_camera_argument(parser, pair=True)
    parser.add_argument(
        "--fov", type=float, metavar="DEGREES",
        help="for the Nuke script (as stmap --fov): its ST maps hold the plate out to this field of view, "
        "what a fisheye needs (no rectilinear image holds 180 degrees); plate pixels beyond it are left out")
    add_force_argument(parser)
    parser.set_defaults(run=run)


def lens_warning(cal, conversion, fmt: str) -> str | None:
    """The warning for a file whose lens misses ours by more than the trust threshold, or None."""
    from ..exchange.fidelity import trust_threshold

    threshold = trust_threshold(cal)
    if conversion.holds(threshold):
        return None
    where = "over the frame" if conversion.trusted is None else "where the calibration is trusted"
    judged = conversion.judged
    said = (f"the {conversion.label} lens in this {fmt} export is off by up to {judged.worst:.3g} px "
            f"(RMS {judged.rms:.3g} px) {where}, more than the {threshold:g} px the lens is trusted to")
    if conversion.judged_reach < 0.999:
        said += (f"; and {100 * (1 - conversion.judged_reach):.0f}% of that region sees more than 75 degrees from "
                 "the axis, which it does not hold")
    return said


def _holds(cal, name: str, region, fit_over: str) -> bool:
    """Whether the `name` target holds the lens within its trust threshold (False where it cannot be fitted)."""
    from ..core.errors import CalibrationError
    from ..exchange.fidelity import convert

    try:
        return lens_warning(cal, convert(cal, name, region, fit_over=fit_over), name) is None
    except CalibrationError:
        return False


def run(args: argparse.Namespace) -> int:
    import sys

    from ..core.errors import InputError
    from ..core.files import check_output_folder, check_outputs
    from ..core.validation import check_sensor_mm
    from ..exchange.fidelity import convert, fidelity_table, format_table
    from ..exchange.formats import ExportOptions, export_format, format_from_name, save
    from ..exchange.load import load_any

    check_sensor_mm(args.sensor_mm, "--sensor-mm")
    from ..core.rig.rig_file import is_rig_file
    from .rig_options import export_rig

    if args.camera is None and is_rig_file(args.calibration):
        return export_rig(args)
    if not args.output and not args.fidelity:
        raise InputError("give -o OUTPUT to export, or --fidelity to see what each lens conversion loses")
    row = None
    if args.output:  # the format and the output are checked before any work
        row = export_format(args.format or format_from_name(args.output))
        if args.fov is not None and row.name != "nuke":
            raise InputError(f"--fov sets the Nuke script's ST maps; the {row.name} format has none")
        # Every file the export makes, checked before any work; a file of ours vouches for those
        # written with it (a Nuke script's maps carry no mark of their own).
        if row.is_folder:
            check_output_folder(args.output, [(f, k, "the export") for f, k in row.side_files(args.output)],
                                [args.calibration], f"the {row.name} folder", args.force)
        else:
            outputs = [(args.output, row.kind, "the export")]
            outputs += [(f, k, "the export's map") for f, k in row.side_files(args.output)]
            check_outputs(outputs, [args.calibration], args.force, written_with_first=True)
    cal = load_any(args.calibration, camera=args.camera)
    if args.fidelity:
        print(format_table(fidelity_table(cal, fit_over=args.fit_over)), end="")
    if row is not None:
        options = ExportOptions(sensor_mm=args.sensor_mm, fit_over=args.fit_over, fov=args.fov)
        fmt, written = save(cal, args.output, row.name, options)
        print(f"wrote {', '.join(str(p) for p in written)} ({fmt})")
        if row.lens is not None:
            warning = lens_warning(cal, convert(cal, row.lens, options.region, fit_over=args.fit_over), fmt)
            if warning and fmt == "nuke":
                warning += "; its LensDistortion node is written disabled: the ST maps are exact"
            elif warning and fmt.startswith("3de-"):
                from ..exchange.tde import TDE_ANAMORPHIC

                better = ["3de-anamorphic4"] if cal.model in TDE_ANAMORPHIC else [
                    n for n in ("3de-fisheye8", "3de-radial4", "3de-classic")
                    if n != fmt and _holds(cal, n, options.region, args.fit_over)]
                warning += (f"; --format {better[0]} holds it" if better else
                            "; no 3DE model here holds it: use the ST maps (stmap, or export to Nuke)")
            if warning:
                print(f"warning: {warning}", file=sys.stderr)
    return 0
