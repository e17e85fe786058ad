"""`python -m zhang_calib stmap RESULT --direction undistort|redistort [--overscan auto|1.1] -o map.exr`."""
from __future__ import annotations

import argparse
import sys

from ..core.errors import InputError
from ..core.files import check_outputs
from ..core.tools.map_limits import MAX_MAP_MEGAPIXELS
from ..core.tools.stmap import DIRECTIONS
from .outputs import add_force_argument
from .rig_options import add_camera_argument


def add_parser(sub) -> None:
    parser = sub.add_parser(
        "stmap",
        description="Write an ST map from a calibration: R = x/W, G = y/H with y from the bottom, at pixel "
        "centres (docs/stmaps.md). 'undistort' straightens the plate; 'redistort' distorts an undistorted "
        "(overscanned) CG render back onto the plate.",
    )
    parser.add_argument("calibration", help="our calibration .json, or an OpenCV .yaml/.yml/.json/.xml")
    parser.add_argument("--direction", required=True, choices=DIRECTIONS)
    parser.add_argument(
        "--overscan",
        default="1",
        help="'auto' (what the distortion needs to keep the whole plate) or a factor >= 1 (default 1: none)",
    )
    parser.add_argument(
        "--fov", type=float, metavar="DEGREES",
        help="for lenses a rectilinear image cannot hold (fisheyes near or past 180 degrees): the "
        "undistorted image holds the plate out to this field of view (DEGREES/2 from the axis), overscanned "
        "to keep the plate's focal length; plate pixels beyond it are left out. Replaces --overscan",
    )
    parser.add_argument("-o", "--output", required=True, help="the .exr to write")
    parser.add_argument("--trust-px", type=float, metavar="PX",
                        help="judge the trusted region at this std instead of the calibration's own threshold")
    parser.add_argument("--max-megapixels", type=float, default=MAX_MAP_MEGAPIXELS,
                        help=f"refuse a map larger than this (default {MAX_MAP_MEGAPIXELS:g}), before computing it")
    add_camera_argument(parser)
    add_force_argument(parser)
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    # Imported here, not at the top, so the parser loads neither OpenCV nor scipy (cli/__init__.py).
    from ..core.lens.distortion import FISHEYE, family
    from ..core.tools.map_limits import check_map_size
    from ..core.tools.overscan import fold_inside_frame, fov_camera
    from ..core.tools.stmap import build_stmap
    from ..core.trust.quality import map_trust, untrusted_corners_sentence
    from ..core.trust.trust_lines import field_of_view_sentences
    from ..exchange.exr import write_exr
    from ..exchange.load import load_any

    check_outputs([(args.output, "an OpenEXR image", "the ST map")], [args.calibration], args.force)
    if args.trust_px is not None and not args.trust_px > 0:
        raise InputError(f"--trust-px must be a positive number of pixels, not {args.trust_px:g}")
    if args.fov is not None and args.overscan != "1":
        raise InputError("give --fov or --overscan, not both: --fov chooses the overscan for that field of view")
    cal = load_any(args.calibration, camera=args.camera)
    camera = fov_camera(cal, args.fov) if args.fov is not None else args.overscan
    fold = fold_inside_frame(cal) if camera == "auto" else None
    if fold:
        coefficients = ", ".join(f"{name} = {value:g}" for name, value in cal.distortion.items())
        raise InputError(f"--overscan auto: no overscan keeps this plate whole, because the lens ({coefficients}) "
                         f"folds back {fold}; check the coefficients, or give a factor (--overscan 1) for a map "
                         "of the part inside the fold")
    check_map_size(cal, camera, args.max_megapixels)
    stmap = build_stmap(cal, args.direction, camera)
    write_exr(args.output, stmap.rgba())
    cam = stmap.camera
    trusted = map_trust(cal, stmap, args.trust_px)
    threshold = args.trust_px if args.trust_px is not None else (cal.quality or {}).get("trusted", {}).get("threshold_px")
    trust = "" if trusted is None else f"; trusted {100 * trusted.mean():.1f}% (the lens known to " \
        f"{threshold:g} px, with data nearby)"
    if cam.fov_deg is not None or family(cal.model) == FISHEYE:
        held = f"holds {cam.fov_deg:g} degrees of the lens" if cam.fov_deg is not None else "holds part of the lens"
        print(f"{'; '.join(field_of_view_sentences(cal))}; the rectilinear image {held}, so "
              f"{100 * (1 - stmap.valid_fraction):.1f}% of the {args.direction} map is left out"
              + ("" if cam.fov_deg is not None else "; choose what it holds with --fov"))
    print(
        f"wrote {args.output}: {args.direction} map {stmap.output_size[0]}x{stmap.output_size[1]}, "
        f"source {stmap.source_size[0]}x{stmap.source_size[1]}; the model is one-to-one on "
        f"{100 * stmap.valid_fraction:.2f}% of pixels{trust}"
    )
    corners = untrusted_corners_sentence(cal, args.trust_px)
    if corners:
        print(f"warning: {corners}", file=sys.stderr)
        print(f"  untrusted: {corners}")
    if trusted is None:
        print("  (no quality figures in this calibration: nothing says where the lens is known; calibrate "
              "again with this version to get them)")
    if cam.size != cam.plate_size:
        print(
            f"overscan {cam.factor:.4f}: render at {cam.size[0]}x{cam.size[1]}, sensor scaled by "
            f"{cam.scale_x:.6f} (horizontal fit) or {cam.scale_y:.6f} (vertical fit), lens kept, shift "
            f"divided by the same factor"
        )
    return 0
