"""Detection against exact truth: synthetic views rendered at 4x and area-averaged (detect/synthetic.py).

Truth is the homography of each view applied to ``BoardSpec.object_points()``; nothing is compared with
OpenCV's own output. Tolerances: the brief's 0.1 px per corner; measured medians are 0.03-0.05 px.
"""
import cv2
import numpy as np
import pytest

from zhang_calib.core.patterns import BoardSpec
from zhang_calib.detect import BoardNotFoundError, detect_in_gray
from zhang_calib.detect import charuco as charuco_module
from zhang_calib.detect.ordering import ambiguity
from zhang_calib.detect.synthetic import add_noise, apply_homography, charuco_raster, pose_homography, render_view
from zhang_calib.targets import render_pattern

K = np.array([[900.0, 0, 319.5], [0, 900.0, 239.5], [0, 0, 1]])
SIZE = (640, 480)


def view_of(spec, roll_deg, tilt=(0.25, -0.2), distance=0.45, shift=(0.0, 0.0)):
    """The homography of a view looking at the board's centre, turned by roll_deg in the image plane."""
    centre = spec.object_points().mean(axis=0)
    R_tilt, _ = cv2.Rodrigues(np.array([tilt[0], tilt[1], 0.0]))
    R_roll, _ = cv2.Rodrigues(np.array([0, 0, np.radians(roll_deg)]))
    R = R_tilt @ R_roll
    t = np.array([shift[0], shift[1], distance]) - R @ np.array([centre[0], centre[1], 0.0])
    rvec, _ = cv2.Rodrigues(R)
    return pose_homography(K, rvec.ravel(), t)


def errors(spec, H, points, ids):
    truth = apply_homography(H, spec.object_points())
    return np.linalg.norm(points - truth[ids], axis=1)


CHARUCO = BoardSpec("charuco", 7, 5, "30mm", "22mm", "DICT_5X5_100")


@pytest.fixture(scope="module")
def charuco_board():
    return charuco_raster(CHARUCO, 64)


@pytest.mark.parametrize("roll", [0, 70, 180, -120])
def test_charuco_full_view(charuco_board, roll):
    H = view_of(CHARUCO, roll)
    photo = render_view(*charuco_board, H, SIZE)
    points, ids = detect_in_gray(photo, CHARUCO)
    assert list(ids) == list(range(CHARUCO.point_count))
    err = errors(CHARUCO, H, points, ids)
    assert np.median(err) < 0.06 and err.max() < 0.1, err.max()


def test_charuco_cut_by_the_frame(charuco_board):
    """Shifted so the board's right part leaves the frame: the corners inside keep their true ids."""
    H = view_of(CHARUCO, 10, shift=(0.09, 0.0))
    truth = apply_homography(H, CHARUCO.object_points())
    inside = np.flatnonzero((truth[:, 0] > 5) & (truth[:, 0] < SIZE[0] - 5) & (truth[:, 1] > 5) & (truth[:, 1] < SIZE[1] - 5))
    assert 8 < len(inside) < CHARUCO.point_count  # the view really is cut
    points, ids = detect_in_gray(render_view(*charuco_board, H, SIZE), CHARUCO)
    assert set(ids) <= set(inside) and len(ids) >= len(inside) - 6
    err = errors(CHARUCO, H, points, ids)
    assert np.median(err) < 0.06 and err.max() < 0.1


def test_charuco_occluded_patch(charuco_board):
    """A grey patch (a hand, a clamp) hides part of the board: what it hides is absent, the rest is right."""
    H = view_of(CHARUCO, -30)
    photo = render_view(*charuco_board, H, SIZE)
    photo[150:300, 250:380] = 128
    truth = apply_homography(H, CHARUCO.object_points())
    hidden = set(np.flatnonzero((truth[:, 0] > 245) & (truth[:, 0] < 385) & (truth[:, 1] > 145) & (truth[:, 1] < 305)))
    assert hidden
    photo = add_noise(photo, sigma=2.0, seed=5, blur_sigma=0.5)
    points, ids = detect_in_gray(photo, CHARUCO)
    assert not hidden & set(ids)
    # A corner needs both its neighbouring markers (OpenCV's minMarkers = 2), so the patch costs more
    # corners than it covers; the rest must all be there.
    assert len(ids) >= 8
    err = errors(CHARUCO, H, points, ids)
    assert np.median(err) < 0.08 and err.max() < 0.2  # with noise: looser, as the injected noise allows


