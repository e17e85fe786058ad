"""`python -m zhang_calib calibrate-rig LEFT RIGHT ... --pattern ... -o rig.json`: cameras fixed to each
other, calibrated together (docs/rigs.md)."""
from __future__ import annotations

import argparse
from pathlib import Path

from .calibrate import add_calibration_arguments
from .detect import add_detection_arguments
from .outputs import add_force_argument
from .pattern_options import add_pattern_arguments

#: The pairing rules (core/rig/pairing.py), repeated here so --help loads no solver.
PAIR_RULES = ("number", "stem", "timestamp")


def add_parser(sub) -> None:
    p = sub.add_parser(
        "calibrate-rig",
        description="Calibrate a rig: one folder of photos, one video or image sequence, or one observations "
        "JSON per camera, the reference camera first. Each camera is calibrated alone, then all together: every "
        "camera's lens and its pose relative to the reference, with standard deviations, the per-camera RMS and "
        "each pair's epipolar error. The views of one instant pair up by --pair: 'number' (left07.jpg with "
        "right07.jpg, or a clip's frame numbers), 'stem' (the same file name), or 'timestamp' (a time in "
        "nanoseconds in the file name, within --max-offset-ms). A camera need not see the board at every instant: "
        "cameras are chained through the instants they share. Writes a zhang_calib.rig/1 file; every command "
        "that reads a calibration reads one of its cameras with --camera NAME.",
    )
    p.add_argument("inputs", nargs="+", metavar="CAMERA_INPUT",
                   help="per camera: a folder of photos, a video or image sequence, or an observations .json")
    p.add_argument("-o", "--output", required=True, metavar="RIG.json", help="where to write the rig")
    p.add_argument("--names", metavar="NAME,NAME,...",
                   help="the cameras' names, in input order (default: each folder's or file's name)")
    p.add_argument("--pair", choices=PAIR_RULES, default="number",
                   help="how views pair into instants (default: number)")
    p.add_argument("--max-offset-ms", type=float, default=5.0, metavar="MS",
                   help="--pair timestamp: views this close are one instant (default 5 ms)")
    p.add_argument("--camera-model", action="append", default=[], metavar="NAME=MODEL",
                   help="a model for one camera, e.g. --camera-model right=fisheye (repeatable; the others take --model)")
    add_calibration_arguments(p)
    add_pattern_arguments(p)
    add_detection_arguments(p)
    add_force_argument(p)
    p.set_defaults(run=run)


def camera_name(path: str) -> str:
    """A camera's default name: its folder's, or its file's stem (a sequence pattern: its folder's)."""
    p = Path(path)
    if p.is_dir():
        return p.resolve().name
    if any(c in p.name for c in "#%"):
        return p.resolve().parent.name
    return p.stem


def camera_names(args: argparse.Namespace) -> list[str]:
    from ..core.errors import InputError

    if args.names:
        names = [n.strip() for n in args.names.split(",")]
        if len(names) != len(args.inputs) or not all(names):
            raise InputError(f"--names gives {len(names)} name(s) for {len(args.inputs)} cameras; give one per input, "
                             "comma-separated")
    else:
        names = [camera_name(p) for p in args.inputs]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise InputError(f"two cameras would be called {twice[0]!r}; name them with --names left,right")
    return names


def camera_options(args: argparse.Namespace, names: list[str], options):
    """One CalibrationOptions per camera: --model's, or --camera-model's for the cameras it names."""
    from dataclasses import replace

    from ..core.errors import InputError
    from ..core.lens.distortion import MODELS
    from ..core.options import AUTO

    chosen = {}
    for item in args.camera_model:
        name, sep, model = item.partition("=")
        name, model = name.strip(), model.strip()
        if not sep or name not in names:
            raise InputError(f"--camera-model takes NAME=MODEL with NAME one of {', '.join(names)}; got {item!r}")
        if model not in (AUTO, *MODELS):
            raise InputError(f"--camera-model {item}: unknown model {model!r}; choose {AUTO}, {', '.join(MODELS)}")
        chosen[name] = model
    per_camera = []
    for name in names:
        opts = replace(options, model=chosen.get(name, options.model), fixed=dict(options.fixed))
        opts.check()
        per_camera.append(opts)
    return per_camera


