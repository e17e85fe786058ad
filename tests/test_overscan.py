"""core/tools/overscan.py: the factor is the smallest that keeps every redistorted sample inside the render,
and the render camera is Blender's "resolution and sensor times s, lens kept, shift divided by s"."""
import cv2
import numpy as np
import pytest

from zhang_calib.core.tools.blender_camera import camera_from_intrinsics, intrinsics_from_camera
from zhang_calib.core.errors import InputError
from zhang_calib.core.tools.overscan import frame_edge_pixels, overscan_camera, required_overscan
from zhang_calib.core.tools.stmap import build_stmap, pixels_from_st
from zhang_calib.exchange.opencv_files import calibration_from_intrinsics

W, H = 640, 480
K = np.array([[532.8, 0.0, 342.5], [0.0, 532.9, 233.9], [0.0, 0.0, 1.0]])
BARREL = calibration_from_intrinsics(
    K, (W, H), "brown", {"k1": -0.2811, "k2": 0.0732, "p1": 0.00113, "p2": -0.000185, "k3": 0.0152}
)
PINCUSHION = calibration_from_intrinsics(K, (W, H), "radial2", {"k1": 0.12, "k2": 0.02})


def outside_render(cal, cam):
    """How many plate pixels of the redistort map sample outside the render's pixel centres."""
    m = build_stmap(cal, "redistort", overscan=cam)
    src = pixels_from_st(m.st, m.source_size)
    w, h = m.source_size
    inside = (src[..., 0] >= 0) & (src[..., 0] <= w - 1) & (src[..., 1] >= 0) & (src[..., 1] <= h - 1)
    return int((~inside | ~m.valid).sum())


def test_factor_matches_opencv_undistorted_frame_bounds():
    edge = frame_edge_pixels((W, H), 512)
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-15)
    D = np.array([-0.2811, 0.0732, 0.00113, -0.000185, 0.0152])
    ideal = cv2.undistortPointsIter(edge.reshape(-1, 1, 2), K, D, None, K, criteria).reshape(-1, 2)
    c = np.array([(W - 1) / 2, (H - 1) / 2])
    # Render pixel centres reach (s W - 1) / 2 from the centre.
    expected = max((2 * np.abs(ideal[:, 0] - c[0]).max() + 1) / W, (2 * np.abs(ideal[:, 1] - c[1]).max() + 1) / H)
    assert required_overscan(BARREL) == pytest.approx(expected, rel=1e-9)
    assert 1.05 < expected < 1.5  # a real barrel lens needs a real overscan


def test_no_redistorted_sample_falls_outside_the_overscanned_render():
    assert outside_render(BARREL, overscan_camera(BARREL, "auto")) == 0
    # And the factor is tight: without overscan, or 1% less than needed, samples do fall outside.
    assert outside_render(BARREL, overscan_camera(BARREL, 1.0)) > 0
    assert outside_render(BARREL, overscan_camera(BARREL, 0.99 * required_overscan(BARREL))) > 0


def test_pincushion_needs_none():
    assert required_overscan(PINCUSHION) == 1.0
    assert required_overscan(calibration_from_intrinsics(K, (W, H), "none", {})) == 1.0
    assert overscan_camera(PINCUSHION, "auto").size == (W, H)
    assert outside_render(PINCUSHION, overscan_camera(PINCUSHION, "auto")) == 0


def test_render_camera_is_blenders_overscan_recipe():
    cam = overscan_camera(BARREL, 1.23)
    wo, ho = cam.size
    assert (wo - W) % 2 == 0 and (ho - H) % 2 == 0 and wo >= 1.23 * W and ho >= 1.23 * H
    plate = camera_from_intrinsics(K, (W, H), 36.0, "HORIZONTAL")
    render = camera_from_intrinsics(cam.K, cam.size, 36.0 * cam.scale_x, "HORIZONTAL")
    assert render.lens == pytest.approx(plate.lens, rel=1e-12)
    assert render.shift_x == pytest.approx(plate.shift_x / cam.scale_x, abs=1e-12)
    assert render.shift_y == pytest.approx(plate.shift_y / cam.scale_x, abs=1e-12)
    # Going back through Blender's camera model gives the same rays as the plate camera.
    np.testing.assert_allclose(intrinsics_from_camera(render), cam.K, atol=1e-9)
    assert cam.offset == ((wo - W) // 2, (ho - H) // 2)


def test_bad_factors_are_refused(monkeypatch):
    with pytest.raises(InputError, match="at least 1"):
        overscan_camera(BARREL, 0.9)
    with pytest.raises(InputError, match="'auto' or a number"):
        overscan_camera(BARREL, "wide")
    # A polynomial lens that stays one-to-one cannot compress enough to need 3x, so lower the limit.
    monkeypatch.setattr("zhang_calib.core.tools.overscan.MAX_AUTO_OVERSCAN", 1.1)
    with pytest.raises(InputError, match="overscan of 1.24, more than 1.1"):
        overscan_camera(BARREL, "auto")
    assert overscan_camera(BARREL, 1.3).size[0] >= 832  # an explicit factor is the user's choice
