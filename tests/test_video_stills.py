"""detect/clip_stills.py: a video's frames as lossless stills (each view camera's picture), found again."""
import cv2
import numpy as np
import pytest

from video_clips import CLIP, write_video
from zhang_calib.core.errors import InputError
from zhang_calib.detect.clip_stills import still_paths


def _decoded_colour(path, count):
    capture = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
    frames = [capture.read()[1] for _ in range(count)]
    capture.release()
    return frames


def test_a_videos_stills_are_its_decoded_frames_and_are_written_once(tmp_path):
    stills = still_paths(CLIP, [40, 3, 12], tmp_path)
    assert sorted(stills) == [3, 12, 40]
    decoded = _decoded_colour(CLIP, 41)
    for number, path in stills.items():
        assert path.endswith(f"board-6s.mp4.{number:03d}.png" if number < 100 else ".png")
        assert np.array_equal(cv2.imread(path, cv2.IMREAD_UNCHANGED), decoded[number]), number
    when = {n: (tmp_path / p).stat().st_mtime_ns for n, p in stills.items()}
    assert still_paths(CLIP, [3, 12, 40], tmp_path) == stills
    assert {n: (tmp_path / p).stat().st_mtime_ns for n, p in stills.items()} == when
    assert not list(tmp_path.rglob("*zhang-partial*"))


def test_a_sequences_stills_are_its_own_files(tmp_path):
    frames = [np.full((48, 64), 20 * k, np.uint8) for k in range(4)]
    for k, frame in enumerate(frames):
        cv2.imwrite(str(tmp_path / f"plate.{k + 7:04d}.png"), frame)
    stills = still_paths(tmp_path / "plate.####.png", [8, 10], tmp_path / "cache")
    assert stills == {8: str(tmp_path / "plate.0008.png"), 10: str(tmp_path / "plate.0010.png")}
    assert not (tmp_path / "cache").exists()


def test_a_frame_past_the_end_is_refused(tmp_path):
    video = write_video(tmp_path / "short.avi", [np.full((48, 64), 9 * k, np.uint8) for k in range(5)])
    with pytest.raises(InputError, match=r"^frame 9 is outside the clip: short.avi has frames 0 to 4$"):
        still_paths(video, [2, 9], tmp_path / "cache")