def _needs_detection(path: str) -> bool:
    return Path(path).suffix.lower() != ".json"


def observations_of(args: argparse.Namespace, name: str, path: str, options):
    """The camera's observations: its observations file, or detection on its photos or clip."""
    from ..core.errors import InputError
    from ..core.files import read_json
    from ..core.io import OBSERVATIONS_FORMAT, observations_from_json
    from .detect import detect_from_args

    if not _needs_detection(path):
        data = read_json(path, f"camera {name}'s observations")
        found = data.get("format") if isinstance(data, dict) else type(data).__name__
        if found != OBSERVATIONS_FORMAT:
            raise InputError(f"camera {name}: {path} is a {found!r} file, not observations ({OBSERVATIONS_FORMAT}); "
                             "give each camera's photos, clip, or detections")
        return observations_from_json(data, path)
    print(f"camera {name}: {path}")
    return detect_from_args(args, [path], options).observations


def clips_together(args: argparse.Namespace, names: list[str], per_camera) -> dict | None:
    """{camera name: Observations} of the cameras given as clips, detected together so that their chosen
    frames are instants the other cameras saw too (detect/rig_clips.py); None unless two or more cameras
    are clips."""
    from .detect import clip_options_from_args, print_report, spec_from_args

    clips = [k for k, path in enumerate(args.inputs) if _needs_detection(path) and clip_options_from_args(args, [path])[0]]
    if len(clips) < 2:
        return None
    from ..detect import NoUsablePhotosError
    from ..detect.rig_clips import detect_rig_clips
    from .progress import ProgressBar

    _, clip_options = clip_options_from_args(args, [args.inputs[clips[0]]])
    spec = spec_from_args(args, default_square=None)
    for k in clips:
        print(f"camera {names[k]}: {args.inputs[k]}")
    try:
        reports = detect_rig_clips([args.inputs[k] for k in clips], spec, options=[per_camera[k] for k in clips],
                                   names=[names[k] for k in clips], progress=ProgressBar("reading frames"),
                                   **clip_options)
    except NoUsablePhotosError as error:
        if error.report is not None:
            print(error.report.table())
        raise
    for k, report in zip(clips, reports):
        print(f"camera {names[k]}:")
        print_report(report)
    return {names[k]: report.observations for k, report in zip(clips, reports)}


def run(args: argparse.Namespace) -> int:
    import sys

    from ..core.errors import InputError
    from ..core.files import check_outputs
    from ..core.rig.rig_file import RIG_KIND, save_rig
    from ..core.solve.rig import calibrate_rig
    from ..exchange.rig_summary import rig_summary_text
    from .calibrate import DETECTION_OPTIONS, options_from_args

    options = options_from_args(args)
    check_outputs([(args.output, RIG_KIND, "the rig")], args.inputs, args.force)
    names = camera_names(args)
    per_camera = camera_options(args, names, options)
    if len(args.inputs) < 2:
        raise InputError(f"a rig needs two cameras or more; got {len(args.inputs)} input. One camera: "
                         "python -m zhang_calib calibrate")
    detecting = [p for p in args.inputs if _needs_detection(p)]
    if not detecting:
        given = [f"--{n.replace('_', '-')}" for n in DETECTION_OPTIONS if getattr(args, n, None) not in (None, False)]
        if given:
            raise InputError(f"{' '.join(given)} only apply to detecting photos; every input holds detections already")
    elif args.square is None and not args.board and args.pattern != "charuco":
        raise InputError("a rig's baselines are measured in the board's units: give the square's size, e.g. "
                         "--square 25mm (or --board board.json)")
    observations = clips_together(args, names, per_camera) or {}
    cameras = [(name, observations.get(name) or observations_of(args, name, path, opts))
               for name, path, opts in zip(names, args.inputs, per_camera)]
    rig = calibrate_rig(cameras, per_camera, rule=args.pair, max_offset_ms=args.max_offset_ms)
    save_rig(rig, args.output)
    print(rig_summary_text(rig), end="")
    for camera in rig.cameras:
        for warning in camera.calibration.warnings:
            print(f"warning: {camera.name}: {warning}", file=sys.stderr)
    for warning in rig.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    print(f"wrote {args.output}")
    return 0
