"""Detection on real photos as users have them (OpenCV's left01..13, 9 x 6 inner corners).

There is no truth for real photos. The point-symmetry refinement (detect/corner_symmetry.py) moves
corners away from cornerSubPix's only where that makes them fit the calibration better.
"""
import re
import shutil
import threading
from pathlib import Path

import cv2
import numpy as np
import pytest

from test_detect_image_io import jpeg_with_orientation
from zhang_calib.core.solve.calibrate import calibrate
from zhang_calib.core.patterns import BoardSpec
from zhang_calib.core.views import DETECTED, NOT_DETECTED, UNREADABLE, WRONG_SIZE
from zhang_calib.detect import DetectionCancelledError, NoUsablePhotosError, detect_photos

LEFT = Path(__file__).parent / "data" / "opencv-left"
SPEC = BoardSpec("chessboard", 9, 6, "25mm")


@pytest.fixture(scope="module")
def left_report():
    return detect_photos([LEFT], SPEC, workers=1)


def test_every_sample_photo_detected(left_report):
    photos = {p.view_name: p for p in left_report.photos}
    jpgs = sorted(p.name for p in LEFT.glob("*.jpg"))
    assert [v.name for v in left_report.observations.views] == jpgs  # names are file names, photo order
    assert all(photos[n].status == DETECTED and photos[n].point_count == 54 for n in jpgs)
    # The folder's SOURCE.md is not an image by its suffix: passed over, not reported as a bad photo.
    assert sorted(photos) == jpgs and left_report.warnings == []
    assert left_report.observations.image_size == (640, 480)


def test_corners_moved_from_cornersubpix_fit_better(left_report):
    """Corners the symmetry fit moves by more than 0.1 px from cornerSubPix's (the refinement before it)
    fit the calibration better: their RMS residual drops, and most of them improve one by one (measured:
    352 of 648 corners move, up to 0.45 px; 243 improve; the calibration's RMS drops from 0.194 to 0.160 px)."""
    from zhang_calib.core.options import CalibrationOptions
    from zhang_calib.core.types import Observations, View
    from zhang_calib.detect.chessboard import chessboard_half_window
    from zhang_calib.detect.refine import refine_corners, square_size_px

    obs = left_report.observations
    before = []
    for view in obs.views:
        gray = cv2.imread(str(LEFT / view.name), cv2.IMREAD_GRAYSCALE)
        half = chessboard_half_window(square_size_px(SPEC.object_points(), view.image_points, SPEC.square))
        before.append(View(view.name, refine_corners(gray, view.image_points, half), view.point_ids))
    options = CalibrationOptions(model="brown", weigh_points=False)
    new = calibrate(obs, options)
    old = calibrate(Observations(obs.image_size, obs.board, before), options)
    assert new.rms_px < 0.9 * old.rms_px
    moved_old, moved_new = [], []
    for v_old, v_new, r_old, r_new in zip(before, obs.views, old.views, new.views):
        moved = np.linalg.norm(v_old.image_points - v_new.image_points, axis=1) > 0.1
        moved_old.append(np.linalg.norm(r_old.residuals[moved], axis=1))
        moved_new.append(np.linalg.norm(r_new.residuals[moved], axis=1))
    moved_old, moved_new = np.concatenate(moved_old), np.concatenate(moved_new)
    assert len(moved_new) > 100
    assert np.sqrt(np.mean(moved_new ** 2)) < 0.85 * np.sqrt(np.mean(moved_old ** 2))
    assert np.mean(moved_new < moved_old) > 0.6


def test_point_zero_is_at_the_black_corner_square(left_report):
    """The canonical order: the first inner square (points 0, 1, 9, 10) is black, the last one white."""
    for view in left_report.observations.views:
        gray = cv2.imread(str(LEFT / view.name), cv2.IMREAD_GRAYSCALE)
        g = view.image_points.reshape(6, 9, 2)
        first = g[:2, :2].reshape(-1, 2).mean(axis=0)
        last = g[-2:, -2:].reshape(-1, 2).mean(axis=0)
        assert gray[int(first[1]), int(first[0])] + 60 < gray[int(last[1]), int(last[0])], view.name
        row, col = g[0, -1] - g[0, 0], g[-1, 0] - g[0, 0]
        assert row[0] * col[1] - row[1] * col[0] > 0  # seen from the front


