"""The photos as Blender must show them: upright, and as one gap-free numbered sequence for the clip.

Two things would otherwise make Blender's pictures disagree with the points detection measured:

- **EXIF orientation.** Detection uses every photo as displayed (docs/detection.md), but
  `bpy.data.images.load` and movie clips show the stored pixels. A phone photo stored sideways with
  "rotate 90" in its EXIF would sit sideways behind its camera. Such a photo is shown through an
  upright PNG copy (`detect.displayed_photo_path`); an upright photo is used as it is.
- **Gaps.** A movie clip made from an image sequence stops at the first missing number (OpenCV's
  samples have no left10, so the clip ended at frame 9). When the photos are not already one
  consecutive, upright, same-format sequence, the clip reads a sequence of its own,
  `frame_0001.<ext>` ..., whose frame N is the photo of the view keyed at frame N. A frame with no
  photo of its own (a missing number) holds the previous photo, as the animated camera's CONSTANT
  keys hold the previous pose.

Everything is written into the *plate folder* (`default_plate_dir()`, a per-user cache, never the
photos' folder): upright copies are named by the photo's content hash and a sequence folder by its
frame list, so nothing is ever overwritten and a rebuild reuses what is there. Deleting the folder is
safe; Build Scene writes it again.
"""
from __future__ import annotations

import hashlib
import os
import re
import shutil
from pathlib import Path

from ...core.errors import InputError
from ...core.files import atomic_path, partial_path, remove_stale_partials, sequence_parts



def default_plate_dir() -> Path:
    """`<user cache>/zhang_calib/plates`: next to the detection cache (`detect.default_cache_dir`)."""
    from ...detect import default_cache_dir

    return default_cache_dir().parent / "plates"


def displayed_path(photo: str, plate_dir: str | os.PathLike) -> str:
    """The file whose stored pixels are the photo as displayed: the photo itself when it is upright,
    else an upright PNG copy in `plate_dir` (written once)."""
    from ...detect import displayed_photo_path

    return str(displayed_photo_path(photo, Path(plate_dir) / "upright"))


def _is_consecutive_sequence(files: list[str]) -> bool:
    """True when `files` (in frame order 1, 2, ...) are one image sequence Blender reads frame by frame:
    one folder, prefix, extension and digit count, and numbers that go up by one."""
    parts = []
    for path in files:
        numbered = sequence_parts(path)
        if numbered is None:
            return False
        prefix, number, digits, extension = numbered
        parts.append((os.path.dirname(os.path.abspath(path)), prefix, extension, digits, number))
    if len({p[:4] for p in parts}) != 1:
        return False
    numbers = [p[4] for p in parts]
    return numbers == list(range(numbers[0], numbers[0] + len(numbers)))


def _png_copy(path: str, folder: Path) -> str:
    """A lossless PNG copy of the displayed picture (for a sequence whose photos are in mixed formats)."""
    import cv2

    from ...detect import read_image

    data = Path(path).read_bytes()
    target = folder / f"{Path(path).stem}.{hashlib.sha256(data).hexdigest()[:16]}.png"
    if not target.exists():
        folder.mkdir(parents=True, exist_ok=True)
        ok, encoded = cv2.imencode(".png", read_image(path))
        if not ok:
            raise InputError(f"cannot write a PNG copy of {Path(path).name} for the movie clip")
        with atomic_path(target) as tmp:
            encoded.tofile(str(tmp))
    return str(target)


def _link(source: str, target: Path) -> None:
    """A symbolic link, else a hard link, else a copy (Windows without the symlink privilege,
    another file system)."""
    for make in (os.symlink, os.link, shutil.copyfile):
        try:
            make(os.path.abspath(source), target)
            return
        except (OSError, NotImplementedError):
            continue
    raise InputError(f"cannot link or copy {source} into {target.parent} for the movie clip")


def frame_files(by_frame: dict[int, str]) -> list[str]:
    """The file for every frame 1 .. last: a frame without a photo of its own holds the previous one
    (frames before the first photo on disk show that photo).

    Args:
        by_frame: {frame (1-based): displayed file}, not empty.
    """
    if not by_frame or min(by_frame) < 1:
        raise InputError("the movie clip needs at least one photo, at frame 1 or later")
    files, current = [], by_frame[min(by_frame)]
    for frame in range(1, max(by_frame) + 1):
        current = by_frame.get(frame, current)
        files.append(current)
    return files


def clip_first_file(owner: str, by_frame: dict[int, str], plate_dir: str | os.PathLike) -> str:
    """The file to load as the movie clip so that clip frame N shows `by_frame[N]` (or the held photo).

    Args:
        owner: the calibration's name (names the sequence folder).
        by_frame: {frame (1-based): displayed file (see `displayed_path`)}.
        plate_dir: where a sequence of our own is written when the files are not one already.
    Returns:
        The first file of the sequence: the photos' own first file when they already form a
        consecutive sequence, else `<plate_dir>/sequences/<owner>-<digest>/frame_0001.<ext>`.
    """
    files = frame_files(by_frame)
    if _is_consecutive_sequence(files):
        return files[0]
    folder = Path(plate_dir) / "sequences"
    extensions = {Path(f).suffix.lower() for f in files}
    if len(extensions) > 1:  # Blender's sequence is one pattern: make every frame a PNG
        files = [f if Path(f).suffix.lower() == ".png" else _png_copy(f, Path(plate_dir) / "png")
                 for f in files]
    extension = Path(files[0]).suffix.lower()
    digest = hashlib.sha256()
    for f in files:  # the frame list, and each file's identity (path, size, modification time)
        stat = os.stat(f)
        digest.update(f"{os.path.abspath(f)}\0{stat.st_size}\0{stat.st_mtime_ns}\n".encode())
    safe_owner = re.sub(r"[^A-Za-z0-9_.-]+", "_", owner)[:40] or "clip"
    target = folder / f"{safe_owner}-{digest.hexdigest()[:12]}"
    width = max(4, len(str(len(files))))
    names = [f"frame_{frame:0{width}d}{extension}" for frame in range(1, len(files) + 1)]
    if not target.is_dir():
        # Written under a temporary name and renamed, so a half-made sequence is never used; one
        # left by a killed build is swept first.
        remove_stale_partials(folder)
        tmp = partial_path(target)
        tmp.mkdir(parents=True)
        for source, name in zip(files, names):
            _link(source, tmp / name)
        try:
            os.replace(tmp, target)
        except OSError:  # another build made it first
            shutil.rmtree(tmp, ignore_errors=True)
    return str(target / names[0])
