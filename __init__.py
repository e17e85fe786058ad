"""The extension's entry point: Blender imports this folder as bl_ext.<repo>.zhang_calib.

Kept thin on purpose; everything lives in the zhang_calib package (relative imports only).

register/unregister import the Blender layer only when called. pytest also imports this file,
because the repository root has an __init__.py: as package `main` in /work/main, and as a bare
module when the checkout's folder name is not a valid identifier (a CI clone in `ci-clone/`, say).
A relative import at the top would then fail, and every test would error at set-up.
"""


def register():
    from .zhang_calib.blender import register as register_blender

    register_blender()


def unregister():
    from .zhang_calib.blender import unregister as unregister_blender

    unregister_blender()
