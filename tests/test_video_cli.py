"""`detect` and `calibrate` on clips: the table, the files, and every refusal as one line with exit 2.

A refused run must leave nothing behind: neither the output nor a partial file of ours.
"""
import re

import pytest

from video_clips import CLIP, noise_frames, write_video
from zhang_calib.cli import build_parser, main
from zhang_calib.core.io import load_calibration, load_observations
from zhang_calib.core.options import DEFAULT_MAX_FRAMES

PATTERN = ["--pattern", "chessboard", "--cols", "9", "--rows", "6", "--square", "25mm"]


def test_detect_a_clip_writes_the_chosen_frames(tmp_path, capsys):
    out = tmp_path / "obs.json"
    assert main(["detect", str(CLIP), *PATTERN, "-o", str(out), "--end", "89", "--max-frames", "6"]) == 0
    printed = capsys.readouterr().out
    lines = printed.splitlines()
    assert lines[0].split() == ["name", "status", "points", "reason"]
    chosen = [line.split()[0] for line in lines if "  detected  " in line]
    summary = re.search(r"^(\d) of 90 frames chosen \(\d+ blurred, \d+ near duplicate", printed, re.M)
    assert summary and 3 <= len(chosen) == int(summary.group(1)) <= 6
    obs = load_observations(out)
    assert [v.name for v in obs.views] == chosen and all(n.startswith("board-6s.mp4#0") for n in chosen)


def test_calibrate_a_clip(tmp_path, capsys):
    out = tmp_path / "cal.json"
    assert main(["calibrate", str(CLIP), *PATTERN, "-o", str(out), "--every", "2", "--max-frames", "10",
                 "--model", "radial3", "--observations-out", str(tmp_path / "obs.json")]) == 0
    cal = load_calibration(out)
    assert cal.model == "radial3" and 3 <= len(cal.views) <= 10
    assert all(int(v.name.rsplit("#", 1)[1]) % 2 == 0 for v in cal.views)  # every 2nd frame, from 0
    assert [v.name for v in load_observations(tmp_path / "obs.json").views] == [v.name for v in cal.views]


def _refused(tmp_path, capsys, argv, message):
    before = set(tmp_path.iterdir())
    out = tmp_path / "out.json"
    assert main([*argv, "-o", str(out)]) == 2
    assert capsys.readouterr().err.strip().splitlines()[-1] == f"error: {message}"
    assert set(tmp_path.iterdir()) == before  # no output, no partial file


@pytest.mark.parametrize("options, message", [
    (["--every", "0"], "--every must be a whole number of frames, 1 or more (1 = every frame), not 0"),
    (["--start", "500"], "--start 500 is outside the clip: board-6s.mp4 has frames 0 to 179"),
    (["--start", "50", "--end", "10"], "--end 10 is before --start 50"),
    (["--max-frames", "0"], "--max-frames must be a whole number of frames, 1 or more, not 0"),
    (["--debug-dir", "dbg"], "--debug-dir draws photos only, not a clip's frames; leave it out for a clip"),
])
@pytest.mark.parametrize("command", ["detect", "calibrate"])
def test_bad_frame_options_are_refused(tmp_path, capsys, command, options, message):
    _refused(tmp_path, capsys, [command, str(CLIP), *PATTERN, *options], message)


def test_clip_options_on_photos_are_refused(tmp_path, capsys):
    photo = tmp_path / "a.jpg"
    photo.write_bytes(b"\xff\xd8\xff")
    _refused(tmp_path, capsys, ["detect", str(photo), *PATTERN, "--every", "2", "--end", "9"],
             "--every, --end only work on one video or image sequence, not on photos")


def test_a_truncated_clip_is_refused_after_reading(tmp_path, capsys):
    data = write_video(tmp_path / "full.avi", noise_frames(40)).read_bytes()
    (tmp_path / "cut.avi").write_bytes(data[:len(data) // 2])
    (tmp_path / "full.avi").unlink()
    from video_clips import decoded_frames

    readable = len(decoded_frames(tmp_path / "cut.avi"))
    _refused(tmp_path, capsys, ["calibrate", str(tmp_path / "cut.avi"), *PATTERN],
             f"cut.avi ends after frame {readable - 1}, but its header announces 40 frames: the file is truncated or "
             f"damaged; copy it again, or give --end {readable - 1}")


def test_an_unsupported_codec_and_a_clip_without_a_board(tmp_path, capsys):
    data = write_video(tmp_path / "noise.avi", noise_frames(12)).read_bytes()
    (tmp_path / "odd.avi").write_bytes(data.replace(b"MJPG", b"ZZZZ"))
    _refused(tmp_path, capsys, ["detect", str(tmp_path / "odd.avi"), *PATTERN],
             "cannot read odd.avi: its video codec 'ZZZZ' is not one OpenCV's FFmpeg can decode, or the file is "
             "damaged; convert it (to H.264, MJPEG or PNG frames)")
    before = set(tmp_path.iterdir())
    assert main(["calibrate", str(tmp_path / "noise.avi"), *PATTERN, "-o", str(tmp_path / "cal.json")]) == 2
    captured = capsys.readouterr()
    assert re.fullmatch(r"error: the chessboard 9 x 6 inner corners, square 25 mm was not found in noise.avi "
                        r"\(\d full detections? and \d quick looks? in the 12 frames read\); check the pattern options "
                        r"\(or --board\)",
                        captured.err.strip().splitlines()[-1])
    assert captured.out.splitlines()[1].startswith("noise.avi#00")  # the table, printed before the error
    assert set(tmp_path.iterdir()) == before


def test_the_help_gives_the_default_frame_choice_uses():
    detect = build_parser()._subparsers._group_actions[0].choices["detect"]
    text = detect.format_help()
    assert f"(default {DEFAULT_MAX_FRAMES})" in " ".join(text.split())
