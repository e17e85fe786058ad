"""`python -m zhang_calib blend PHOTOS... --pattern ... --out shot.blend`: photos (or a clip) to a Blender scene.

Detects, calibrates, builds the scene (a camera per photo, the animated camera, the board, the movie
clip and the compositor set-up) and saves the .blend, with the bpy module (pip install bpy==5.0.1).
Given one video or image sequence, it chooses the frames to calibrate on, as `calibrate` does, and
the scene holds that clip from frame 1, its tracking camera set and the animated camera keyed at the
chosen frames.
Inside a real Blender the same command line is `blender -b --python zhang_calib/batch.py -- ...`.
"""
from __future__ import annotations

import argparse

from ..core.tools.blender_camera import SENSOR_FITS
from ..core.errors import InputError
from ..core.validation import check_sensor_mm
from .calibrate import add_calibration_arguments, options_from_args
from .detect import add_clip_arguments, clip_options_from_args
from .outputs import add_force_argument
from .pattern_options import add_pattern_arguments, spec_from_args



def add_scene_arguments(parser: argparse.ArgumentParser, name_default: str = "the name of the photos' folder") -> None:
    group = parser.add_argument_group("scene")
    group.add_argument("--out", "-o", required=True, metavar="shot.blend", help="the .blend to write")
    group.add_argument("--name", help=f"the calibration's name (collection, texts); default: {name_default}")
    group.add_argument("--sensor-width", type=float, default=36.0, metavar="MM",
                       help="sensor size along the fitted side, mm (default 36)")
    group.add_argument("--fit", choices=SENSOR_FITS, default="AUTO", help="Blender's sensor fit (default AUTO)")
    add_force_argument(group)


def check_scene_outputs(out: str, inputs, json_out: str | None = None, force: bool = False) -> None:
    """The .blend (and the --json file beside it), checked before any work: a .blend name, in a
    writable folder, neither an input nor the other output, and no existing file that is not ours
    unless --force (core/files.py: check_outputs)."""
    from ..core.files import check_outputs
    from ..core.io import CALIBRATION_FORMAT

    if not out.lower().endswith(".blend"):
        raise InputError(f"the output must be a .blend file, not {out}")
    check_outputs([(out, "a .blend file", "the .blend"), (json_out, f"a {CALIBRATION_FORMAT} file", "--json")],
                  inputs, force)


def import_bpy():
    try:
        import bpy  # noqa: F401
    except ImportError:
        raise InputError(
            "this command needs Blender: install the bpy module (pip install bpy==5.0.1, Python 3.11) or run "
            "blender -b --python zhang_calib/batch.py -- ARGUMENTS"
        ) from None


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("photos", nargs="+", metavar="PHOTOS_OR_FOLDERS",
                        help="photos or folders of photos, or one video or image sequence")
    add_pattern_arguments(parser)
    add_calibration_arguments(parser)
    add_clip_arguments(parser)
    add_scene_arguments(parser)
    parser.add_argument("--json", metavar="calibration.json", help="also write the calibration as JSON")


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser("blend", description=__doc__.split("\n\n")[0])
    add_arguments(parser)
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    check_sensor_mm(args.sensor_width, "--sensor-width")
    spec = spec_from_args(args)
    _is_clip, clip_options = clip_options_from_args(args, args.photos)
    check_scene_outputs(args.out, args.photos, args.json, args.force)
    import_bpy()
    from ..blender.headless import blend_from_photos

    blend_from_photos(args.photos, spec, options_from_args(args), args.out, args.name, args.sensor_width,
                      args.fit, args.json, clip_options=clip_options)
    return 0
