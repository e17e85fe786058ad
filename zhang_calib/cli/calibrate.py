"""`python -m zhang_calib calibrate`: observations (or photos) in, a calibration result out."""
from __future__ import annotations

import argparse
from pathlib import Path

from ..core.solve.stages import CLOSED_FORM_START
from ..core.solve.calibrate import calibrate
from ..core.lens.distortion import FISHEYE, MODELS, family
from ..core.errors import InputError
from ..core.io import OBSERVATIONS_FORMAT, load_observations, save_calibration, save_observations
from ..core.files import check_output
from ..core.options import AUTO, DEFAULT_OUTLIER_SIGMA, DEFAULTS, ROBUST_LOSSES, CalibrationOptions, parse_fixed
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
    p.add_argument("--one-camera", action="store_true",
                   help="the photos are of one camera, whatever their folders' names or sizes say (else photos that "
                   "look like two cameras' are refused: calibrate those with calibrate-rig)")
    p.set_defaults(run=run)


def add_calibration_arguments(p: argparse.ArgumentParser) -> None:
    """The model options, shared by every command that calibrates (calibrate, blend, Blender batch)."""
    g = p.add_argument_group("model")
    g.add_argument("--model", default=DEFAULTS.model, choices=[AUTO, *MODELS],
                   help=f"distortion model (default: {DEFAULTS.model}, the simplest the photos support, by "
                   "cross-validation over the photos; the summary prints the table)")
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
    g.add_argument("--outlier-sigma", type=float,
                   help=f"drop points beyond this many sigma (default {DEFAULT_OUTLIER_SIGMA:g} with --robust)")
    g.add_argument("--trust-px", type=float, default=DEFAULTS.trust_px, metavar="PX",
                   help=f"a pixel whose lens is known worse than this is not trusted (default {DEFAULTS.trust_px:g} px; "
                   "docs/theory.md)")


def options_from_args(args: argparse.Namespace) -> CalibrationOptions:
    """The CalibrationOptions the model options describe (checked), the only options path of the CLI."""
    options = CalibrationOptions(
        model=args.model,
        free_skew=args.free_skew,
        fix_aspect=args.fix_aspect,
        fix_principal_point=args.fix_principal_point,
        fixed=parse_fixed(args.fix),
        robust=args.robust,
        outlier_sigma=args.outlier_sigma,
        trust_px=args.trust_px,
    )
    options.check()
    return options


CALIBRATION_KIND = "a zhang_calib.calibration/1 file"
OBSERVATIONS_KIND = f"a {OBSERVATIONS_FORMAT} file"
#: Options that only mean something when photos are detected.
DETECTION_OPTIONS = ("pattern", "board", "cols", "rows", "squares_x", "squares_y", "square", "marker",
                     "dictionary", "legacy", "debug_dir", "cache_dir", "observations_out")


def observations_from_inputs(args: argparse.Namespace, options: CalibrationOptions | None = None):
    """One observations JSON, or detect on photos and folders (or a clip, its frames chosen for
    `options`). Prints the per-photo table.

    Raises:
        InputError: several observations files, or detection options given with an observations file
            (they would be ignored).
    """
    inputs = [Path(i) for i in args.inputs]
    files = [p for p in inputs if p.suffix.lower() == ".json"]
    if files:
        if len(inputs) > 1:
            raise InputError(f"give one observations file alone (or photos): got {len(inputs)} inputs, "
                             f"{len(files)} of them .json")
        given = [f"--{name.replace('_', '-')}" for name in DETECTION_OPTIONS if getattr(args, name, None) not in (None, False)]
        if given:
            verb = "applies" if len(given) == 1 else "apply"
            raise InputError(f"{' '.join(given)} only {verb} to detecting photos; {inputs[0]} holds detections already")
        return load_observations(inputs[0])
    report = detect_from_args(args, inputs, options)
    if getattr(args, "observations_out", None):
        save_observations(report.observations, args.observations_out)
    return report.observations


def run(args: argparse.Namespace) -> int:
    options = options_from_args(args)
    # Checked before any work: an output may not be an input, another output, or a file of another kind.
    check_output(args.output, CALIBRATION_KIND, args.inputs, [args.observations_out], "the calibration")
    if args.observations_out:
        check_output(args.observations_out, OBSERVATIONS_KIND, args.inputs, [], "--observations-out")
    from ..core.rig import two_cameras
    from ..core.trust.model_choice import candidate_options

    if not args.one_camera:
        two_cameras.check_names(args.inputs)
    obs = observations_from_inputs(args, options)
    from ..detect.batch import check_workers

    cal = calibrate(obs, options, workers=check_workers(getattr(args, "workers", None)))
    if not args.one_camera:
        one_model = candidate_options(options, cal.model)
        warning = two_cameras.split_warning(obs, cal, lambda subset: calibrate(subset, one_model, workers=1))
        if warning:
            cal.warnings.append(warning)
    save_calibration(cal, args.output)
    print_result(cal)
    print(f"wrote {args.output}")
    if args.debug_dir:
        write_residual_pictures(cal, args.debug_dir)
    return 0


def write_residual_pictures(cal, folder) -> None:
    """Beside detection's debug pictures: each view's reprojection and magnified residual vectors over
    its photo, `<view>.residuals.jpg`."""
    import cv2

    from ..core.files import write_bytes
    from ..detect import read_image
    from ..exchange.figures import residual_figure
    from ..exchange.report import find_photo

    folder = Path(folder)
    for i, view in enumerate(cal.views):
        path = find_photo(cal, view.name, [])
        photo = read_image(path) if path is not None else None
        ok, encoded = cv2.imencode(".jpg", residual_figure(cal, i, photo), [cv2.IMWRITE_JPEG_QUALITY, 90])
        if ok:
            write_bytes(folder / (view.name.replace("/", "_") + ".residuals.jpg"), encoded.tobytes())
    print(f"wrote {len(cal.views)} residual pictures to {folder}")


def print_result(cal) -> None:
    """The summary with std devs, and what the nonlinear refinement changed from the closed form; the
    warnings go to stderr, once, where scripts and logs look for them."""
    import sys

    from ..exchange.summary import summary_text

    print(summary_text(cal, warnings=False), end="")
    for warning in cal.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    K0 = cal.closed_form["K"]
    start = cal.closed_form.get("start", CLOSED_FORM_START)
    if start == CLOSED_FORM_START or family(cal.model) == FISHEYE:
        print(f"{start} -> refined:")
    else:  # the polynomial's own closed form found no camera (core/solve/stages.py: _closed_form)
        print(f"{start} (the boards are too bent for Zhang's closed form: a strong distortion) -> refined:")
    for name, before, after in (
        ("fx", K0[0, 0], cal.fx), ("fy", K0[1, 1], cal.fy), ("cx", K0[0, 2], cal.cx), ("cy", K0[1, 2], cal.cy)
    ):
        print(f"  {name:<4} {before:12.4f} -> {after:12.4f}")
    for name, value in cal.distortion.items():
        print(f"  {name:<4} {cal.closed_form['distortion'].get(name, 0.0):12.6f} -> {value:12.6f}")
    print(f"refinement: {cal.iterations} iterations, {cal.termination}")