@pytest.fixture(scope="module")
def messy_folder(tmp_path_factory):
    """Photos as users have them: a non-ASCII folder, an EXIF-rotated JPEG, a corrupt file, a text
    file, a photo of another size and a photo without the board, among good ones."""
    folder = tmp_path_factory.mktemp("photos") / "Aufnahmen äöü 写真"
    folder.mkdir()
    for n in ("01", "02", "03", "04", "05", "06", "09", "11"):
        shutil.copy(LEFT / f"left{n}.jpg", folder / f"left{n}.jpg")
    upright = cv2.imread(str(LEFT / "left12.jpg"), cv2.IMREAD_GRAYSCALE)
    stored = cv2.rotate(upright, cv2.ROTATE_90_COUNTERCLOCKWISE)  # a phone stores it sideways ...
    ok, encoded = cv2.imencode(".jpg", stored, [cv2.IMWRITE_JPEG_QUALITY, 100])
    (folder / "rotated by phone.jpg").write_bytes(jpeg_with_orientation(encoded.tobytes(), 6))  # ... and says so
    (folder / "corrupt.jpg").write_bytes(b"\xff\xd8\xff\xe0" + bytes(range(256)) * 20)
    (folder / "notes.txt").write_text("shot on tuesday")
    big = cv2.resize(cv2.imread(str(LEFT / "left13.jpg")), (800, 600), interpolation=cv2.INTER_CUBIC)
    cv2.imencode(".png", big)[1].tofile(str(folder / "left13 big.png"))
    empty = cv2.imread(str(LEFT / "left07.jpg"), cv2.IMREAD_GRAYSCALE)
    empty[:, 120:] = 128  # the board is in the right part of the frame
    cv2.imencode(".png", empty)[1].tofile(str(folder / "no board.png"))
    return folder


def test_messy_folder_reported_and_the_rest_calibrated(messy_folder, tmp_path):
    report = detect_photos([messy_folder], SPEC, workers=1, cache_dir=tmp_path / "cache")
    status = {p.view_name: (p.status, p.reason) for p in report.photos}
    assert status["corrupt.jpg"] == (UNREADABLE, "corrupt.jpg is not an image OpenCV can decode (corrupt, or another format)")
    assert "notes.txt" not in status  # not an image by its suffix: passed over
    assert status["left13 big.png"][0] == WRONG_SIZE and "800 x 600 px, but the other photos are 640 x 480" in status["left13 big.png"][1]
    assert status["no board.png"][0] == NOT_DETECTED and "no 9 x 6 chessboard found" in status["no board.png"][1]
    assert status["rotated by phone.jpg"][0] == DETECTED
    names = [v.name for v in report.observations.views]
    assert len(names) == 9 and "rotated by phone.jpg" in names and report.observations.image_size == (640, 480)
    # The EXIF-rotated photo gives the corners of the upright original.
    rotated = report.observations.views[names.index("rotated by phone.jpg")]
    original = detect_photos([LEFT / "left12.jpg"], SPEC, workers=1).observations.views[0]
    assert np.abs(rotated.image_points - original.image_points).max() < 0.05
    cal = calibrate(report.observations)
    assert cal.rms_px < 0.3
    assert cal.fx == pytest.approx(532.8, rel=0.01) and cal.cy == pytest.approx(234.5, abs=5)  # SOURCE.md's figures


def test_cache_detects_only_new_photos(tmp_path):
    folder = tmp_path / "shots"
    folder.mkdir()
    for n in ("01", "02", "03"):
        shutil.copy(LEFT / f"left{n}.jpg", folder)
    first = detect_photos([folder], SPEC, workers=1, cache_dir=tmp_path / "cache")
    assert not any(p.cached for p in first.photos)
    for n in ("04", "05"):
        shutil.copy(LEFT / f"left{n}.jpg", folder)
    again = detect_photos([folder], SPEC, workers=1, cache_dir=tmp_path / "cache")
    assert [p.view_name for p in again.photos if not p.cached] == ["left04.jpg", "left05.jpg"]
    assert np.array_equal(again.observations.views[0].image_points, first.observations.views[0].image_points)
    other = detect_photos([folder], BoardSpec("chessboard", 9, 6, "30mm"), workers=1, cache_dir=tmp_path / "cache")
    assert not any(p.cached for p in other.photos)  # other settings, other keys


def test_pool_gives_the_same_result_and_progress(tmp_path):
    calls = []
    pooled = detect_photos([LEFT], SPEC, workers=2, progress=lambda d, t, n: calls.append((d, t, n)))
    alone = detect_photos([LEFT], SPEC, workers=1)
    for a, b in zip(pooled.observations.views, alone.observations.views):
        assert a.name == b.name and np.array_equal(a.image_points, b.image_points)
    assert [c[0] for c in calls] == list(range(1, 13)) and all(c[1] == 12 for c in calls)
    assert {c[2] for c in calls} == {p.view_name for p in alone.photos}


@pytest.mark.parametrize("workers", [1, 2])
def test_cancel_stops_promptly(workers):
    stop = threading.Event()
    seen = []

    def progress(done, total, name):
        seen.append(done)
        if done == 2:
            stop.set()

    with pytest.raises(DetectionCancelledError, match=r"cancelled after \d+ of 12 photos") as caught:
        detect_photos([LEFT], SPEC, workers=workers, progress=progress, cancel=stop)
    assert len(caught.value.report.photos) < 12 and max(seen) < 12


