"""`python -m zhang_calib detect PHOTOS_OR_FOLDERS... --pattern ... -o observations.json`."""
from __future__ import annotations

import argparse
import sys

from ..core.files import check_outputs
from ..core.errors import InputError
from ..core.io import OBSERVATIONS_FORMAT, save_observations
from ..core.options import DEFAULT_MAX_FRAMES
from .outputs import add_force_argument
from .pattern_options import add_pattern_arguments, spec_from_args
from .progress import ProgressBar


def add_parser(sub) -> None:
    p = sub.add_parser(
        "detect",
        description=f"Detect the pattern in photos and folders of photos, or in a video or image sequence; "
        f"write the detections as {OBSERVATIONS_FORMAT} JSON. Prints one line per photo: detected (how many "
        "points), not detected, unreadable or wrong size, with the reason; for a clip, the frames chosen and "
        "why the others were left out.",
    )
    p.add_argument("inputs", nargs="+", metavar="PHOTOS_OR_FOLDERS | CLIP")
    p.add_argument("-o", "--output", required=True, metavar="OBS.json", help="where to write the observations")
    add_pattern_arguments(p)
    add_detection_arguments(p)
    add_force_argument(p)
    p.set_defaults(run=run)


def add_detection_arguments(p: argparse.ArgumentParser) -> None:
    """How to detect: shared by `detect` and by `calibrate` given photos."""
    g = p.add_argument_group("detection")
    g.add_argument("--debug-dir", help="write each photo with its detected points drawn and numbered here (and, "
                   "with calibrate, each view's reprojection and residual vectors)")
    g.add_argument("--cache-dir", help="cache detections here (default: the user cache folder)")
    g.add_argument("--no-cache", action="store_true", help="detect every photo again")
    g.add_argument("--workers", type=int,
                   help="how many at once for detection and for --model auto's candidates (default: one per "
                        "core: quick photos on threads of this process, slow photos and large candidate "
                        "fits in processes; 1 = one at a time in this process)")
    add_clip_arguments(p)


def add_clip_arguments(p: argparse.ArgumentParser) -> None:
    """Which of a clip's frames to read and how many to calibrate on: detect, calibrate and blend."""
    v = p.add_argument_group(
        "clips", "A video file (mp4, mov, avi, mkv ...), a sequence pattern (frames/####.png), or a folder of "
        "numbered frames given with one of these options. Video frames count from 0; a sequence's frames are the "
        "numbers in their file names.")
    v.add_argument("--every", type=int, metavar="N", help="read every N-th frame (default 1: every frame)")
    v.add_argument("--start", type=int, metavar="FRAME", help="the first frame to read (default: the clip's first)")
    v.add_argument("--end", type=int, metavar="FRAME", help="the last frame to read, inclusive (default: the clip's last)")
    v.add_argument("--max-frames", type=int, metavar="M",
                   help=f"calibrate on at most M frames, chosen for what they tell about the lens (default {DEFAULT_MAX_FRAMES})")


#: the clip options, by their attribute names.
CLIP_OPTIONS = ("every", "start", "end", "max_frames")


def clip_options_from_args(args: argparse.Namespace, photos: list) -> tuple[bool, dict]:
    """(whether `photos` is one clip, the clip options given); clip options given for photos are refused."""
    from ..detect import is_clip_input  # OpenCV only here

    clip_options = {k: getattr(args, k) for k in CLIP_OPTIONS if getattr(args, k, None) is not None}
    is_clip = is_clip_input(photos, bool(clip_options))
    if clip_options and not is_clip:
        given = ", ".join("--" + k.replace("_", "-") for k in clip_options)
        raise InputError(f"{given} only work{'s' if len(clip_options) == 1 else ''} on one video or image sequence, "
                         "not on photos")
    return is_clip, clip_options


def detect_from_args(args: argparse.Namespace, photos: list, options=None):
    """Detect on `photos` (or one clip) with the pattern and detection options; print the table.

    Args:
        options: the CalibrationOptions the detections are for; a clip's frames are chosen for them.
    Returns the DetectionReport; raises NoUsablePhotosError (after printing the table) when nothing
    is usable.
    """
    # The pattern options first: a mistyped one is refused before OpenCV is loaded.
    spec = spec_from_args(args, default_square=None if args.board else _square_or_unit(args))
    from ..detect import NoUsablePhotosError, default_cache_dir, detect_photos  # OpenCV only here

    is_clip, clip_options = clip_options_from_args(args, photos)
    if is_clip and args.debug_dir:
        raise InputError("--debug-dir draws photos only, not a clip's frames; leave it out for a clip")
    cache_dir = None if args.no_cache else (args.cache_dir or default_cache_dir())
    try:
        workers = args.workers if args.workers is not None else getattr(args, "default_workers", None)
        if is_clip:
            from ..detect.video import detect_clip  # frame choice and tracking: clips only

            report = detect_clip(photos[0], spec, options=options, progress=ProgressBar("reading frames"),
                                 **clip_options)
        else:
            report = detect_photos(photos, spec, progress=ProgressBar("detecting"), workers=workers,
                                   cache_dir=cache_dir, debug_dir=args.debug_dir)
    except NoUsablePhotosError as error:
        if error.report is not None:
            print(error.report.table())
        raise
    print_report(report, one_camera_photos=not is_clip and not getattr(args, "one_camera", False))
    return report


def print_report(report, one_camera_photos: bool = False) -> None:
    """A detection's table, its summary and its warnings, as every command prints them. With
    `one_camera_photos`, photos that look like two cameras' (two sizes) are refused after the table."""
    print(report.table())
    print(report.summary())
    if one_camera_photos:
        from ..core.rig.two_cameras import check_sizes

        check_sizes(report.photos)
    for warning in report.warnings:
        print(f"warning: {warning}", file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    check_outputs([(args.output, f"a {OBSERVATIONS_FORMAT} file", "the observations")], args.inputs, args.force)
    report = detect_from_args(args, args.inputs)
    save_observations(report.observations, args.output)
    print(f"wrote {args.output}")
    return 0


def _square_or_unit(args: argparse.Namespace) -> float | None:
    """Without --square, chessboards and circle grids are measured in squares (1.0): the intrinsics do
    not depend on the board's scale, only the poses do. ChArUco needs its lengths, so no default."""
    if args.square is None and args.pattern != "charuco":
        print("note: no --square given; board lengths are in squares, so the poses will be too",
              file=sys.stderr)
        return 1.0
    return None
