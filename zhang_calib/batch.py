"""Headless Blender: `blender -b --python <repo>/zhang_calib/batch.py -- PHOTOS --pattern ... --out shot.blend`.

The same options as `python -m zhang_calib blend` (see zhang_calib/cli/blend.py). Detects, calibrates,
builds the scene, saves the .blend, prints the summary, and exits non-zero with one clear line on
failure, with the exit codes of `python -m zhang_calib` (zhang_calib/cli/entry.py).

Run as a script path, so it puts the repository root on sys.path and imports `zhang_calib` as a package
(the package's own imports are relative). Add `build-scene` as the first argument to build from a saved
calibration instead: `... batch.py -- build-scene RESULT.json --out shot.blend`.
"""
import os
import sys


def _arguments() -> list[str]:
    # Blender's own options come before "--"; ours after it.
    return sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []


def main() -> int:
    repo_root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    if repo_root not in sys.path:
        sys.path.insert(0, repo_root)
    import argparse

    from zhang_calib.cli import blend, build_scene
    from zhang_calib.cli.entry import run_command

    argv = _arguments()

    def work() -> int:
        parser = argparse.ArgumentParser(prog="blender -b --python zhang_calib/batch.py --")
        if argv[:1] == ["build-scene"]:
            sub = parser.add_subparsers(dest="command")
            build_scene.add_parser(sub)
        else:
            blend.add_arguments(parser)
            parser.set_defaults(run=blend.run)
        args = parser.parse_args(argv)
        return args.run(args)

    # The exit codes of `python -m zhang_calib` (cli/entry.py); a real Blender would otherwise print a
    # traceback and exit 0.
    return run_command(work)


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    # sys.exit inside Blender's --python stops Blender with this exit status.
    sys.exit(code)