def test_debug_pictures(tmp_path):
    detect_photos([LEFT / "left01.jpg", LEFT / "left02.jpg"], SPEC, workers=1, debug_dir=tmp_path / "debug")
    written = sorted(p.name for p in (tmp_path / "debug").iterdir())
    assert written == ["left01.jpg.debug.jpg", "left02.jpg.debug.jpg"]
    picture = cv2.imread(str(tmp_path / "debug" / written[0]))
    assert picture.shape == (480, 640, 3)


def test_nothing_usable_is_an_error_with_the_table(tmp_path, messy_folder):
    no_suffix = tmp_path / "notes"  # a file given by name, whatever its suffix, is tried as a photo
    no_suffix.write_text("shot on tuesday")
    with pytest.raises(NoUsablePhotosError, match="none of the 2 file\\(s\\) is an image") as caught:
        detect_photos([messy_folder / "corrupt.jpg", no_suffix], SPEC, workers=1)
    assert [p.status for p in caught.value.report.photos] == [UNREADABLE, UNREADABLE]
    with pytest.raises(NoUsablePhotosError, match="was found in none of the 1 readable photo"):
        detect_photos([LEFT / "left01.jpg"], BoardSpec("chessboard", 8, 6, "25mm"), workers=1)


def test_missing_path_is_an_input_error(tmp_path):
    from zhang_calib.core.errors import InputError

    with pytest.raises(InputError, match="does not exist"):
        detect_photos([tmp_path / "nope"], SPEC)
    with pytest.raises(InputError, match="no photos in"):
        detect_photos([tmp_path], SPEC)
    (tmp_path / "README.md").write_text("not a photo")
    with pytest.raises(InputError, match=r"no photos in .* \(looked for \.jpg, \.jpeg"):
        detect_photos([tmp_path], SPEC)
    # A file given by name that is clearly not a photo is refused by name, not called a bad photo.
    (tmp_path / "obs.json").write_text("{}")
    with pytest.raises(InputError, match=r"obs.json is a JSON file \(observations or a calibration: give it alone"):
        detect_photos([LEFT / "left01.jpg", tmp_path / "obs.json"], SPEC)
    with pytest.raises(InputError, match=r"README.md is a text file, not a photo"):
        detect_photos([tmp_path / "README.md"], SPEC)


@pytest.mark.parametrize("cols, rows", [(7, 6), (8, 6), (9, 4)])
def test_wrong_counts_are_refused_not_half_found(cols, rows):
    """A user who types 7 x 6 for a 9 x 6 board must hear so: OpenCV's detectors report pieces of a
    larger board (classic) or grids of every other corner (SB), which would calibrate the wrong board."""
    with pytest.raises(NoUsablePhotosError) as caught:
        detect_photos([LEFT / "left01.jpg", LEFT / "left07.jpg", LEFT / "left12.jpg"],
                      BoardSpec("chessboard", cols, rows, "25mm"), workers=1)
    for photo in caught.value.report.photos:
        assert photo.status == NOT_DETECTED
        assert re.search(r"part of a larger chessboard|do not form a|no \d x \d chessboard found", photo.reason)


def test_sixteen_bit_and_colour_photos(tmp_path):
    """The same photo as 16-bit PNG and as colour TIFF gives the same corners as the 8-bit JPEG."""
    gray = cv2.imread(str(LEFT / "left03.jpg"), cv2.IMREAD_GRAYSCALE)
    cv2.imencode(".png", gray.astype(np.uint16) * 257)[1].tofile(str(tmp_path / "deep.png"))
    cv2.imencode(".tif", cv2.cvtColor(gray, cv2.COLOR_GRAY2BGR))[1].tofile(str(tmp_path / "colour.tif"))
    report = detect_photos([tmp_path / "deep.png", tmp_path / "colour.tif", LEFT / "left03.jpg"], SPEC, workers=1)
    ref = report.observations.views[2].image_points
    for view in report.observations.views[:2]:
        assert np.abs(view.image_points - ref).max() < 0.01, view.name


def test_a_detector_crash_is_reported_not_raised(monkeypatch):
    """An exception inside the detector on one photo becomes that photo's reason; the rest go on."""
    from zhang_calib.detect import photo as photo_module

    real = photo_module.find_chessboard

    def flaky(gray, spec):
        if gray.shape == (480, 640) and gray[0, 0] == cv2.imread(str(LEFT / "left02.jpg"), 0)[0, 0] and \
                np.array_equal(gray, cv2.imread(str(LEFT / "left02.jpg"), 0)):
            raise cv2.error("OpenCV(4.11.0) something.cpp:42: error: (-215:Assertion failed) in function 'x'")
        return real(gray, spec)

    monkeypatch.setattr(photo_module, "find_chessboard", flaky)
    report = detect_photos([LEFT / "left01.jpg", LEFT / "left02.jpg", LEFT / "left03.jpg"], SPEC, workers=1)
    status = {p.view_name: p for p in report.photos}
    assert status["left02.jpg"].status == NOT_DETECTED
    assert status["left02.jpg"].reason.startswith("detection failed: OpenCV(4.11.0) something.cpp:42")
    assert [v.name for v in report.observations.views] == ["left01.jpg", "left03.jpg"]
