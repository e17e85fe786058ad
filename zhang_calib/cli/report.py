"""`python -m zhang_calib report RESULT.json -o DIR`: the calibration report as a web page with figures."""
from __future__ import annotations

import argparse

from .rig_options import add_camera_argument


def add_parser(sub) -> None:
    parser = sub.add_parser(
        "report",
        help="write a report page (DIR/index.html): coverage, uncertainty, model choice, residuals, advice",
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
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ..core.io import load_observations
    from ..exchange.load import load_any
    from ..exchange.report import write_report

    cal = load_any(args.calibration, camera=args.camera)
    if args.observations:
        obs = load_observations(args.observations)
        cal.photos = {**obs.photos, **cal.photos}
        args.photos.append(str(Path(args.observations).parent))
    args.photos.append(str(Path(args.calibration).parent))
    index = write_report(cal, args.output, args.photos)
    print(f"wrote {index}")
    return 0
