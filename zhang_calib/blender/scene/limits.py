"""What Blender would silently change: a value outside a property's hard range is clamped on assignment.

A camera built from a clamped value no longer matches the calibration (a 100000 px image becomes a
65536 px render while the lens was computed for 100000), and nothing says so. Build Scene checks every
value against Blender's own ranges (read from the RNA, so they are the running Blender's) before it
builds anything, and refuses with the property's name.
"""
from __future__ import annotations

import math

import bpy

from ...core.tools.blender_camera import BlenderCameraSettings
from ...core.errors import InputError

#: Blender camera and render settings that BlenderCameraSettings fills.
_CAMERA = ("lens", "sensor_width", "sensor_height", "shift_x", "shift_y")
_RENDER = ("resolution_x", "resolution_y", "pixel_aspect_x", "pixel_aspect_y")


def out_of_range(rna_type, values: dict[str, float]) -> list[tuple[str, float, float, float]]:
    """[(UI name, value, hard min, hard max)] of the values Blender would not keep as they are."""
    bad = []
    for name, value in values.items():
        prop = rna_type.bl_rna.properties[name]
        value = float(value)
        if not math.isfinite(value) or not prop.hard_min <= value <= prop.hard_max:
            bad.append((prop.name, value, float(prop.hard_min), float(prop.hard_max)))
    return bad


def check_within_blender(what: str, rna_type, values: dict[str, float], hint: str = "") -> None:
    """Raise InputError naming the first of `values` Blender would clamp (or cannot hold: NaN, inf).

    Args:
        what: whose values these are, for the message, e.g. "the view cameras".
        rna_type: e.g. bpy.types.Camera.
        values: {property name: value}.
        hint: what to do, appended to the message.
    """
    bad = out_of_range(rna_type, values)
    if bad:
        name, value, lo, hi = bad[0]
        raise InputError(f"{what} would need {name} = {value:g}, outside what Blender keeps ({lo:g} to {hi:g}): "
                         f"Blender would change it and the camera would no longer match the calibration"
                         + (f"; {hint}" if hint else ""))


def check_camera_settings(what: str, settings: BlenderCameraSettings, hint: str = "") -> None:
    """The camera and render settings of `settings`, each within Blender's range (else InputError)."""
    values = settings.as_dict()
    check_within_blender(what, bpy.types.RenderSettings, {k: values[k] for k in _RENDER}, hint)
    check_within_blender(what, bpy.types.Camera, {k: values[k] for k in _CAMERA}, hint)
