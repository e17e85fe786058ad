"""A Blender movie clip as the calibration's source: which file it reads, and which scene frame shows
which of its frames.

Measured in bpy 4.2 and 5.0 by rendering a Movie Clip node (tests/blender/test_active_clip.py): at
scene frame s a clip shows its frame ``s - clip.frame_start + clip.frame_offset``, counted from 0 at
the clip's first frame. A movie's first frame is its first decoded frame, as `detect_clip` numbers
it (from 0); an image sequence's is the file the clip was loaded from (Blender's ``filepath``), which
need not be the lowest number on disk, while `detect_clip` numbers a sequence's frames by their file
numbers. `first_number` bridges the two.
"""
from __future__ import annotations

import os
from dataclasses import dataclass

from ..core.errors import InputError
from ..core.files import sequence_parts


@dataclass(frozen=True)
class ClipTiming:
    """What fixes a clip's frames in the scene: ``MovieClip.frame_start``, ``frame_offset`` and
    ``frame_duration``, and `detect_clip`'s number of the clip's first frame."""

    frame_start: int
    frame_offset: int
    duration: int
    first_number: int

    def scene_frame(self, number: int) -> int:
        """The scene frame at which the clip shows its frame `number` (detect_clip's numbering)."""
        return number - self.first_number + self.frame_start - self.frame_offset

    def numbers_shown(self, scene_start: int, scene_end: int) -> tuple[int, int] | None:
        """(first, last) frame numbers the clip shows over the scene frames `scene_start..scene_end`,
        or None when it shows none of its frames there."""
        first = max(0, scene_start - self.frame_start + self.frame_offset)
        last = min(self.duration - 1, scene_end - self.frame_start + self.frame_offset)
        if last < first:
            return None
        return first + self.first_number, last + self.first_number


def view_number(view_name: str) -> int:
    """The frame number in a clip view's name (``shot.mp4#0120`` -> 120)."""
    head, sep, tail = view_name.rpartition("#")
    if not sep or not tail.isdigit():
        raise InputError(f"{view_name!r} is not a frame of a clip (clip views are named clip#frame)")
    return int(tail)


def clip_input(clip) -> str:
    """What `detect_clip` reads for a bpy MovieClip: the movie file, or its sequence's #### pattern."""
    import bpy

    from ..detect.clip_source import sequence_pattern_of

    path = os.path.normpath(bpy.path.abspath(clip.filepath))
    if not os.path.isfile(path):
        raise InputError(f"the clip {clip.name!r} reads {path}, which does not exist; reload or relocate the clip")
    return sequence_pattern_of(path) if clip.source == "SEQUENCE" else path


def clip_timing(clip) -> ClipTiming:
    """The ClipTiming of a bpy MovieClip (module docstring)."""
    first = 0
    if clip.source == "SEQUENCE":
        parts = sequence_parts(os.path.basename(clip.filepath))
        if parts is None:
            raise InputError(f"the clip {clip.name!r} is an image sequence, but {clip.filepath} has no frame number")
        first = parts[1]
    return ClipTiming(int(clip.frame_start), int(clip.frame_offset), int(clip.frame_duration), first)


def clip_view_frame(settings, view_name: str) -> int | None:
    """The scene frame showing the view `view_name` when the panel's source is a clip (its views are
    clip#frame), else None."""
    if settings.source != "CLIP" or settings.clip is None or "#" not in view_name:
        return None
    return clip_timing(settings.clip).scene_frame(view_number(view_name))


def is_photo_clip(clip) -> bool:
    """True for a clip Build Scene made of the photos (scene/movie_clip.py): calibrating from it would
    calibrate from the same photos again."""
    from .scene import movie_clip, ownership

    return clip.get(ownership.ROLE_KEY) == movie_clip.ROLE


def active_clip(context):
    """The clip to calibrate: the Movie Clip Editor's (when the panel is in one), else the scene's
    active clip, else the only clip in the file; None when there is none to choose. A clip Build
    Scene made of the photos is never chosen."""
    import bpy

    space = getattr(context, "space_data", None)
    if space is not None and getattr(space, "type", "") == "CLIP_EDITOR" and space.clip is not None:
        if not is_photo_clip(space.clip):
            return space.clip
    if context.scene.active_clip is not None and not is_photo_clip(context.scene.active_clip):
        return context.scene.active_clip
    clips = [c for c in bpy.data.movieclips if not is_photo_clip(c)]
    return clips[0] if len(clips) == 1 else None
