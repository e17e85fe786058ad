"""`python -m zhang_calib build-scene RESULT.json --out shot.blend`: a saved calibration to a scene.

No detection and no photos needed: cameras, board, animated camera (and, with --photos, the photos
as backgrounds and the movie clip with the compositor set-up). Uses the bpy module, or a real Blender.
"""
from __future__ import annotations

import argparse

from ..core.validation import check_sensor_mm
from .blend import add_scene_arguments, check_scene_outputs, import_bpy
from .rig_options import add_camera_argument


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser("build-scene", description=__doc__.split("\n\n")[0])
    parser.add_argument("result", metavar="RESULT.json",
                        help="a calibration JSON (calibrate -o ...), or a rig (calibrate-rig -o ...): the whole rig")
    parser.add_argument("--photos", metavar="FOLDER",
                        help="the folder holding the photos (by view name), for backgrounds and the clip")
    add_scene_arguments(parser, name_default="the result file's name without .json (result.json: result; with --camera C: result.C)")
    add_camera_argument(parser)
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    check_sensor_mm(args.sensor_width, "--sensor-width")
    check_scene_outputs(args.out, [args.result], force=args.force)
    import_bpy()
    from ..blender.headless import blend_from_result

    blend_from_result(args.result, args.out, args.photos, args.name, args.sensor_width, args.fit, camera=args.camera)
    return 0
