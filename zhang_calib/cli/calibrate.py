"""`python -m zhang_calib calibrate`: observations (or photos) in, a calibration result out."""
from __future__ import annotations

import argparse
import math
import os
from dataclasses import replace
from pathlib import Path

# Only what the parser needs: the solver and its scipy load inside run (cli/__init__.py).
from ..core.lens.distortion import MODELS
from ..core.errors import InputError
from ..core.io import OBSERVATIONS_FORMAT
from ..core.files import check_outputs
from ..core.options import AUTO, DEFAULT_OUTLIER_SIGMA, DEFAULTS, ROBUST_LOSSES, CalibrationOptions, parse_fixed
from ..core.validation import check_sensor_mm
from . import cycle_collector_paused
from .detect import add_detection_arguments, detect_from_args
from .outputs import add_force_argument
from .pattern_options import add_pattern_arguments


def add_parser(sub) -> None:
    p = sub.add_parser(
        "calibrate",
        description="Calibrate a camera with Zhang's method. Give one observations JSON "
        f"({OBSERVATIONS_FORMAT}, from `detect`), or photos and folders, or a video or image sequence, with "
        "the pattern options to detect and calibrate in one go.",
    )
    p.add_argument("inputs", nargs="+", metavar="OBS.json | PHOTOS_OR_FOLDERS | CLIP")
    p.add_argument("-o", "--output", required=True, metavar="RESULT.json", help="where to write the result")
    add_calibration_arguments(p, grid=True)
    add_pattern_arguments(p)
    add_detection_arguments(p)
    p.add_argument("--observations-out", metavar="OBS.json", help="with photos: also save the detections")
    p.add_argument("--one-camera", action="store_true",
                   help="the photos are of one camera, whatever their folders' names or sizes say (else photos that "
                   "look like two cameras' are refused: calibrate those with calibrate-rig)")
    add_force_argument(p)
    p.set_defaults(run=run)


def add_calibration_arguments(p: argparse.ArgumentParser, grid: bool = False) -> None:
    """The model options, shared by every command that calibrates (calibrate, calibrate-rig, blend, library
    build); with `grid`, the lens grid's too (calibrate alone: it turns --focal-mm into pixels and reads the
    photos' EXIF focal length, `calibrate_with_focal`)."""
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
    g.add_argument("--board-warp", action="store_true",
                   help="estimate the board's bow along each axis with the lens (reported in mm); without it, "
                   "a bow that matters is only warned about")
    g.add_argument("--unweighted", action="store_true",
                   help="weigh every point alike, not by the precision detection estimated for each corner")
    g.add_argument("--no-split-half", dest="split_half", action="store_false",
                   help="skip the repeatability check (the even and the odd photos calibrated apart and "
                   "compared with the stated uncertainty; it costs about one more fit)")
    if not grid:
        return
    grid = p.add_argument_group("lens grid (docs/lens-grid.md)")
    grid.add_argument("--grid", action="store_true",
                      help="the photos are a lens grid: straight-on shots of a chart filling the frame (and perhaps "
                      "one tilted shot); the focal length comes from --focal-mm/--focal-px, the photos' EXIF, or "
                      "the tilted shot")
    grid.add_argument("--focal-mm", type=float, metavar="F", help="with --grid: the lens's focal length, mm")
    grid.add_argument("--sensor-mm", type=float, metavar="S",
                      help="with --focal-mm: the width of the sensor area the image covers, mm")
    grid.add_argument("--focal-px", type=float, metavar="F", help="with --grid: the focal length in pixels (fy)")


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
        grid=getattr(args, "grid", False),
        focal_px=getattr(args, "focal_px", None),
        focal_source=f"--focal-px {args.focal_px:g}" if getattr(args, "focal_px", None) is not None else None,
        weigh_points=not getattr(args, "unweighted", False),
        board_warp=getattr(args, "board_warp", False),
        split_half=getattr(args, "split_half", True),
    )
    _check_focal_flags(args)
    options.check()
    return options


def _check_focal_flags(args: argparse.Namespace) -> None:
    focal_mm, sensor_mm = getattr(args, "focal_mm", None), getattr(args, "sensor_mm", None)
    if focal_mm is not None or sensor_mm is not None:
        if not getattr(args, "grid", False):
            raise InputError("--focal-mm and --sensor-mm go with --grid; for boards, hold the focal length with "
                             "--fix fx=F --fix fy=F (pixels)")
        if getattr(args, "focal_px", None) is not None:
            raise InputError("give the focal length once: --focal-mm with --sensor-mm, or --focal-px")
        if focal_mm is None or sensor_mm is None:
            raise InputError("--focal-mm needs --sensor-mm (the width of the sensor area the image covers, mm), "
                             "and the other way round")
        if not (focal_mm > 0 and math.isfinite(focal_mm)):
            raise InputError(f"the focal length must be a positive number of millimetres, not {focal_mm:g}")
        check_sensor_mm(sensor_mm, "--sensor-mm")


