"""Detection through a clip: the same points as stills, tracking as exact as detection, the truth.

The stored clip (tests/data/video/SOURCE.md) has its truth per frame: the board's pose at the middle
of each exposure. The references are independent of the code under test: ``detect_photos`` on the
frames written out as PNG stills, ``detect_in_gray`` on each decoded frame, and the truth.
"""
import re
import threading

import cv2
import numpy as np
import pytest

from video_clips import CLIP, SPEC, clip_report, decoded_frames, noise_frames, truth, write_video
from zhang_calib.core.solve.calibrate import calibrate
from zhang_calib.core.lens.distortion import FULL_ORDER
from zhang_calib.detect import (ClipDetectionReport, DetectionCancelledError, NoUsablePhotosError, detect_clip,
                                detect_in_gray, detect_photos)
from zhang_calib.core.views import BLURRED, NEAR_DUPLICATE, NOT_CHOSEN, NOT_DETECTED
from zhang_calib.detect.frame_choice import CHOSEN
from zhang_calib.detect.photo import place_chessboard
from zhang_calib.detect.synthetic_clip import truth_points
from zhang_calib.detect.video import DETECTED_BY_SEARCH, TRACKED


@pytest.fixture(scope="module")
def frames():
    return decoded_frames(CLIP)


@pytest.fixture(scope="module")
def report():
    return clip_report()


@pytest.fixture(scope="module")
def first_two_seconds():
    """Frames 0-59 with full detection on every 5th, so that many frames are found both ways."""
    return detect_clip(CLIP, SPEC, end=59, key_every=5)


def _by_number(report):
    return {r.number: r for r in report.frames if r.points is not None}


def test_every_frame_read_has_a_status_and_a_unique_stable_name(report):
    names = [p.view_name for p in report.photos]
    assert names == [f"board-6s.mp4#{k:03d}" for k in range(180)]
    assert {p.status for p in report.photos} <= {CHOSEN, BLURRED, NEAR_DUPLICATE, NOT_CHOSEN, NOT_DETECTED}
    chosen = [p.view_name for p in report.photos if p.status == CHOSEN]
    assert [v.name for v in report.observations.views] == chosen  # clip order
    assert report.observations.image_size == (640, 480)
    assert all(p.point_count == 54 for p in report.photos if p.status == CHOSEN)
    assert report.stats.searches < 30 and report.stats.tracked > 140  # tracked, not searched, frame after frame


def test_chosen_frames_equal_the_extracted_stills(first_two_seconds, frames, tmp_path_factory):
    """A chosen frame's view has the corners and precisions that frame gives as a still: both placed
    by the point-symmetry fit, the clip's from the scan's cornerSubPix corners (tracked or found by
    full detection), the still's from its own."""
    folder = tmp_path_factory.mktemp("stills")
    for k in range(60):
        cv2.imwrite(str(folder / f"f_{k:04d}.png"), frames[k])
    stills = detect_photos([folder], SPEC, workers=1)
    still = {int(v.name[2:6]): v for v in stills.observations.views}
    how = {r.name: r.how for r in first_two_seconds.frames}
    views = first_two_seconds.observations.views
    assert len(views) >= 4 and {how[v.name] for v in views} == {DETECTED_BY_SEARCH, TRACKED}
    for view in views:
        expected = still[int(view.name.rsplit("#", 1)[1])]
        assert np.abs(view.image_points - expected.image_points).max() <= 0.02, view.name
        assert view.point_std_px is not None
        assert np.allclose(view.point_std_px, expected.point_std_px, rtol=0.05), view.name
    # and so would every other sharp frame, had it been chosen
    status = {p.view_name: p.status for p in first_two_seconds.photos}
    sharp = [r for r in first_two_seconds.frames if r.points is not None and status[r.name] != BLURRED]
    assert len(sharp) >= 30
    for r in sharp:
        placed, _ = place_chessboard(frames[r.number], r.points, SPEC)
        assert np.abs(placed - still[r.number].image_points).max() <= 0.02, r.name


def test_a_sequence_gives_the_video_s_views(first_two_seconds, frames, tmp_path_factory):
    folder = tmp_path_factory.mktemp("sequence")
    for k in range(60):
        cv2.imwrite(str(folder / f"plate.{k:04d}.png"), frames[k])
    sequence = detect_clip(folder / "plate.####.png", SPEC, key_every=5)
    assert sequence.photos[7].view_name == "plate.####.png#0007"
    video = _by_number(first_two_seconds)
    seq = _by_number(sequence)
    assert seq.keys() == video.keys()
    for number, r in seq.items():
        assert r.how == video[number].how
        assert np.abs(r.points - video[number].points).max() <= 0.02, number


