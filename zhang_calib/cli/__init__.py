"""`python -m zhang_calib COMMAND ...`: one module per command, each with add_parser() and run()."""
from __future__ import annotations

import argparse
import importlib

from .entry import run_command

#: command name -> module in this package. Each module defines add_parser(subparsers) and run(args).
COMMANDS = {
    "calibrate": "calibrate",
    "calibrate-rig": "calibrate_rig",
    "stmap": "stmap",
    "export": "export",
    "blend": "blend",
    "build-scene": "build_scene",
    "detect": "detect",
    "pattern": "pattern",
    "report": "report",
    "library": "library",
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


def main(argv: list[str] | None = None, *, inside_blender: bool = False) -> int:
    """Parse `argv` (default: sys.argv[1:]) and run the command; returns the exit code (cli/entry.py).

    Args:
        inside_blender: run by `blender --command zhang_calib`: detection then defaults to one
            worker, because Blender's sys.executable may be a Python that cannot see the extension's
            OpenCV, so a process pool must not be started there.
    """
    def work() -> int:
        args = build_parser().parse_args(argv)
        args.default_workers = 1 if inside_blender else None
        return args.run(args)

    return run_command(work)
