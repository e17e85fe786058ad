"""`blender --command zhang_calib COMMAND ...`: the `python -m zhang_calib` CLI inside a real Blender.

Registered with ``bpy.utils.register_cli_command`` (Blender 4.2+) while the add-on is enabled, so a
user with only Blender installed gets the same commands, on Blender's own Python and numpy, with the
extension's bundled scipy and OpenCV. Blender runs the command in background mode and exits with the
integer it returns.
"""
from __future__ import annotations

#: The word after `--command`; the extension id, so it cannot clash with another add-on's.
COMMAND_ID = "zhang_calib"

CLASSES = ()

_handle = None


def execute(argv: list[str]) -> int:
    """Run the CLI on `argv` (the words after `--command zhang_calib`); return its exit status, with the
    same exit codes as `python -m zhang_calib` (cli/entry.py)."""
    from ..cli import main

    return main(list(argv), inside_blender=True)


def register_extra() -> None:
    global _handle
    import bpy

    _handle = bpy.utils.register_cli_command(COMMAND_ID, execute)


def unregister_extra() -> None:
    global _handle
    import bpy

    if _handle is not None:
        bpy.utils.unregister_cli_command(_handle)
        _handle = None
