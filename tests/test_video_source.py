"""Reading clips: videos and image sequences, frame numbers and names, refusals, bounded memory.

References are independent: OpenCV's own VideoCapture read frame by frame, and files written here.
"""
import re
import threading
import tracemalloc

import cv2
import numpy as np
import pytest

from video_clips import CLIP, decoded_frames, noise_frames, write_video
from zhang_calib.core.errors import InputError
from zhang_calib.core.views import UNREADABLE, WRONG_SIZE
from zhang_calib.detect import frame_view_name, is_clip_input, open_clip, sequence_pattern_of
from zhang_calib.detect.clip_source import QUEUE_FRAMES


@pytest.fixture(scope="module")
def reference_frames():
    return decoded_frames(CLIP)


def test_the_stored_clip_is_described():
    info = open_clip(CLIP).info
    assert (info.name, info.kind, info.first, info.last, info.image_size, info.fps) == \
        ("board-6s.mp4", "video", 0, 179, (640, 480), 30.0)
    assert info.digits == 3 and info.codec == "FMP4"  # MPEG-4 part 2, as OpenCV wrote it


def test_view_names_are_clip_and_padded_frame_number():
    assert frame_view_name("shot.mp4", 120, 4) == "shot.mp4#0120"
    names = [frame_view_name("shot.mp4", n, 4) for n in (7, 120, 1799)]
    assert names == sorted(names) == ["shot.mp4#0007", "shot.mp4#0120", "shot.mp4#1799"]


def test_frames_are_the_pixels_opencv_decodes(reference_frames):
    clip = open_clip(CLIP)
    numbers = clip.frame_numbers(start=5, end=40, every=7)
    assert numbers == [5, 12, 19, 26, 33, 40]
    frames = list(clip.frames(numbers))
    assert [f.number for f in frames] == numbers
    for f in frames:
        assert np.array_equal(f.gray, reference_frames[f.number])


@pytest.mark.parametrize("kwargs, message", [
    ({"every": 0}, "--every must be a whole number of frames, 1 or more (1 = every frame), not 0"),
    ({"start": 500}, "--start 500 is outside the clip: board-6s.mp4 has frames 0 to 179"),
    ({"end": 180}, "--end 180 is outside the clip: board-6s.mp4 has frames 0 to 179"),
    ({"start": -1}, "--start -1 is outside the clip: board-6s.mp4 has frames 0 to 179"),
    ({"start": 50, "end": 20}, "--end 20 is before --start 50"),
])
def test_frame_ranges_outside_the_clip_are_refused(kwargs, message):
    with pytest.raises(InputError, match=f"^{re.escape(message)}$"):
        open_clip(CLIP).frame_numbers(**kwargs)


@pytest.fixture
def sequence(tmp_path, reference_frames):
    """Frames 1001.. of the clip as shot_1001.png ..., with one number missing, and a stray file."""
    folder = tmp_path / "plate"
    folder.mkdir()
    for k in range(12):
        if k != 4:
            cv2.imwrite(str(folder / f"shot_{1001 + k:04d}.png"), reference_frames[k])
    (folder / "notes.txt").write_text("not a frame")
    return folder


def test_a_sequence_by_pattern_and_by_folder(sequence, reference_frames):
    for path in (sequence / "shot_####.png", sequence):
        clip = open_clip(path)
        info = clip.info
        assert (info.name, info.kind, info.first, info.last, info.digits) == ("shot_####.png", "sequence", 1001, 1012, 4)
        numbers = clip.frame_numbers(every=2)
        assert numbers == [1001, 1003, 1007, 1009, 1011]  # 1005 has no file
        for f in clip.frames(numbers):
            assert np.array_equal(f.gray, reference_frames[f.number - 1001])
    assert sequence_pattern_of(sequence / "shot_1001.png") == str(sequence / "shot_####.png")


def test_a_sequence_of_bare_numbers_is_named_by_its_folder(tmp_path, reference_frames):
    folder = tmp_path / "frames"
    folder.mkdir()
    for k in range(3):
        cv2.imwrite(str(folder / f"{k:04d}.png"), reference_frames[k])
    assert open_clip(folder / "####.png").info.name == "frames/####.png"


def test_a_folder_with_two_sequences_is_refused(sequence, reference_frames):
    cv2.imwrite(str(sequence / "other_0001.png"), reference_frames[0])
    with pytest.raises(InputError, match=re.escape(f"{sequence} holds more than one numbered sequence "
                                                   f"(other_####.png, shot_####.png); give one as {sequence / 'other_####.png'}")):
        open_clip(sequence)


