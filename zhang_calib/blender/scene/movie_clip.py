"""The photos as a movie clip (an image sequence) whose tracking camera is the calibration.

The sequence it reads is gap-free and upright (plates.py), so every frame shows a photo as detection
saw it.

The clip is what Blender's Movie Distortion node and the animated camera's undistorted background read
their lens from. Its tracking camera holds the calibration in the best of the clip's four lens models
the user allows (clip_lens.py): BROWN holds our brown models exactly, POLYNOMIAL our radial ones and
DIVISION a division lens; any other choice (a fisheye lens, or a model the user ruled out) is a fit,
and the clip keeps the sentence saying what it costs (`LENS_NOTE`).
"""
from __future__ import annotations

import os

import bpy

from ...core.tools.blender_camera import ClipCameraSettings
from ...core.files import sequence_parts
from . import ownership

ROLE = "clip"
#: MovieTrackingCamera's coefficients of all four lens models (4.2-5.0).
COEFFICIENTS = ("k1", "k2", "k3", "division_k1", "division_k2", "nuke_k1", "nuke_k2",
                "brown_k1", "brown_k2", "brown_k3", "brown_k4", "brown_p1", "brown_p2")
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


def apply_clip_camera(clip: bpy.types.MovieClip, settings: ClipCameraSettings, note: str | None = None) -> None:
    """Write the tracking camera, and keep on the clip what its lens model loses (`LENS_NOTE`; None
    when it is exact). The pixel setters use the clip's size, so the clip must be loaded."""
    camera = clip.tracking.camera
    camera.units = "PIXELS"
    camera.sensor_width = settings.sensor_width
    camera.pixel_aspect = settings.pixel_aspect
    camera.focal_length_pixels = settings.focal_length_pixels
    camera.principal_point_pixels = settings.principal_point_pixels
    camera.distortion_model = settings.distortion_model
    for name in COEFFICIENTS:  # every model's, so no other model's old values linger
        setattr(camera, name, settings.coefficients.get(name, 0.0))
    if note:
        clip[LENS_NOTE] = note
    elif LENS_NOTE in clip:
        del clip[LENS_NOTE]


def build_clip(owner: str, image_size, first_photo: str | None, settings: ClipCameraSettings,
               note: str | None = None):
    """The clip `<owner> photos` starting at frame 1, or None when the first photo is not on disk.

    Args:
        owner: the calibration's name.
        image_size: the calibration's (W, H).
        first_photo: the first file of a consecutive sequence (plates.clip_first_file: the photos
            themselves, or upright links in the plate folder), so clip frame N is the view keyed at
            frame N.
        settings: the tracking camera (clip_lens.choose_clip_lens(...).settings).
        note: what that lens model loses, kept on the clip (`LENS_NOTE`); None when it is exact.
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
    if tuple(clip.size) != tuple(image_size):
        # A clip of the wrong size would scale every pixel setting; keep it but say so.
        clip["zhang_calib_warning"] = f"clip is {tuple(clip.size)}, calibration is {tuple(image_size)}"
    apply_clip_camera(clip, settings, note)
    return clip
