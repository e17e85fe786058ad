"""The photos as a movie clip (an image sequence) whose tracking camera is the calibration.

The sequence it reads is gap-free and upright (plates.py), so every frame shows a photo as detection
saw it.

The clip is what Blender's Movie Distortion node and the camera's undistorted background read their
lens from, so its settings come straight from core.blender_camera.clip_camera_from_calibration for our
polynomial models. A fisheye or division lens has no such copy (only a division lens is Blender's
DIVISION exactly): it gets the clip model that reproduces it best (exchange/fidelity.best_clip_model),
and the clip keeps the sentence saying what that costs (`LENS_NOTE`).
"""
from __future__ import annotations

import os

import bpy

from ...core.blender_camera import ClipCameraSettings, clip_camera_from_calibration
from ...core.distortion import POLYNOMIAL, family
from ...core.files import sequence_parts
from ...core.types import Calibration
from . import ownership

ROLE = "clip"
#: The clip's custom property holding what its lens model loses, for a lens it cannot copy.
LENS_NOTE = "zhang_calib_lens"


def sequence_frames(paths: list[str]) -> dict[str, int] | None:
    """{path: frame} when the photos are one numbered image sequence (left01.jpg, left02.jpg ...).

    The frame is the file number minus the first number plus 1, the frame at which a clip starting at
    frame 1 shows that file; a missing number (OpenCV's samples skip left10) is a gap. None when the
    names do not form one sequence (different folders, prefixes or extensions, or no numbers).
    """
    if not paths:
        return None
    parts = []
    for path in paths:
        numbered = sequence_parts(path)
        if numbered is None:
            return None
        prefix, number, _digits, extension = numbered
        parts.append((os.path.dirname(os.path.abspath(path)), prefix, extension.lower(), number))
    if len({p[:3] for p in parts}) != 1:
        return None
    numbers = [p[3] for p in parts]
    if len(set(numbers)) != len(numbers):
        return None
    first = min(numbers)
    return {path: number - first + 1 for path, number in zip(paths, numbers)}


def apply_clip_camera(clip: bpy.types.MovieClip, settings: ClipCameraSettings) -> None:
    """Write the tracking camera. The pixel setters use the clip's size, so the clip must be loaded."""
    camera = clip.tracking.camera
    camera.units = "PIXELS"
    camera.sensor_width = settings.sensor_width
    camera.pixel_aspect = settings.pixel_aspect
    camera.focal_length_pixels = settings.focal_length_pixels
    camera.principal_point_pixels = settings.principal_point_pixels
    camera.distortion_model = settings.distortion_model
    for name in ("k1", "k2", "k3", "division_k1", "division_k2", "nuke_k1", "nuke_k2", "brown_k1", "brown_k2",
                 "brown_k3", "brown_k4", "brown_p1", "brown_p2"):
        setattr(camera, name, settings.coefficients.get(name, 0.0))


def clip_settings_for(cal: Calibration, sensor_mm: float) -> tuple[ClipCameraSettings, str | None]:
    """(the clip's tracking camera, None) for our polynomial models, copied exactly; for a fisheye or
    division lens, (the best of Blender's clip models, the sentence saying what it loses)."""
    if family(cal.model) == POLYNOMIAL:
        return clip_camera_from_calibration(cal.K, cal.image_size, cal.model, cal.distortion, sensor_mm), None
    from ...exchange.fidelity import best_clip_model  # scipy's fits, only for the lenses that need them

    choice = best_clip_model(cal, sensor_mm=sensor_mm)
    return choice.settings, f"movie clip: {choice.summary}"


def build_clip(owner: str, cal: Calibration, first_photo: str | None, sensor_mm: float):
    """The clip `<owner> photos` starting at frame 1, or None when the first photo is not on disk.

    `first_photo` is the first file of a consecutive sequence (plates.clip_first_file: the photos
    themselves, or upright links in the plate folder), so clip frame N is the view keyed at frame N.
    """
    if not first_photo or not os.path.isfile(first_photo):
        return None
    clip = ownership.find(bpy.data.movieclips, owner, ROLE)
    if clip is not None and os.path.normpath(bpy.path.abspath(clip.filepath)) != os.path.normpath(first_photo):
        bpy.data.movieclips.remove(clip)
        clip = None
    if clip is None:
        clip = bpy.data.movieclips.load(first_photo)
        ownership.tag(clip, owner, ROLE)
    clip.name = f"{owner} photos"
    clip.frame_start = 1
    if tuple(clip.size) != tuple(cal.image_size):
        # A clip of the wrong size would scale every pixel setting; keep it but say so.
        clip["zhang_calib_warning"] = f"clip is {tuple(clip.size)}, calibration is {tuple(cal.image_size)}"
    settings, note = clip_settings_for(cal, sensor_mm)
    apply_clip_camera(clip, settings)
    if note:
        clip[LENS_NOTE] = note
    elif LENS_NOTE in clip:
        del clip[LENS_NOTE]
    return clip
