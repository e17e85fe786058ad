"""A video's chosen frames as stills on disk, so each view camera can show its own frame.

An image sequence's frames are files already (`Clip.frame_path`); a video's are decoded once, in one
sequential pass, and written as PNG (lossless: the board must line up as it was detected) into a
folder named after the video and its size and time, so a rebuild finds them again and an edited
video gets new ones.
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path

import cv2

from ..core.errors import InputError
from ..core.files import write_bytes
from .clip_source import frame_view_name, open_clip


def stills_folder(video: str | os.PathLike, root: str | os.PathLike) -> Path:
    """Where the stills of `video` go below `root`: one folder per video version."""
    video = Path(video).resolve()
    stat = video.stat()
    key = hashlib.sha1(f"{video}|{stat.st_size}|{stat.st_mtime_ns}".encode()).hexdigest()[:12]
    return Path(root) / f"{video.name}-frames-{key}"


def still_paths(path: str | os.PathLike, numbers: list[int], root: str | os.PathLike) -> dict[int, str]:
    """{frame number: a still of that frame}: a sequence's own files, or PNGs decoded from a video.

    Args:
        path: the clip (a video, a ``####`` pattern or a folder), as `detect_clip` took it.
        numbers: the frames wanted, in `detect_clip`'s numbering.
        root: the folder the video's stills folder goes in (created if missing).
    Raises:
        InputError: the clip cannot be read, or a frame is missing from it.
    """
    clip = open_clip(path)
    numbers = sorted(set(int(n) for n in numbers))
    outside = [n for n in numbers if not clip.info.first <= n <= clip.info.last]
    if outside:
        raise InputError(f"frame {outside[0]} is outside the clip: {clip.info.name} has frames "
                         f"{clip.info.first} to {clip.info.last}")
    if clip.info.kind != "video":
        return {n: clip.frame_path(n) for n in numbers}
    folder = stills_folder(clip.info.path, root)
    paths = {n: folder / (frame_view_name(clip.info.name, n, clip.info.digits).replace("#", ".") + ".png")
             for n in numbers}
    wanted = [n for n in numbers if not paths[n].is_file()]
    if wanted:
        folder.mkdir(parents=True, exist_ok=True)
        frames = clip.frames(wanted, colour=True)
        try:
            for frame in frames:
                if frame.colour is None:
                    raise InputError(f"frame {frame.number} of {clip.info.name} cannot be read: {frame.problem}")
                ok, encoded = cv2.imencode(".png", frame.colour)
                if not ok:
                    raise InputError(f"frame {frame.number} of {clip.info.name} cannot be written as PNG")
                write_bytes(paths[frame.number], encoded.tobytes())
        finally:
            frames.close()
        lost = [n for n in wanted if not paths[n].is_file()]
        if lost:  # the video ended before them, within the slack its header count allows
            raise InputError(f"{clip.info.name} has no frame {lost[0]}: it ends before it")
    return {n: str(p) for n, p in paths.items()}