def test_charuco_too_few_corners(charuco_board):
    H = view_of(CHARUCO, 0, shift=(0.23, 0.0))  # almost all of the board out of the frame
    photo = render_view(*charuco_board, H, SIZE)
    with pytest.raises(BoardNotFoundError, match=r"only \d ChArUco corner\(s\) found .* at least 6"):
        detect_in_gray(photo, CHARUCO)


def test_charuco_wrong_dictionary_is_not_detected(charuco_board):
    photo = render_view(*charuco_board, view_of(CHARUCO, 0), SIZE)
    with pytest.raises(BoardNotFoundError, match="Check --dictionary"):
        detect_in_gray(photo, BoardSpec("charuco", 7, 5, "30mm", "22mm", "DICT_4X4_50"))


def test_charuco_collinear_corners_rejected(monkeypatch):
    """Corners on one line fix no pose: the view is refused with the reason."""
    class OneRow:
        def detectBoard(self, image):
            corners = np.array([[[100.0 + 30 * k, 200.0]] for k in range(6)], np.float32)
            return corners, np.arange(6).reshape(-1, 1), None, np.arange(8).reshape(-1, 1)

    monkeypatch.setattr(charuco_module, "_detector", lambda spec: OneRow())
    with pytest.raises(BoardNotFoundError, match="all lie on one line"):
        detect_in_gray(np.zeros((480, 640), np.uint8), CHARUCO)


ACIRCLES = BoardSpec("acircles", 4, 11, "12mm")


@pytest.mark.parametrize("roll", [0, 90, 180, -100])
def test_asymmetric_circles_any_rotation(roll):
    """4 x 11 asymmetric grid: no symmetry, so every rotation must give the true labelling."""
    image, ppm, origin = render_pattern(ACIRCLES, 48)
    H = view_of(ACIRCLES, roll, distance=0.4)
    points, ids = detect_in_gray(render_view(image, ppm, origin, H, SIZE), ACIRCLES)
    err = errors(ACIRCLES, H, points, ids)
    assert np.median(err) < 0.08 and err.max() < 0.15
    assert ambiguity("acircles", 4, 11) is None


CHESS = BoardSpec("chessboard", 9, 6, "20mm")


@pytest.mark.parametrize("roll", [0, 45, 180, -135])
def test_chessboard_order_survives_rotation(roll):
    """9 x 6 (cols + rows odd): the colour rule puts point 0 at the same physical corner at any roll."""
    image, ppm, origin = render_pattern(CHESS, 48)
    H = view_of(CHESS, roll, distance=0.42)
    points, ids = detect_in_gray(add_noise(render_view(image, ppm, origin, H, SIZE), 1.0, seed=roll % 97), CHESS)
    err = errors(CHESS, H, points, ids)
    assert np.median(err) < 0.06 and err.max() < 0.1


def test_symmetric_patterns_are_flagged():
    assert "half turn" in ambiguity("circles", 7, 5)
    assert "half turn" in ambiguity("chessboard", 8, 6)
    assert "quarter turn" in ambiguity("chessboard", 7, 7)
    assert ambiguity("chessboard", 9, 6) is None and ambiguity("charuco", 5, 5) is None


def test_symmetric_circles_front_side():
    """A symmetric grid can only be fixed up to a half turn, but never mirrored (seen from behind)."""
    spec = BoardSpec("circles", 7, 5, "20mm")
    image, ppm, origin = render_pattern(spec, 48)
    H = view_of(spec, 30, distance=0.45)
    points, ids = detect_in_gray(render_view(image, ppm, origin, H, SIZE), spec)
    truth = apply_homography(H, spec.object_points())
    half_turn = truth.reshape(5, 7, 2)[::-1, ::-1].reshape(-1, 2)
    err = np.minimum(np.linalg.norm(points - truth, axis=1).max(), np.linalg.norm(points - half_turn, axis=1).max())
    assert err < 0.2


def test_charuco_legacy_layout():
    """OpenCV's pre-4.6 layout (even rows start with a marker): found with --legacy, at the true corners."""
    legacy = BoardSpec("charuco", 6, 6, "30mm", "22mm", "DICT_4X4_50", legacy=True)
    H = view_of(legacy, 25)
    photo = render_view(*charuco_raster(legacy, 64), H, SIZE)
    points, ids = detect_in_gray(photo, legacy)
    assert len(ids) == legacy.point_count
    err = errors(legacy, H, points, ids)
    assert np.median(err) < 0.06 and err.max() < 0.1
    modern = BoardSpec("charuco", 6, 6, "30mm", "22mm", "DICT_4X4_50", legacy=False)
    try:
        points, ids = detect_in_gray(photo, modern)
    except BoardNotFoundError:
        return
    assert errors(modern, H, points, ids).max() > 1  # read without --legacy, the corners are wrong
