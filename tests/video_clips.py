"""Clips for the video tests: the stored synthetic clip, and small ones written on the spot."""
import functools
import json
from pathlib import Path

import cv2
import numpy as np

from zhang_calib.core.files import atomic_path
from zhang_calib.core.patterns import BoardSpec

DATA = Path(__file__).parent / "data" / "video"
CLIP = DATA / "board-6s.mp4"
SPEC = BoardSpec("chessboard", 9, 6, "25mm")


def truth() -> dict:
    return json.loads((DATA / "board-6s.truth.json").read_text())


def write_video(path: Path, frames, fourcc: str = "MJPG", fps: float = 30.0) -> Path:
    """Write (H, W) uint8 frames with OpenCV's FFmpeg, atomically (the way every file of ours is written)."""
    frames = list(frames)
    height, width = frames[0].shape
    with atomic_path(path) as tmp:
        writer = cv2.VideoWriter(str(tmp), cv2.CAP_FFMPEG, cv2.VideoWriter_fourcc(*fourcc), fps, (width, height), True)
        assert writer.isOpened()
        for frame in frames:
            writer.write(cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR))
        writer.release()
    return path


def decoded_frames(path: Path, count: int | None = None) -> list[np.ndarray]:
    """The first `count` frames (all when None) as OpenCV decodes them, grey."""
    capture = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
    frames = []
    while count is None or len(frames) < count:
        ok, image = capture.read()
        if not ok:
            break
        frames.append(cv2.cvtColor(image, cv2.COLOR_BGR2GRAY))
    capture.release()
    return frames


def noise_frames(count: int, size=(320, 240), seed: int = 0) -> list[np.ndarray]:
    """Frames of smooth grey noise: no board anywhere."""
    rng = np.random.default_rng(seed)
    width, height = size
    return [cv2.GaussianBlur(rng.integers(0, 255, (height, width), dtype=np.uint8), (0, 0), 3) for _ in range(count)]


@functools.lru_cache(maxsize=1)
def clip_report():
    """``detect_clip`` on the stored clip with its defaults: made once per test run, shared by the files."""
    from zhang_calib.detect import detect_clip

    return detect_clip(CLIP, SPEC)
