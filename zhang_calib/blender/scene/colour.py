"""Colour management that lets a plate through untouched, and saying when a scene's would not.

Blender shows and renders every image through the scene's view transform. Its default, AgX (Filmic
before 4.0), tone-maps: a plate read by the compositor and written out again comes back changed
(measured through the exact undistort path: 7.5/255 on average, 58 levels at the 99th percentile). The
Standard view transform on an sRGB display, with no look, no exposure or gamma change and no curves,
is the identity on an sRGB-encoded plate (tests/blender/test_colour_round_trip.py measures the
round trip through the undistort and redistort paths).

The scenes Build Scene makes get these settings. The user's own scene is theirs: it is never changed
without asking; the build's report says what would alter the plate and the panel offers one button.
"""
from __future__ import annotations

#: The colour settings under which an sRGB plate comes out as it went in.
PLATE_VIEW = {"view_transform": "Standard", "look": "None", "exposure": 0.0, "gamma": 1.0,
              "use_curve_mapping": False}
PLATE_DISPLAY = "sRGB"


def plate_altering(scene) -> list[str]:
    """What in `scene`'s colour management would alter a plate, e.g. ["view transform AgX"]; [] if none."""
    view, display = scene.view_settings, scene.display_settings
    reasons = []
    if view.view_transform != PLATE_VIEW["view_transform"]:
        reasons.append(f"view transform {view.view_transform}")
    if view.look != PLATE_VIEW["look"]:
        reasons.append(f"look {view.look!r}")
    if abs(view.exposure) > 1e-6:
        reasons.append(f"exposure {view.exposure:g}")
    if abs(view.gamma - 1.0) > 1e-6:
        reasons.append(f"gamma {view.gamma:g}")
    if view.use_curve_mapping:
        reasons.append("curves")
    if display.display_device != PLATE_DISPLAY:
        reasons.append(f"display {display.display_device}")
    if scene.render.dither_intensity > 0:
        reasons.append(f"dither {scene.render.dither_intensity:g}")
    return reasons


def plate_warning(scene) -> str | None:
    """The sentence Build Scene reports when `scene` would alter the plate, or None."""
    reasons = plate_altering(scene)
    if not reasons:
        return None
    return (f"the scene's colour management ({', '.join(reasons)}) alters plates: they do not come out as "
            "they went in; the Standard View button sets what plate work needs")


def make_plate_safe(scene) -> None:
    """Give `scene` the colour settings under which a plate passes through untouched."""
    scene.display_settings.display_device = PLATE_DISPLAY
    scene.render.dither_intensity = 0.0
    view = scene.view_settings
    view.view_transform = PLATE_VIEW["view_transform"]
    view.look = PLATE_VIEW["look"]
    view.exposure = PLATE_VIEW["exposure"]
    view.gamma = PLATE_VIEW["gamma"]
    view.use_curve_mapping = PLATE_VIEW["use_curve_mapping"]
