"""`python -m zhang_calib report RESULT.json -o DIR`: the calibration report as a web page with figures."""
from __future__ import annotations

import argparse

from .outputs import add_force_argument
from .rig_options import add_camera_argument


def add_parser(sub) -> None:
    parser = sub.add_parser(
        "report",
        description="Write DIR/index.html with PNG figures: where the board's corners fell and where the lens "
        "is trusted, the projection uncertainty across the frame, the model-choice table, the per-view RMS, "
        "the residual histogram, each view's residual vectors over its photo, and what to shoot next.",
    )
    parser.add_argument("calibration", help="our calibration .json (or a .blend's stored result)")
    parser.add_argument("-o", "--output", required=True, metavar="DIR", help="the folder to write (made if missing)")
    parser.add_argument("--observations", metavar="OBS.json",
                        help="the observations the calibration came from: their photo paths help find the photos")
    parser.add_argument("--photos", action="append", default=[], metavar="FOLDER",
                        help="a folder to look for the views' photos in, by name (repeatable)")
    add_camera_argument(parser)
    add_force_argument(parser)
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ..core.files import check_output_folder
    from ..core.io import load_observations
    from ..exchange.load import load_any
    from ..exchange.report import report_files, write_report

    cal = load_any(args.calibration, camera=args.camera)
    inputs = [args.calibration] + ([args.observations] if args.observations else [])
    check_output_folder(args.output, [(f, k, "the report") for f, k in report_files(cal, args.output)], inputs,
                        "the report folder", args.force)
    if args.observations:
        obs = load_observations(args.observations)
        cal.photos = {**obs.photos, **cal.photos}
        args.photos.append(str(Path(args.observations).parent))
    args.photos.append(str(Path(args.calibration).parent))
    index = write_report(cal, args.output, args.photos)
    print(f"wrote {index}")
    return 0
