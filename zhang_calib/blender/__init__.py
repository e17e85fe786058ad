"""The Blender layer: properties, operators, the sidebar panel, and the scene a calibration builds.

Everything here reads results from ``zhang_calib.core`` and assigns Blender properties; the math lives
in ``core/tools/blender_camera.py``. Imports stay relative, because Blender loads this package as
``bl_ext.<repo>.zhang_calib.zhang_calib.blender``.

Adding a module: give it a ``CLASSES`` tuple (and, if it needs them, ``register_extra()`` /
``unregister_extra()`` for properties it hangs on Blender types), then append its name to MODULES.
Order matters: a PropertyGroup must be registered before a class that points at it, so
``properties`` comes first; unregistering runs in reverse.
"""
from __future__ import annotations

import importlib

#: Modules registered in this order (and unregistered in reverse). Append new modules at the end.
MODULES = (
    "properties",
    "photo_ops",
    "source_ops",
    "detect_op",
    "calibrate_op",
    "build_op",
    "inspect_op",
    "look_through_op",
    "results_ops",
    "panels",
    "cli_command",
    "deliver_properties",
    "clip_ops",
    "exchange_ops",
    "overscan_op",
    "library_ops",
    "rig_ops",
)


def _modules():
    return [importlib.import_module(f".{name}", __name__) for name in MODULES]


def register():
    import bpy

    for module in _modules():
        for cls in getattr(module, "CLASSES", ()):
            bpy.utils.register_class(cls)
        if hasattr(module, "register_extra"):
            module.register_extra()


def unregister():
    import bpy

    for module in reversed(_modules()):
        if hasattr(module, "unregister_extra"):
            module.unregister_extra()
        for cls in reversed(getattr(module, "CLASSES", ())):
            bpy.utils.unregister_class(cls)
