"""Detection on real photos as users have them (OpenCV's left01..13, 9 x 6 inner corners).

There is no truth for real photos. Before the point-symmetry refinement (detect/corner_symmetry.py) our
corners agree with OpenCV's classic detector + cornerSubPix; the refinement's moves make the
calibration fit better.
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


def classic_corners(path):
    gray = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    found, corners = cv2.findChessboardCorners(gray, (9, 6), flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
    assert found
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.1)
    return cv2.cornerSubPix(gray, corners, (5, 5), (-1, -1), criteria).reshape(-1, 2)


@pytest.fixture(scope="module")
def moves(left_report):
    """Each sample corner before the symmetry fit (cornerSubPix, `symmetry=False`) and after it (the
    detection's), each set calibrated with brown and every point alike: per corner, the move and the
    residual norm in each calibration, and the calibrations."""
    from zhang_calib.core.options import CalibrationOptions
    from zhang_calib.core.types import Observations, View
    from zhang_calib.detect.photo import detect_points

    obs = left_report.observations
    before = []
    for view in obs.views:
        points, ids, _ = detect_points(cv2.imread(str(LEFT / view.name), cv2.IMREAD_GRAYSCALE), SPEC, symmetry=False)
        before.append(View(view.name, points, ids))
    options = CalibrationOptions(model="brown", weigh_points=False)
    old = calibrate(Observations(obs.image_size, obs.board, before), options)
    new = calibrate(obs, options)
    move = np.concatenate([np.linalg.norm(a.image_points - b.image_points, axis=1) for a, b in zip(before, obs.views)])
    r_old = np.concatenate([np.linalg.norm(v.residuals, axis=1) for v in old.views])
    r_new = np.concatenate([np.linalg.norm(v.residuals, axis=1) for v in new.views])
    return move, r_old, r_new, old, new


def test_cornersubpix_stage_agrees_with_opencv_classic(left_report):
    """Before the symmetry fit, our corners are cornerSubPix's: within 0.15 px of OpenCV's classic
    detector + cornerSubPix (5, 5) on every photo (the window differs: ours scales with the square)."""
    from zhang_calib.detect.photo import detect_points

    worst = []
    for view in left_report.observations.views:
        ours, _, _ = detect_points(cv2.imread(str(LEFT / view.name), cv2.IMREAD_GRAYSCALE), SPEC, symmetry=False)
        ref = classic_corners(LEFT / view.name)
        # OpenCV's own order may start at either end; ours is fixed by the colour rule (tested below).
        d = min((np.linalg.norm(ours - r, axis=1) for r in (ref, ref[::-1])), key=np.max)
        worst.append(d.max())
    assert max(worst) < 0.15, worst


def test_corners_moved_from_cornersubpix_fit_better(moves):
    """The symmetry fit's moves of more than 0.1 px, judged by the calibration. Not every moved
    corner's own residual can shrink: the residuals here are mostly a smooth misfit shared with the
    corner's neighbours (a board not quite flat, a lens the model does not quite fit), and a corner
    moved onto its true place has a larger residual wherever cornerSubPix's error happened to cancel
    that misfit. An exact refiner has it on 23-24 % of its moved corners (the test below;
    bench/corner_moves.py); the symmetry fit on 31 % (109 of 352). On the renders, where the truth is
    the judge, every moved corner lands closer to it (tests/test_corner_symmetry.py)."""
    move, r_old, r_new, old, new = moves
    moved = move > 0.1
    assert moved.sum() > 300  # measured 352 of 648, up to 0.45 px
    assert new.rms_px < 0.85 * old.rms_px  # measured 0.1597 against 0.1941 px
    assert np.sqrt(np.mean(r_new[moved] ** 2)) < 0.8 * np.sqrt(np.mean(r_old[moved] ** 2))  # 0.163 against 0.209
    assert np.mean(r_new[moved] >= r_old[moved]) < 1 / 3  # measured 0.31


@pytest.mark.slow
def test_an_exact_refiner_cannot_shrink_every_moved_residual(left_report, moves):
    """Why the rule "no corner moves by more than 0.1 px unless its residual shrinks" cannot hold here:
    corners placed exactly on the truth (the new calibration's projection, plus the smooth misfit it
    leaves: the residual minus what the corner's neighbours do not share, core/trust/outliers.py), against
    the same with Gaussian noise the size of cornerSubPix's (so that their RMS is the measured old one):
    about a quarter of the moved corners' residuals grow (bench/corner_moves.py: 83-86 of 360-363 on
    seeds 0-2)."""
    from zhang_calib.core.lens.distortion import full_vector
    from zhang_calib.core.lens.projection import project
    from zhang_calib.core.options import CalibrationOptions
    from zhang_calib.core.solve.stages import stack
    from zhang_calib.core.trust.outliers import innovations
    from zhang_calib.core.types import Observations, View

    _, _, _, old, new = moves
    obs = left_report.observations
    pts = stack(obs)
    residuals = np.concatenate([v.residuals for v in new.views])
    misfit = residuals - innovations(pts, residuals, pts.valid, np.arange(len(residuals)))
    full = full_vector(new.model, new.distortion)
    truth = np.concatenate([project(np.asarray(new.K), full, r.rvec, r.tvec, obs.board.object_points[v.point_ids])
                            for r, v in zip(new.views, obs.views)])
    exact = truth + misfit
    sizes = np.cumsum([len(v.point_ids) for v in obs.views])[:-1]

    def calibrated(points):
        views = [View(v.name, p, v.point_ids) for v, p in zip(obs.views, np.split(points, sizes))]
        cal = calibrate(Observations(obs.image_size, obs.board, views), CalibrationOptions(model="brown", weigh_points=False))
        return np.concatenate([np.linalg.norm(r.residuals, axis=1) for r in cal.views]), cal

    r_exact, cal_exact = calibrated(exact)
    sigma = np.sqrt((old.rms_px ** 2 - cal_exact.rms_px ** 2) / 2)  # measured 0.094 px per coordinate
    noisy = exact + np.random.default_rng(0).normal(0.0, sigma, exact.shape)
    r_noisy, cal_noisy = calibrated(noisy)
    assert abs(cal_noisy.rms_px - old.rms_px) < 0.02  # the noisy corners stand in for cornerSubPix's
    moved = np.linalg.norm(exact - noisy, axis=1) > 0.1
    assert moved.sum() > 300  # measured 362
    grew = np.mean(r_exact[moved] >= r_noisy[moved])
    assert 0.15 < grew < 1 / 3, grew  # measured 0.23: the exact corners break the rule too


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

    real = photo_module.find_chessboard_corners

    def flaky(gray, spec, symmetry=True):
        if gray.shape == (480, 640) and gray[0, 0] == cv2.imread(str(LEFT / "left02.jpg"), 0)[0, 0] and \
                np.array_equal(gray, cv2.imread(str(LEFT / "left02.jpg"), 0)):
            raise cv2.error("OpenCV(4.11.0) something.cpp:42: error: (-215:Assertion failed) in function 'x'")
        return real(gray, spec, symmetry)

    monkeypatch.setattr(photo_module, "find_chessboard_corners", flaky)
    report = detect_photos([LEFT / "left01.jpg", LEFT / "left02.jpg", LEFT / "left03.jpg"], SPEC, workers=1)
    status = {p.view_name: p for p in report.photos}
    assert status["left02.jpg"].status == NOT_DETECTED
    assert status["left02.jpg"].reason.startswith("detection failed: OpenCV(4.11.0) something.cpp:42")
    assert [v.name for v in report.observations.views] == ["left01.jpg", "left03.jpg"]


def test_the_classic_detector_first_places_the_corners_where_sb_first_did(monkeypatch, left_report):
    """The classic detector is tried before SB because it is far faster; SB's start and the classic one
    must end at the same corners once cornerSubPix and the symmetry fit have placed them."""
    from zhang_calib.detect import chessboard

    sb_first = (("SB", chessboard.SB_FLAGS), ("classic", chessboard.CLASSIC_FLAGS))
    plain = chessboard.find_whole_board
    monkeypatch.setattr(chessboard, "find_whole_board", lambda gray, spec: plain(gray, spec, sb_first))
    for view in left_report.observations.views:
        gray = cv2.imread(left_report.observations.photos[view.name], cv2.IMREAD_GRAYSCALE)
        points, _ = chessboard.find_chessboard_corners(gray, SPEC)
        assert np.abs(points - view.image_points).max() < 1e-3, view.name
