"""The panels, all here: the 3D Viewport's sidebar tab "Calibrate", the Movie Clip Editor's sidebar and
the Image Editor's header while it shows a check image.

Sub-panels appear in the order they are registered: the main panel, then the results (first once
there are any), the photos, the setup, the lens models, and the deliverables.
"""
from __future__ import annotations

from . import clip, deliver, image_editor, lens, library, main, photos, results, rig, setup

CLASSES = (
    *main.CLASSES,
    *results.CLASSES,
    *photos.CLASSES,
    *setup.CLASSES,
    *lens.CLASSES,
    clip.ZHANGCALIB_PT_clip_camera_3d,
    *deliver.CLASSES,
    *lens.FIDELITY_CLASSES,
    *library.CLASSES,
    *rig.CLASSES,
    clip.ZHANGCALIB_PT_clip_camera,  # the Movie Clip Editor's
)


def register_extra() -> None:
    image_editor.register_extra()


def unregister_extra() -> None:
    image_editor.unregister_extra()
