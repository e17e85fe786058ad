"""`python -m zhang_calib COMMAND ...`: one module per command, each with add_parser() and run()."""
from __future__ import annotations

import argparse
import importlib
import sys

from ..core.errors import CalibrationError

#: command name -> module in this package. Each module defines add_parser(subparsers) and run(args).
COMMANDS = {
    "calibrate": "calibrate",
    "stmap": "stmap",
    "export": "export",
    "blend": "blend",
    "build-scene": "build_scene",
    "detect": "detect",
    "pattern": "pattern",
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m zhang_calib",
        description="Calibrate a camera from photos of a planar pattern (Zhang 2000) and rebuild it in "
        "Blender.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for module_name in COMMANDS.values():
        importlib.import_module(f".{module_name}", __name__).add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.run(args) or 0)
    except CalibrationError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("cancelled", file=sys.stderr)
        return 130
