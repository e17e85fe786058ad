"""Clips: a video file or a numbered image sequence, read frame after frame, never all at once.

- **What is a clip.** A video file (any suffix in ``VIDEO_SUFFIXES``, read by OpenCV's bundled FFmpeg:
  mp4, mov, avi, mkv ...), a sequence pattern with a run of ``#`` for the frame number
  (``frames/####.png``, Blender's way of writing it), or a folder of numbered frames when a frame
  option asks for one (``is_clip_input``); a folder alone stays a folder of photos.
- **Frame numbers.** A video's frames are numbered from 0 in decoding order (OpenCV's and FFmpeg's
  count); a sequence's are the numbers in its file names. ``--start``/``--end`` (both inclusive) and
  the view names use these numbers.
- **View names** are ``clipname#frame``: the video's file name, or the sequence's pattern
  (``frame_####.png``), then the frame number zero-padded to the width of the clip's frame count, so
  that they sort and never change between runs (``frame_view_name``).
- **Reading** is sequential and seek-free (skipped frames are grabbed, not decoded into pictures; a
  seek lands on a key frame in many codecs, not on the frame asked for), on a thread of its own that
  stays at most ``QUEUE_FRAMES`` frames ahead: decoding uses one core while detection uses the other,
  and memory holds a handful of frames whatever the clip's length.
"""
from __future__ import annotations

import os
import queue
import re
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import cv2
import numpy as np

from ..core.errors import InputError
from ..core.files import sequence_parts
from ..core.views import UNREADABLE, WRONG_SIZE
from .image_io import UnreadableImageError, read_image, to_gray8

# FFmpeg prints its own complaints ("moov atom not found") on stderr; our InputError says it in one
# sentence instead. Read by OpenCV when it first uses FFmpeg; a value set by the user wins.
os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")

VIDEO_SUFFIXES = (".mp4", ".m4v", ".mov", ".avi", ".mkv", ".webm", ".mpg", ".mpeg", ".mts", ".m2ts", ".mxf",
                  ".wmv", ".ogv", ".flv", ".dv")
#: how many decoded frames the reading thread may hold ahead of detection.
QUEUE_FRAMES = 4
#: a video whose stream ends this many frames (or 1 %) short of the count its header gives is truncated;
#: some containers (Matroska) only estimate the count from the duration.
COUNT_SLACK = 2

_HASHES = re.compile(r"#+")


@dataclass(frozen=True)
class ClipInfo:
    """What a clip is, before any frame is detected.

    Attributes:
        path: the video file, or the sequence's pattern (``folder/frame_####.png``).
        name: the clip's part of every view name: the video's file name, or the pattern's file name
            (``frame_####.png``; ``frames/####.png`` when the file names are digits alone).
        kind: "video" or "sequence".
        first, last: the first and last frame numbers (inclusive).
        digits: the zero-padded width of frame numbers in view names.
        image_size: (W, H) pixels of the first frame.
        fps: frames per second (videos; None for sequences).
        codec: the video's four-character codec code, e.g. "FMP4" (None for sequences).
    """

    path: str
    name: str
    kind: str
    first: int
    last: int
    digits: int
    image_size: tuple[int, int]
    fps: float | None = None
    codec: str | None = None

    @property
    def frame_count(self) -> int:
        return self.last - self.first + 1


@dataclass
class Frame:
    """One frame read from a clip: ``gray`` (H, W) uint8, or None with the ``problem`` in a sentence;
    ``colour`` the picture as decoded, when the reader was asked for it."""

    number: int
    gray: np.ndarray | None
    problem: str = ""
    status: str = ""
    colour: np.ndarray | None = None


def frame_view_name(clip_name: str, number: int, digits: int) -> str:
    """The one name of a clip's frame: ``shot.mp4#0120``."""
    return f"{clip_name}#{number:0{digits}d}"


def is_video_path(path: str | os.PathLike) -> bool:
    return Path(path).suffix.lower() in VIDEO_SUFFIXES


