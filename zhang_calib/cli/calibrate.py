"""`python -m zhang_calib calibrate`: observations (or photos) in, a calibration result out."""
from __future__ import annotations

import argparse
from pathlib import Path

from ..core.calibrate import ROBUST_LOSSES, CalibrationOptions, calibrate, parse_fixed
from ..core.distortion import MODELS
from ..core.io import OBSERVATIONS_FORMAT, load_observations, save_calibration, save_observations
from .detect import add_detection_arguments, detect_from_args
from .pattern_options import add_pattern_arguments


def add_parser(sub) -> None:
    p = sub.add_parser(
        "calibrate",
        help="calibrate from an observations file or from photos",
        description="Calibrate a camera with Zhang's method. Give one observations JSON "
        f"({OBSERVATIONS_FORMAT}, from `detect`), or photos and folders, or a video or image sequence, with "
        "the pattern options to detect and calibrate in one go.",
    )
    p.add_argument("inputs", nargs="+", metavar="OBS.json | PHOTOS_OR_FOLDERS | CLIP")
    p.add_argument("-o", "--output", required=True, metavar="RESULT.json", help="where to write the result")
    add_calibration_arguments(p)
    add_pattern_arguments(p)
    add_detection_arguments(p)
    p.add_argument("--observations-out", metavar="OBS.json", help="with photos: also save the detections")
    p.set_defaults(run=run)


def add_calibration_arguments(p: argparse.ArgumentParser) -> None:
    """The model options, shared by every command that calibrates (calibrate, blend, Blender batch)."""
    g = p.add_argument_group("model")
    g.add_argument("--model", default="brown", choices=list(MODELS), help="distortion model (default: brown)")
    g.add_argument("--free-skew", action="store_true", help="estimate the skew (Blender cannot show it)")
    g.add_argument("--fix-aspect", action="store_true", help="hold fx = fy")
    g.add_argument("--fix-principal-point", action="store_true", help="hold (cx, cy) at the image centre")
    g.add_argument(
        "--fix", action="append", default=[], metavar="NAME=VALUE",
        help="hold a parameter at a value, e.g. --fix k3=0 (repeatable)",
    )
    g.add_argument(
        "--robust", nargs="?", const="huber", choices=ROBUST_LOSSES,
        help="robust loss (default huber) and outlier rejection at --outlier-sigma",
    )
    g.add_argument("--outlier-sigma", type=float, help="drop points beyond this many sigma (default 4 with --robust)")


def options_from_args(args: argparse.Namespace) -> CalibrationOptions:
    fixed = parse_fixed(args.fix)
    outlier_sigma = args.outlier_sigma if args.outlier_sigma is not None else (4.0 if args.robust else None)
    return CalibrationOptions(
        model=args.model,
        free_skew=args.free_skew,
        fix_aspect=args.fix_aspect,
        fix_principal_point=args.fix_principal_point,
        fixed=fixed,
        robust=args.robust,
        outlier_sigma=outlier_sigma,
    )


def observations_from_inputs(args: argparse.Namespace, options: CalibrationOptions | None = None):
    """One observations JSON, or detect on photos and folders (or a clip, its frames chosen for
    `options`). Prints the per-photo table."""
    inputs = [Path(i) for i in args.inputs]
    if len(inputs) == 1 and inputs[0].suffix.lower() == ".json":
        return load_observations(inputs[0])
    report = detect_from_args(args, inputs, options)
    if getattr(args, "observations_out", None):
        save_observations(report.observations, args.observations_out)
    return report.observations


def run(args: argparse.Namespace) -> int:
    options = options_from_args(args)
    obs = observations_from_inputs(args, options)
    cal = calibrate(obs, options)
    save_calibration(cal, args.output)
    print_result(cal)
    print(f"wrote {args.output}")
    return 0


def print_result(cal) -> None:
    """The summary with std devs, and what the nonlinear refinement changed from the closed form."""
    from ..exchange.summary import summary_text

    print(summary_text(cal), end="")
    K0 = cal.closed_form["K"]
    print("closed form -> refined:")
    for name, before, after in (
        ("fx", K0[0, 0], cal.fx), ("fy", K0[1, 1], cal.fy), ("cx", K0[0, 2], cal.cx), ("cy", K0[1, 2], cal.cy)
    ):
        print(f"  {name:<4} {before:12.4f} -> {after:12.4f}")
    for name, value in cal.distortion.items():
        print(f"  {name:<4} {cal.closed_form['distortion'].get(name, 0.0):12.6f} -> {value:12.6f}")
    print(f"refinement: {cal.iterations} iterations, {cal.termination}")