def test_frames_of_another_size_or_unreadable_are_reported_not_fatal(sequence):
    cv2.imwrite(str(sequence / "shot_1013.png"), np.zeros((100, 100), np.uint8))
    (sequence / "shot_1014.png").write_bytes(b"not a png")
    clip = open_clip(sequence)
    frames = list(clip.frames(clip.frame_numbers(start=1012)))
    assert [(f.number, f.status) for f in frames] == [(1012, ""), (1013, WRONG_SIZE), (1014, UNREADABLE)]
    assert frames[1].problem == ("100 x 100 px, but the sequence's first frame is 640 x 480; all frames of one "
                                 "calibration must share one size")


def test_what_is_a_clip(tmp_path, sequence):
    assert is_clip_input([CLIP]) and is_clip_input([sequence / "shot_####.png"])
    assert not is_clip_input([sequence]) and is_clip_input([sequence], frame_options=True)
    assert not is_clip_input([CLIP, CLIP])


# ---- refusals -------------------------------------------------------------------------------------


def _avi(tmp_path, count=40):
    return write_video(tmp_path / "clip.avi", noise_frames(count))


def test_a_missing_empty_or_foreign_file_is_refused(tmp_path):
    with pytest.raises(InputError, match=re.escape(f"{tmp_path / 'gone.mp4'} does not exist")):
        open_clip(tmp_path / "gone.mp4")
    (tmp_path / "empty.mp4").write_bytes(b"")
    with pytest.raises(InputError, match="^empty.mp4 is empty$"):
        open_clip(tmp_path / "empty.mp4")
    (tmp_path / "notes.mov").write_text("these are notes, not a film\n" * 50)
    with pytest.raises(InputError, match=re.escape("cannot read notes.mov: OpenCV's FFmpeg does not recognise it as a "
                                                   "video (not a video, or a damaged or truncated one)")):
        open_clip(tmp_path / "notes.mov")


def test_a_truncated_mp4_is_refused_when_opened(tmp_path):
    data = CLIP.read_bytes()  # OpenCV writes the MP4 index (moov) last: half a file has none
    (tmp_path / "half.mp4").write_bytes(data[:len(data) // 2])
    with pytest.raises(InputError, match=re.escape("cannot read half.mp4: OpenCV's FFmpeg does not recognise it")):
        open_clip(tmp_path / "half.mp4")


def test_a_truncated_avi_is_refused_when_its_frames_run_out(tmp_path):
    data = _avi(tmp_path).read_bytes()
    (tmp_path / "cut.avi").write_bytes(data[:len(data) // 2])
    readable = len(decoded_frames(tmp_path / "cut.avi"))  # what OpenCV itself still decodes
    assert 5 < readable < 35
    clip = open_clip(tmp_path / "cut.avi")
    assert clip.info.frame_count == 40  # the header still announces them all
    with pytest.raises(InputError, match=re.escape(
            f"cut.avi ends after frame {readable - 1}, but its header announces 40 frames: the file is truncated or "
            f"damaged; copy it again, or give --end {readable - 1}")):
        list(clip.frames(clip.frame_numbers()))
    assert len(list(clip.frames(clip.frame_numbers(end=readable - 1)))) == readable  # the part before is fine


def test_an_unsupported_codec_is_named(tmp_path):
    data = _avi(tmp_path).read_bytes()
    assert data.count(b"MJPG") == 2  # the stream header's handler and the bitmap header's compression
    (tmp_path / "odd.avi").write_bytes(data.replace(b"MJPG", b"ZZZZ"))
    with pytest.raises(InputError, match=re.escape("cannot read odd.avi: its video codec 'ZZZZ' is not one OpenCV's "
                                                   "FFmpeg can decode, or the file is damaged; convert it")):
        open_clip(tmp_path / "odd.avi")


# ---- streaming ------------------------------------------------------------------------------------


def _peak_bytes_reading(clip, numbers) -> int:
    tracemalloc.start()
    try:
        for frame in clip.frames(numbers):
            frame.gray.mean()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_reading_holds_a_few_frames_whatever_the_length():
    """numpy's allocations are traced: a decoded frame is 0.9 MB in colour, 0.3 MB grey. At most the
    queue's grey frames, the one being converted and the one being read are alive at once."""
    clip = open_clip(CLIP)
    grey, colour = 640 * 480, 640 * 480 * 3
    bound = (QUEUE_FRAMES + 3) * grey + 2 * colour  # 4 MB; all 180 grey frames would be 55 MB
    for end in (29, 179):
        peak = _peak_bytes_reading(clip, clip.frame_numbers(end=end))
        assert peak < bound, (end, peak, bound)


def test_stopping_early_stops_the_reading_thread():
    clip = open_clip(CLIP)
    frames = clip.frames(clip.frame_numbers())
    assert next(frames).number == 0
    frames.close()
    assert not [t for t in threading.enumerate() if t.name == "zhang_calib clip reader"]