def is_sequence_pattern(path: str | os.PathLike) -> bool:
    """A name with # that is not itself a file: ``frames/####.png``."""
    return "#" in Path(path).name and not Path(path).is_file()


def is_clip_input(paths: list, frame_options: bool = False) -> bool:
    """True when the inputs are one clip: one video, one ``####`` pattern, or one folder read as a
    sequence because a frame option (--every, --start, --end, --max-frames) was given."""
    if len(paths) != 1:
        return False
    path = Path(paths[0])
    return is_video_path(path) or is_sequence_pattern(path) or (frame_options and path.is_dir())


def sequence_pattern_of(frame_file: str | os.PathLike) -> str:
    """The pattern of the sequence one of its frames belongs to: ``f/shot_0001.png`` -> ``f/shot_####.png``.

    For callers holding one frame's path (Blender's ``MovieClip.filepath`` of an image sequence).
    """
    path = Path(frame_file)
    parts = sequence_parts(path.name)
    if parts is None:
        raise InputError(f"{path.name} has no frame number in its name, so it is not part of an image sequence")
    prefix, _, digits, suffix = parts
    return str(path.with_name(prefix + "#" * digits + suffix))


class Clip:
    """An opened clip. ``info`` describes it; ``frames`` reads it."""

    def __init__(self, info: ClipInfo, files: dict[int, Path] | None = None):
        self.info = info
        self._files = files  # sequences: frame number -> file

    def frame_numbers(self, start: int | None = None, end: int | None = None, every: int = 1) -> list[int]:
        """The frame numbers a run reads: ``start`` to ``end`` (inclusive), every ``every``-th.

        Sequences skip numbers no file has. Raises InputError for a range outside the clip or every < 1.
        """
        info = self.info
        if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or every < 1:
            raise InputError(f"--every must be a whole number of frames, 1 or more (1 = every frame), not {every}")
        first = info.first if start is None else int(start)
        last = info.last if end is None else int(end)
        span = f"{info.name} has frames {info.first} to {info.last}"
        if first < info.first or first > info.last:
            raise InputError(f"--start {first} is outside the clip: {span}")
        if last < info.first or last > info.last:
            raise InputError(f"--end {last} is outside the clip: {span}")
        if last < first:
            raise InputError(f"--end {last} is before --start {first}")
        numbers = range(first, last + 1, int(every))
        if self._files is not None:
            return [n for n in numbers if n in self._files]
        return list(numbers)

    def frame_path(self, number: int) -> str:
        """The file frame ``number`` is in: the video, or the sequence's own file for that frame."""
        return str(self._files[number]) if self._files is not None and number in self._files else self.info.path

    def frames(self, numbers: list[int], colour: bool = False) -> Iterator[Frame]:
        """The frames ``numbers`` (ascending), decoded on a reading thread at most QUEUE_FRAMES ahead;
        with ``colour``, each frame keeps its decoded picture too.

        Stops early, and frees the decoder, when the caller stops iterating.
        Raises:
            InputError: the video ends before frames it announced (truncated or corrupt).
        """
        produce = self._video_frames if self._files is None else self._sequence_frames
        return _read_ahead(lambda wanted, stop: produce(wanted, stop, colour), numbers)

    def _sequence_frames(self, numbers: list[int], stop: threading.Event, colour: bool) -> Iterator[Frame]:
        for number in numbers:
            if stop.is_set():
                return
            path = self._files[number]
            try:
                image = read_image(path)
                gray = to_gray8(image)
            except UnreadableImageError as error:
                yield Frame(number, None, str(error), UNREADABLE)
                continue
            size = (gray.shape[1], gray.shape[0])
            if size != self.info.image_size:
                width, height = self.info.image_size
                yield Frame(number, None, f"{size[0]} x {size[1]} px, but the sequence's first frame is "
                            f"{width} x {height}; all frames of one calibration must share one size", WRONG_SIZE)
                continue
            yield Frame(number, gray, colour=image if colour else None)

    def _video_frames(self, numbers: list[int], stop: threading.Event, colour: bool) -> Iterator[Frame]:
        if not numbers:
            return
        capture = _open_capture(self.info.path)
        try:
            wanted = set(numbers)
            index = 0
            while index <= numbers[-1] and not stop.is_set():
                if index in wanted:
                    ok, image = capture.read()
                    if ok:
                        yield Frame(index, to_gray8(image), colour=image if colour else None)
                else:
                    ok = capture.grab()  # decodes (later frames need it) but skips the picture conversion
                if not ok:
                    self._stream_ended(index)
                    return
                index += 1
        finally:
            capture.release()

    def _stream_ended(self, index: int) -> None:
        """The decoder gave no frame ``index``: a truncated or damaged file, unless the header's count
        was only an estimate and we are within COUNT_SLACK of it."""
        info = self.info
        if index < info.frame_count - max(COUNT_SLACK, info.frame_count // 100):
            raise InputError(
                f"{info.name} ends after frame {index - 1}, but its header announces {info.frame_count} frames: "
                f"the file is truncated or damaged; copy it again, or give --end {max(index - 1, 0)}"
            )


def _read_ahead(produce, numbers: list[int]) -> Iterator[Frame]:
    """Run ``produce(numbers, stop)`` on a thread, passing its frames (and its error) through a small queue."""
    items: queue.Queue = queue.Queue(maxsize=QUEUE_FRAMES)
    stop = threading.Event()
    done = object()

    def put(item) -> None:
        while not stop.is_set():
            try:
                items.put(item, timeout=0.1)
                return
            except queue.Full:
                continue

    def work() -> None:
        try:
            for frame in produce(numbers, stop):
                put(frame)
            put(done)
        except BaseException as error:  # noqa: BLE001  (handed to the reading side, raised there)
            put(error)

    thread = threading.Thread(target=work, name="zhang_calib clip reader", daemon=True)
    thread.start()
    try:
        while True:
            item = items.get()
            if item is done:
                return
            if isinstance(item, BaseException):
                raise item
            yield item
    finally:
        stop.set()
        while thread.is_alive():  # free the producer if it is waiting to put a frame
            try:
                items.get(timeout=0.05)
            except queue.Empty:
                pass
        thread.join()


def _open_capture(path: str) -> "cv2.VideoCapture":
    level = cv2.getLogLevel()
    cv2.setLogLevel(0)  # OpenCV's own warnings on a failed open: our message replaces them
    try:
        capture = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
    finally:
        cv2.setLogLevel(level)
    return capture


def _codec_in_header(path: Path) -> str | None:
    """The codec a video's container names, read from its bytes (AVI, MP4/MOV, Matroska), or None.

    Only used to word the message when FFmpeg cannot open the file.
    """
    try:
        with open(path, "rb") as handle:
            head = handle.read(1 << 20)
            handle.seek(max(0, path.stat().st_size - (1 << 20)))
            tail = handle.read()
    except OSError:
        return None
    for data in (head, tail):
        match = re.search(rb"strh.{4}vids(.{4})", data, re.DOTALL)  # AVI: the video stream's handler
        if match:
            return match.group(1).decode("latin-1").strip("\x00 ") or None
        at = data.find(b"stsd")  # MP4/MOV: the first sample description's format
        if at >= 0 and len(data) >= at + 20:
            return data[at + 16:at + 20].decode("latin-1").strip("\x00 ") or None
        match = re.search(rb"\x86[\x80-\xff](V_[A-Za-z0-9/_.]+)", data)  # Matroska: CodecID
        if match:
            return match.group(1).decode("ascii")
    return None


def _open_video(path: Path) -> Clip:
    if not path.is_file():
        raise InputError(f"{path} does not exist" if not path.exists() else f"{path} is not a file")
    if path.stat().st_size == 0:
        raise InputError(f"{path.name} is empty")
    capture = _open_capture(str(path))
    try:
        if not capture.isOpened():
            codec = _codec_in_header(path)
            if codec:
                raise InputError(f"cannot read {path.name}: its video codec {codec!r} is not one OpenCV's FFmpeg "
                                 "can decode, or the file is damaged; convert it (to H.264, MJPEG or PNG frames)")
            raise InputError(f"cannot read {path.name}: OpenCV's FFmpeg does not recognise it as a video "
                             "(not a video, or a damaged or truncated one)")
        count = int(capture.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
        fps = float(capture.get(cv2.CAP_PROP_FPS) or 0.0) or None
        fourcc = int(capture.get(cv2.CAP_PROP_FOURCC) or 0)
        ok, image = capture.read()
    finally:
        capture.release()
    if not ok or image is None:
        raise InputError(f"cannot read {path.name}: no frame of it could be decoded (a damaged file, or a codec "
                         "OpenCV's FFmpeg cannot decode)")
    codec = fourcc.to_bytes(4, "little").decode("latin-1").strip("\x00 ") if fourcc else None
    count = max(count, 1)
    info = ClipInfo(str(path), path.name, "video", 0, count - 1, len(str(count)),
                    (int(image.shape[1]), int(image.shape[0])), fps, codec)
    return Clip(info)


def _sequence_files(folder: Path, prefix: str | None, suffix: str | None) -> dict[int, Path]:
    """Frame number -> file for the numbered files in ``folder`` with this prefix and suffix (any, if None)."""
    groups: dict[tuple[str, str], dict[int, Path]] = {}
    for entry in sorted(folder.iterdir()):
        parts = sequence_parts(entry.name) if entry.is_file() and not entry.name.startswith(".") else None
        if parts is None:
            continue
        p, number, _, s = parts
        if (prefix is None or p == prefix) and (suffix is None or s.lower() == suffix.lower()):
            groups.setdefault((p, s.lower()), {})[number] = entry
    if prefix is None and len(groups) > 1:
        names = ", ".join(f"{p}####{s}" for p, s in sorted(groups))
        raise InputError(f"{folder} holds more than one numbered sequence ({names}); give one as "
                         f"{folder / (sorted(groups)[0][0] + '####' + sorted(groups)[0][1])}")
    return next(iter(groups.values()), {})


def _open_sequence(path: Path) -> Clip:
    if path.is_dir():
        folder, prefix, suffix = path, None, None
    else:
        folder = path.parent
        pieces = _HASHES.split(path.name)
        if len(pieces) != 2:
            raise InputError(f"{path.name}: a sequence pattern has one run of # for the frame number, "
                             "e.g. frames/####.png")
        prefix, suffix = pieces
        if not folder.is_dir():
            raise InputError(f"the folder {folder} of {path.name} does not exist")
    files = _sequence_files(folder, prefix, suffix)
    if not files:
        raise InputError(f"no numbered frames match {path}" if prefix is not None else
                         f"no numbered frames (e.g. 0001.png) in {folder}")
    numbers = sorted(files)
    first_file = files[numbers[0]]
    p, _, width, s = sequence_parts(first_file.name)
    pattern_name = p + "#" * width + s
    # A pattern of digits alone ("####.png") names nothing: its folder does.
    name = pattern_name if p else f"{folder.resolve().name}/{pattern_name}"
    try:
        gray = to_gray8(read_image(first_file))
    except UnreadableImageError as error:
        raise InputError(f"the sequence's first frame cannot be read: {error}") from None
    digits = max(width, len(str(numbers[-1])))
    info = ClipInfo(str(folder / pattern_name), name, "sequence", numbers[0], numbers[-1], digits, (gray.shape[1], gray.shape[0]))
    return Clip(info, files)


def open_clip(path: str | os.PathLike) -> Clip:
    """Open a video file, a ``####`` sequence pattern or a folder of numbered frames.

    Reads the first frame, so a file FFmpeg cannot decode is refused here, before any work.
    Raises:
        InputError: missing, empty, not a video, a codec OpenCV's FFmpeg lacks, no numbered frames, or
            a folder with two sequences; each in one sentence.
    """
    path = Path(path)
    if is_sequence_pattern(path) or path.is_dir():
        return _open_sequence(path)
    return _open_video(path)
