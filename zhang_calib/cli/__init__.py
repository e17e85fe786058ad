"""`python -m zhang_calib COMMAND ...`: one module per command, each with add_parser() and run().

Only the command being run is imported: the overview (`--help`) reads the one-line help in COMMANDS,
so it loads no command module, and a command's start pays for its own imports only. A command module
keeps its top-level imports light (what its parser needs, never scipy, OpenCV or bpy) and imports the
rest inside `run` (docs/architecture.md, "How to add a command"; tests/test_bad_inputs.py checks it).
"""
from __future__ import annotations

import argparse
import contextlib
import gc
import importlib
import os
import sys

# One OpenBLAS thread, unless the user chose: the solver's linear algebra is many small blocks (the
# normal equations' Schur complement), where OpenBLAS's threads only add synchronisation, and on a busy
# machine they spin-wait for a core (bench/process.py: 400 views in 1.39 s against 1.56 s). Set before
# numpy is first loaded, so it reaches the detection workers too; inside Blender numpy is loaded already
# and nothing changes.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
from typing import Iterable, NamedTuple

from .entry import run_command


class Command(NamedTuple):
    module: str  # the module in this package: it defines add_parser(subparsers) and run(args)
    help: str  # the one line the overview shows


COMMANDS = {
    "calibrate": Command("calibrate", "calibrate from an observations file or from photos"),
    "calibrate-rig": Command("calibrate_rig", "calibrate cameras fixed to each other (a stereo pair, a multi-camera "
                                              "rig) together"),
    "stmap": Command("stmap", "write an undistort or redistort ST map (32-bit float EXR, Nuke/Fusion STMap convention)"),
    "export": Command("export", "hand the calibration to another tool (Nuke, 3DEqualizer, COLMAP, OpenCV), or show "
                                "what each lens conversion loses"),
    "blend": Command("blend", "photos (or a clip) to a .blend with the calibrated cameras"),
    "build-scene": Command("build_scene", "a calibration JSON to a .blend"),
    "detect": Command("detect", "find the pattern in photos and write the observations"),
    "pattern": Command("pattern", "write a printable pattern sheet (SVG, PNG or PDF) and its board.json"),
    "report": Command("report", "write a report page (DIR/index.html): coverage, uncertainty, model choice, residuals, "
                                "advice"),
    "library": Command("library", "a lens that changes: calibrate it at several zoom and focus settings, and use it "
                                  "anywhere between them"),
}


class OneLineParser(argparse.ArgumentParser):
    """argparse, but a refused argument is one line naming the problem and where the options are listed,
    not the whole usage text before it. Its subcommands' parsers are of this class too."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (`{self.prog} --help` lists the options)\n")


def build_parser(wanted: Iterable[str] | None = None) -> argparse.ArgumentParser:
    """The parser, with the commands in `wanted` (default: all) built by their modules; every other
    command is listed by name and help only, and imports nothing."""
    wanted = set(COMMANDS if wanted is None else wanted)
    parser = OneLineParser(
        prog="python -m zhang_calib",
        description="Calibrate a camera from photos of a planar pattern (Zhang 2000) and rebuild it in "
        "Blender.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name, command in COMMANDS.items():
        if name in wanted:
            importlib.import_module(f".{command.module}", __name__).add_parser(sub)
        else:
            sub.add_parser(name, help=command.help)
    return parser


#: glibc's allocator: blocks below this come from the heap, not a fresh mapping each ...
HEAP_BELOW_BYTES = 32 << 20
#: ... and up to this much freed heap is kept for the next arrays instead of returned to the system.
KEEP_FREED_BYTES = 128 << 20


def keep_memory_for_reuse() -> None:
    """Let the solver's arrays reuse freed memory (glibc only; nothing elsewhere).

    Every iteration of the refinement makes and frees arrays of a few hundred kilobytes to a few
    megabytes. By default glibc maps each such block afresh and unmaps it when freed, so every new page
    is a page fault the kernel zeroes: 34,000 of them at 150 views x 140, against 14,000 with the
    blocks on a heap that keeps its freed memory (`/usr/bin/time` on bench/process.py's observations;
    the peak memory within 2%, there and at 400 x 192 and 2,000 x 54)."""
    if not sys.platform.startswith("linux"):
        return
    try:
        import ctypes

        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError, ImportError):  # not glibc (musl has no mallopt)
        return
    M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3
    mallopt(M_MMAP_THRESHOLD, HEAP_BELOW_BYTES)
    mallopt(M_TRIM_THRESHOLD, KEEP_FREED_BYTES)


@contextlib.contextmanager
def cycle_collector_paused(paused: bool = True):
    """Python's cycle collector off for the block (as it was after).

    Reading the observations, the solve, the result's JSON and the summary make tens of thousands of
    lists and arrays and no reference cycles; the collector would walk them about a hundred times (18 ms
    of a 150 x 140 calibration) to find nothing. Whatever cycle the block does leave is collected once
    the collector runs again."""
    was = gc.isenabled()
    if paused:
        gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


@contextlib.contextmanager
def imports_frozen():
    """The command's modules imported (building its parser imports them) with Python's cycle collector
    off, and everything they made then moved out of its reach (gc.freeze): modules, functions and
    classes live as long as the program, yet the collector would walk all of them again and again
    (about 45 passes, 10 ms, at the start of a calibration). Only in a process of its own: elsewhere
    (Blender, a test) the objects are others' too."""
    with cycle_collector_paused():
        try:
            yield
        finally:
            gc.freeze()


def main(argv: list[str] | None = None, *, inside_blender: bool = False, own_process: bool = False) -> int:
    """Parse `argv` (default: sys.argv[1:]) and run the command; returns the exit code (cli/entry.py).

    Args:
        inside_blender: run by `blender --command zhang_calib`: detection then defaults to one
            worker, because Blender's sys.executable may be a Python that cannot see the extension's
            OpenCV, so a process pool must not be started there.
        own_process: the process is this command's alone (`python -m zhang_calib`): its memory and
            its cycle collector may be set for it (`keep_memory_for_reuse`, `imports_frozen`).
    """
    argv = sys.argv[1:] if argv is None else list(argv)

    def work() -> int:
        # The top-level parser has no options but --help, so a command, if any, is the first word.
        with imports_frozen() if own_process else contextlib.nullcontext():
            args = build_parser(argv[:1]).parse_args(argv)
        args.default_workers = 1 if inside_blender else None
        if own_process:
            keep_memory_for_reuse()
        return args.run(args)

    return run_command(work)
