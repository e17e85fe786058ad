"""core/tools/stmap.py: the STMap convention, and maps checked against OpenCV's own remap tables.

The maps are stored as float32, whose spacing at s = 1 is 6e-8; times a 640-px side that is 4e-5 px,
far inside the 0.01 px the issue asks for, so the tests hold every map to 1e-3 px.
"""

import cv2
import numpy as np
import pytest

from zhang_calib.core.lens.distortion import full_vector
from zhang_calib.core.errors import InputError
from zhang_calib.core.tools.stmap import INVALID_ST, build_stmap, pixels_from_st, st_from_pixels
from zhang_calib.exchange.opencv_files import calibration_from_intrinsics

W, H = 640, 480
K = np.array([[532.8, 0.0, 342.5], [0.0, 532.9, 233.9], [0.0, 0.0, 1.0]])
DIST = {"k1": -0.2811, "k2": 0.0732, "p1": 0.00113, "p2": -0.000185, "k3": 0.0152}
CAL = calibration_from_intrinsics(K, (W, H), "brown", DIST)
D = full_vector("brown", DIST)[:5]


def test_convention_bottom_left_origin_at_pixel_centres():
    st = st_from_pixels(np.array([[0.0, 0.0], [W - 1.0, H - 1.0], [-0.5, H - 0.5]]), (W, H))
    # Top-left pixel centre, bottom-right pixel centre, bottom-left corner of the frame.
    np.testing.assert_allclose(st, [[0.5 / W, 1 - 0.5 / H], [1 - 0.5 / W, 0.5 / H], [0.0, 0.0]], atol=1e-15)
    np.testing.assert_allclose(pixels_from_st(st, (W, H)), [[0, 0], [W - 1, H - 1], [-0.5, H - 0.5]], atol=1e-12)


def test_no_distortion_gives_the_identity_map():
    cal = calibration_from_intrinsics(K, (W, H), "none", {})
    for direction in ("undistort", "redistort"):
        m = build_stmap(cal, direction)
        assert m.valid.all()
        rows, cols = np.mgrid[0:H, 0:W]
        np.testing.assert_allclose(m.st[..., 0], (cols + 0.5) / W, atol=1e-7)
        np.testing.assert_allclose(m.st[..., 1], 1 - (rows + 0.5) / H, atol=1e-7)


def test_undistort_map_equals_opencv_init_undistort_rectify_map():
    m = build_stmap(CAL, "undistort")
    map_x, map_y = cv2.initUndistortRectifyMap(K, D, None, K, (W, H), cv2.CV_32FC1)
    src = pixels_from_st(m.st, (W, H))
    assert m.valid.all()
    assert np.abs(src[..., 0] - map_x).max() < 1e-3
    assert np.abs(src[..., 1] - map_y).max() < 1e-3


def test_redistort_map_then_the_model_is_the_identity():
    m = build_stmap(CAL, "redistort")
    assert m.valid.all()
    ideal = pixels_from_st(m.st, (W, H)).reshape(-1, 2)
    # The model, applied by OpenCV: the ideal pixel back through K^-1, distortion and K.
    rays = np.column_stack([(ideal - K[:2, 2]) / np.diag(K)[:2], np.ones(len(ideal))])
    plate, _ = cv2.projectPoints(rays, np.zeros(3), np.zeros(3), K, D)
    rows, cols = np.mgrid[0:H, 0:W]
    err = np.hypot(plate[:, 0, 0] - cols.ravel(), plate[:, 0, 1] - rows.ravel())
    assert err.max() < 0.01
    assert err.max() < 1e-3  # what float32 storage allows; the bar is 0.01 px