def focal_for_grid(options: CalibrationOptions, args: argparse.Namespace, obs) -> CalibrationOptions:
    """With --grid: the focal length of --focal-mm and --sensor-mm in pixels (square photosites: the image's
    width over the sensor's), or --focal-px as given; else the options unchanged (the photos' EXIF or a
    tilted shot give it: `calibrate_with_focal`)."""
    focal_mm = getattr(args, "focal_mm", None)
    if not options.grid or focal_mm is None:
        return options
    sensor_mm = args.sensor_mm
    return replace(options, focal_px=focal_mm * obs.image_size[0] / sensor_mm,
                   focal_source=f"--focal-mm {focal_mm:g} with --sensor-mm {sensor_mm:g}")


def _exif_focal(obs) -> tuple[float, str] | None:
    """The first EXIF focal length among the photos the views were detected in, in pixels, and its source."""
    from ..detect.lens_settings import exif_focal_px

    for name, photo in obs.photos.items():
        try:
            found = exif_focal_px(Path(photo).read_bytes(), obs.image_size)
        except OSError:
            continue
        if found is not None:
            return found[0], f"{found[1]} ({Path(photo).name})"
    return None


def calibrate_with_focal(obs, options: CalibrationOptions, workers: int = 1):
    """calibrate(); for a grid without a focal length given, the photos' EXIF focal length when no tilted
    shot measures it (one photo, or only straight-on ones)."""
    from ..core.errors import NotEnoughDataError
    from ..core.solve.calibrate import calibrate
    from ..core.solve.grid import MISSING_FOCAL

    if not options.grid or options.focal_px is not None:
        return calibrate(obs, options, workers=workers)
    exif = _exif_focal(obs)
    if exif is None:
        return calibrate(obs, options, workers=workers)
    with_exif = replace(options, focal_px=exif[0], focal_source=exif[1])
    if len(obs.views) == 1:
        return calibrate(obs, with_exif, workers=workers)
    try:
        return calibrate(obs, options, workers=workers)
    except NotEnoughDataError as error:
        if not str(error).startswith(MISSING_FOCAL):
            raise
        return calibrate(obs, with_exif, workers=workers)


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
        from ..core.io import load_observations

        return load_observations(inputs[0])
    report = detect_from_args(args, inputs, options)
    if getattr(args, "observations_out", None):
        from ..core.io import save_observations

        save_observations(report.observations, args.observations_out)
    return report.observations


def run(args: argparse.Namespace) -> int:
    options = options_from_args(args)
    # Checked before any work: an output may not be an input, another output, or a file not ours.
    check_outputs([(args.output, CALIBRATION_KIND, "the calibration"),
                   (args.observations_out, OBSERVATIONS_KIND, "--observations-out")], args.inputs, args.force)
    from ..core.rig import two_cameras

    if not args.one_camera:
        two_cameras.check_names(args.inputs)
    given = all(Path(i).suffix.lower() == ".json" for i in args.inputs)  # no detection to run first
    with cycle_collector_paused(given):
        obs = observations_from_inputs(args, options)
    with cycle_collector_paused():
        return _calibrate_and_write(args, options, obs)


def _calibrate_and_write(args: argparse.Namespace, options: CalibrationOptions, obs) -> int:
    from ..core.io import save_calibration
    from ..core.rig import two_cameras
    from ..core.trust.candidate_fits import candidate_options

    workers = getattr(args, "workers", None)
    if workers is None:
        workers = os.cpu_count() or 1  # detect.batch.check_workers(None), without importing detection
    else:
        from ..detect.batch import check_workers

        workers = check_workers(workers)
    options = focal_for_grid(options, args, obs)
    cal = calibrate_with_focal(obs, options, workers)
    if not args.one_camera:
        one_model = candidate_options(options, cal.model)
        warning = two_cameras.split_warning(obs, cal, lambda subset: calibrate_with_focal(subset, one_model))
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

    from ..core.lens.distortion import FISHEYE, family
    from ..core.solve.grid import GRID_START
    from ..core.solve.stages import CLOSED_FORM_START
    from ..exchange.summary import summary_text

    print(summary_text(cal, warnings=False), end="")
    for warning in cal.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    K0 = cal.closed_form["K"]
    start = cal.closed_form.get("start", CLOSED_FORM_START)
    if start in (CLOSED_FORM_START, GRID_START) or family(cal.model) == FISHEYE:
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