def test_tracked_frames_agree_with_full_detection(report, frames):
    """Every sharp tracked frame (the ones frame choice may use) against full detection on that frame,
    both stopping at cornerSubPix as the scan does (the chosen frames are placed by the symmetry fit
    afterwards: test_chosen_frames_equal_the_extracted_stills).

    Blurred frames are left out of the assertion: on a smeared corner cornerSubPix has a flat optimum,
    so its answer depends on where it starts (docs/video.md has the figures).
    """
    status = {p.view_name: p.status for p in report.photos}
    sharp = [r for r in report.frames if r.how == TRACKED and status[r.name] != BLURRED]
    assert len(sharp) > 90
    worst = []
    for r in sharp[::3]:
        points, ids = detect_in_gray(frames[r.number], SPEC, symmetry=False)
        assert np.array_equal(ids, r.ids)
        worst.append(np.abs(points - r.points).max())
    assert max(worst) <= 0.1, max(worst)


def test_chosen_frames_are_close_to_the_truth(report):
    """The chosen frames, placed by the point-symmetry fit, against the truth (measured: median
    0.014 px, worst 0.049 px; at the scan's cornerSubPix corners median 0.050 px, worst 0.21 px)."""
    t = truth()
    errors = [np.linalg.norm(v.image_points - truth_points(t, int(v.name.rsplit("#", 1)[1])), axis=1)
              for v in report.observations.views]
    assert np.median(np.concatenate(errors)) < 0.03
    assert max(e.max() for e in errors) < 0.1


def test_the_calibration_of_the_chosen_frames_finds_the_camera(report):
    t = truth()
    cal = calibrate(report.observations)
    K = np.array(t["K"])
    expected = {"fx": K[0, 0], "fy": K[1, 1], "cx": K[0, 2], "cy": K[1, 2], "k1": t["distortion"]["k1"],
                "k2": t["distortion"]["k2"]}
    actual = {"fx": cal.fx, "fy": cal.fy, "cx": cal.cx, "cy": cal.cy, **cal.distortion}
    for name, value in expected.items():
        assert abs(actual[name] - value) < 3 * cal.std[name], (name, actual[name], value, cal.std[name])
    assert set(FULL_ORDER) >= set(cal.distortion)


def test_every_start_and_end_select_frames_by_number():
    report = detect_clip(CLIP, SPEC, every=3, start=30, end=89, max_frames=5)
    assert [p.view_name for p in report.photos] == [f"board-6s.mp4#{k:03d}" for k in range(30, 90, 3)]
    assert len(report.observations.views) <= 5


def test_progress_and_cancel():
    calls, cancel = [], threading.Event()

    def progress(done, total, name):
        calls.append((done, total, name))
        if done == 10:
            cancel.set()

    with pytest.raises(DetectionCancelledError, match="^detection cancelled after 10 of 60 frames$") as caught:
        detect_clip(CLIP, SPEC, end=59, progress=progress, cancel=cancel)
    assert calls == [(k, 60, f"board-6s.mp4#{k - 1:03d}") for k in range(1, 11)]
    assert len(caught.value.report.photos) == 10


def test_a_clip_without_a_board_is_refused_with_its_table(tmp_path):
    write_video(tmp_path / "noise.avi", noise_frames(30))
    with pytest.raises(NoUsablePhotosError) as caught:
        detect_clip(tmp_path / "noise.avi", SPEC)
    stats = caught.value.report.stats
    # Looked for on frames 0, 1, 3, 7, 15, 23 (waits of 1, 2, 4, then 8): the fourth look is a full one.
    assert (stats.searches, stats.quick_looks) == (1, 5)
    assert str(caught.value) == ("the chessboard 9 x 6 inner corners, square 25 mm was not found in noise.avi "
                                 "(1 full detection and 5 quick looks in the 30 frames read); check the pattern "
                                 "options (or --board)")
    assert caught.value.report.count(NOT_DETECTED) == 30
    table = caught.value.report.table()
    assert "not searched: no board seen yet; the next look is 1 frame(s) on" in table
    assert "no chessboard in a quick look" in table


def test_detect_photos_reads_a_lone_video_as_a_clip(frames, tmp_path):
    write_video(tmp_path / "short.avi", frames[40:60])
    report = detect_photos([tmp_path / "short.avi"], SPEC)
    assert isinstance(report, ClipDetectionReport) and report.observations.views[0].name.startswith("short.avi#")


def test_a_video_among_photos_is_refused(tmp_path):
    from zhang_calib.core.errors import InputError

    with pytest.raises(InputError, match=re.escape(f"{CLIP} is a video: give it alone, not with photos or other clips")):
        detect_photos([CLIP, tmp_path], SPEC)