def test_remapping_with_both_maps_returns_the_plate():
    """A smooth image, undistorted then redistorted through the maps with cv2.remap, comes back."""
    rows, cols = np.mgrid[0:H, 0:W].astype(np.float32)
    plate = np.dstack([cols, rows, np.zeros_like(cols)]).astype(np.float32)  # a coordinate ramp
    und = build_stmap(CAL, "undistort", overscan="auto")
    red = build_stmap(CAL, "redistort", overscan=und.camera)
    und_px = pixels_from_st(und.st, und.source_size).astype(np.float32)
    ideal = cv2.remap(plate, und_px[..., 0], und_px[..., 1], cv2.INTER_LINEAR, borderValue=(-1e6,) * 3)
    red_px = pixels_from_st(red.st, red.source_size).astype(np.float32)
    back = cv2.remap(ideal, red_px[..., 0], red_px[..., 1], cv2.INTER_LINEAR)
    inner = (slice(2, -2), slice(2, -2))  # bilinear interpolation needs a neighbour on each side
    # Bilinear interpolation of a linear ramp is exact, so what remains is cv2.remap's 1/32 px
    # fixed-point interpolation weights, applied twice.
    assert np.abs(back[inner][..., :2] - plate[inner][..., :2]).max() < 0.07


def test_strong_k3_folds_back_and_is_marked_invalid():
    # radial = 1 - 2 r^6 folds at r^2 = (1/14)^(1/3); the frame corners (r about 0.9) lie beyond it.
    cal = calibration_from_intrinsics(np.array([[400.0, 0, 319.5], [0, 400.0, 239.5], [0, 0, 1]]), (W, H),
                                      "radial3", {"k3": -2.0})
    r_fold = (1 / 14) ** (1 / 6)
    rd_max = r_fold * (1 - 2 * r_fold**6)
    rows, cols = np.mgrid[0:H, 0:W]
    r = np.hypot((cols - 319.5) / 400.0, (rows - 239.5) / 400.0)

    red = build_stmap(cal, "redistort")
    assert red.valid[r < 0.995 * rd_max].all()
    assert not red.valid[r > rd_max].any()
    assert (red.st[~red.valid] == INVALID_ST).all()
    assert (red.rgba()[~red.valid][:, 2:] == 0).all() and (red.rgba()[red.valid][:, 2:] == 1).all()
    assert 0.3 < red.valid_fraction < 0.95

    und = build_stmap(cal, "undistort")
    assert und.valid[r < 0.999 * r_fold].all()
    assert not und.valid[r > 1.001 * r_fold].any()


def test_bad_direction_is_refused():
    with pytest.raises(InputError, match="'undistort' or 'redistort'"):
        build_stmap(CAL, "sideways")


def test_four_nearest_taps_add_up_to_bilinear_interpolation():
    """What Blender 4.2 gets (blender/scene/stmap_nodes.py), against scipy's independent bilinear sampler."""
    from scipy.ndimage import map_coordinates

    from zhang_calib.core.tools.stmap import bilinear_taps

    m = build_stmap(CAL, "redistort", overscan="auto")
    w, h = m.source_size
    source = np.random.default_rng(3).random((h, w))
    total = np.zeros(m.st.shape[:2])
    weights = np.zeros(m.st.shape[:2])
    for tap in bilinear_taps(m):
        px = pixels_from_st(tap[..., :2], (w, h))
        col, row = np.rint(px[..., 0]).astype(int), np.rint(px[..., 1]).astype(int)
        assert np.abs(px[..., 0] - col).max() < 1e-3  # each tap sits on a pixel centre
        inside = (col >= 0) & (col < w) & (row >= 0) & (row < h)
        total += np.where(inside, source[row.clip(0, h - 1), col.clip(0, w - 1)], 0.0) * tap[..., 2]
        weights += tap[..., 2]
    src = pixels_from_st(m.st, (w, h))
    expected = map_coordinates(source, [src[..., 1], src[..., 0]], order=1, mode="constant")
    np.testing.assert_allclose(weights, 1.0, atol=1e-6)
    assert np.abs(total - expected).max() < 1e-5
