"""What every command that reads a calibration takes for a rig: `--camera NAME` (one camera of a
calibrate-rig file); and `export`'s rig formats, for a rig given without it (exchange/rig_formats.py)."""
from __future__ import annotations

import argparse


def add_camera_argument(parser: argparse.ArgumentParser, pair: bool = False) -> None:
    """--camera NAME (and, with `pair`, --cameras A,B for the stereo exports of a rig of more than two)."""
    parser.add_argument("--camera", metavar="NAME",
                        help="with a rig file (from calibrate-rig): the camera to read")
    if pair:
        parser.add_argument("--cameras", metavar="A,B",
                            help="with a rig of more than two cameras: the pair the stereo formats hold")


def export_rig(args: argparse.Namespace) -> int:
    """`export RIG.json -o OUT` without --camera: the rig in one of exchange/rig_formats.py's formats."""
    from ..core.errors import InputError
    from ..core.files import check_output_folder, check_outputs
    from ..core.rig.rig_file import load_rig
    from ..exchange.rig_formats import RigExportOptions, output_files, rig_format, rig_format_from_name, save_rig_as

    if args.fidelity:
        raise InputError(f"--fidelity measures one lens: {args.calibration} is a rig, so give --camera NAME")
    if not args.output:
        raise InputError("give -o OUTPUT to export the rig")
    row = rig_format(args.format or rig_format_from_name(args.output))
    rig = load_rig(args.calibration)
    cameras = [n.strip() for n in args.cameras.split(",")] if getattr(args, "cameras", None) else None
    options = RigExportOptions(args.sensor_mm, cameras)
    # Every file the export makes, checked before any is written (core/files.py: check_outputs).
    files = [(path, kind, "the export") for path, kind in output_files(row, rig, args.output, options)]
    if row.is_folder:
        check_output_folder(args.output, files, [args.calibration], f"the {row.name} folder", args.force)
    else:
        check_outputs(files, [args.calibration], args.force)
    fmt, written = save_rig_as(rig, args.output, row.name, options)
    print(f"wrote {', '.join(str(p) for p in written)} ({fmt}, the rig's {len(rig.cameras)} cameras)"
          if fmt in ("json", "nuke", "colmap") else f"wrote {', '.join(str(p) for p in written)} ({fmt})")
    return 0
