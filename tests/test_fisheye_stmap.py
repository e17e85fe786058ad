"""ST maps and overscan for fisheye lenses, checked against OpenCV's own fisheye functions.

A rectilinear image holds less than 180 degrees, so a plate that reaches 90 degrees from the axis has no
whole undistorted image: asking for one says so; a chosen field of view (`fov_camera`, `stmap --fov`)
gives the maps of the plate out to that angle, and leaves the rest invalid.
"""
import math

import cv2
import numpy as np
import pytest

from zhang_calib.cli import main
from zhang_calib.core.errors import CalibrationError, InputError
from zhang_calib.core.io import save_calibration
from zhang_calib.core.tools.overscan import fov_camera, frame_field_of_view, overscan_camera
from zhang_calib.core.tools.stmap import build_stmap, pixels_from_st
from zhang_calib.core.synthetic import fisheye_focal
from zhang_calib.exchange.exr import read_exr
from zhang_calib.exchange.opencv_files import calibration_from_intrinsics

W, H = 640, 480
D = np.array([0.021, -0.0042, 0.0007, -0.00006])


def fisheye_lens(fov_deg):
    f = fisheye_focal(fov_deg, (W, H), D)
    K = np.array([[f, 0.0, (W - 1) / 2 + 3.3], [0.0, f * 1.002, (H - 1) / 2 - 2.1], [0.0, 0.0, 1.0]])
    return calibration_from_intrinsics(K, (W, H), "fisheye", dict(zip(("k1", "k2", "k3", "k4"), D)))


def grid(size):
    u, v = np.meshgrid(np.arange(size[0], dtype=float), np.arange(size[1], dtype=float))
    return np.stack([u, v], axis=-1)


def plate_angles(cal):
    """(H, W) degrees between each plate pixel's ray and the axis, through OpenCV's undistortion (only
    valid below 90 degrees, where OpenCV's pinhole points exist)."""
    ideal = cv2.fisheye.undistortPoints(grid((W, H)).reshape(-1, 1, 2), cal.K, D).reshape(H, W, 2)
    return np.degrees(np.arctan(np.hypot(ideal[..., 0], ideal[..., 1])))


def test_a_frame_past_90_degrees_has_no_whole_rectilinear_image():
    cal = fisheye_lens(200.0)
    seen = frame_field_of_view(cal)
    assert seen["diagonal"] == pytest.approx(200.0, abs=1.0) and seen["max_from_axis"] > 95
    with pytest.raises(CalibrationError, match="no rectilinear \\(pinhole\\) image holds 90 degrees or more: "
                                               "undistort to a chosen field of view \\(--fov, e.g. 120, with stmap"):
        build_stmap(cal, "undistort", "auto")


def test_a_wide_fisheye_below_90_degrees_needs_too_much_overscan_and_says_why():
    with pytest.raises(InputError, match="a rectilinear image of a fisheye this wide is mostly its edges"):
        overscan_camera(fisheye_lens(170.0), "auto")


@pytest.mark.parametrize("fov", [100.0, 140.0])
def test_redistort_map_for_a_field_of_view_is_opencvs_undistortion(fov):
    cal = fisheye_lens(200.0)
    cam = fov_camera(cal, fov)
    red = build_stmap(cal, "redistort", cam)
    assert red.output_size == (W, H) and red.source_size == cam.size
    angle = plate_angles(cal)
    # Every plate pixel within fov/2 of the axis is held; what is held samples inside the render.
    assert red.valid[angle < fov / 2 - 0.01].all()
    src = pixels_from_st(red.st, red.source_size)
    expected = cv2.fisheye.undistortPoints(grid((W, H)).reshape(-1, 1, 2), cal.K, D, P=cam.K).reshape(H, W, 2)
    assert np.abs(src[red.valid] - expected[red.valid]).max() < 2e-3  # float32 s, t of a ~1000 px render
    inside = (src[..., 0] >= -0.5) & (src[..., 0] <= cam.size[0] - 0.5)
    inside &= (src[..., 1] >= -0.5) & (src[..., 1] <= cam.size[1] - 0.5)
    assert not (red.valid & ~inside).any()
    print(f"{fov:.0f} deg: render {cam.size}, {100 * red.valid_fraction:.1f}% of the 200 deg plate held")


def test_undistort_map_for_a_field_of_view_is_opencvs_distortion():
    cal = fisheye_lens(190.0)
    cam = fov_camera(cal, 120.0)
    und = build_stmap(cal, "undistort", cam)
    ideal = grid(cam.size)
    normalised = (ideal - cam.K[:2, 2]) / [cam.K[0, 0], cam.K[1, 1]]
    expected = cv2.fisheye.distortPoints(normalised.reshape(-1, 1, 2), cal.K, D).reshape(ideal.shape)
    src = pixels_from_st(und.st, und.source_size)
    assert np.abs(src[und.valid] - expected[und.valid]).max() < 2e-3
    inside_plate = (expected[..., 0] >= -0.5) & (expected[..., 0] <= W - 0.5)
    inside_plate &= (expected[..., 1] >= -0.5) & (expected[..., 1] <= H - 0.5)
    assert (und.valid == inside_plate).mean() > 0.9999  # the boundary pixels may round either way


def test_a_moderate_fisheye_undistorts_whole_with_auto_overscan():
    """A 120 degree lens fits in a pinhole render, and the maps then match OpenCV everywhere."""
    cal = fisheye_lens(120.0)
    cam = overscan_camera(cal, "auto")
    assert 1.0 < cam.factor < 3.0
    red = build_stmap(cal, "redistort", cam)
    assert red.valid.all()
    expected = cv2.fisheye.undistortPoints(grid((W, H)).reshape(-1, 1, 2), cal.K, D, P=cam.K).reshape(H, W, 2)
    assert np.abs(pixels_from_st(red.st, red.source_size) - expected).max() < 2e-3


def test_field_of_view_refusals():
    cal = fisheye_lens(200.0)
    for fov in (180.0, 0.0, -5.0):
        with pytest.raises(InputError, match="a rectilinear image holds less than 180 degrees"):
            fov_camera(cal, fov)
    with pytest.raises(InputError, match="must be a number of degrees"):
        fov_camera(cal, "wide")


def test_stmap_command_with_a_field_of_view(tmp_path, capsys):
    cal = fisheye_lens(200.0)
    save_calibration(cal, tmp_path / "fisheye.json")
    out = tmp_path / "redistort.exr"
    assert main(["stmap", str(tmp_path / "fisheye.json"), "--direction", "redistort", "--fov", "120",
                 "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "the rectilinear image holds 120 degrees of the lens" in text and "across the diagonal" in text
    assert "the trusted region: unknown" in text  # an imported lens: nothing says where it is known
    rgba = read_exr(out)
    assert rgba.shape == (H, W, 4) and 0.2 < rgba[..., 3].mean() < 0.9
    # Without --fov the plate-sized render holds only the middle of the plate, and it says so (an OpenEXR
    # carries no mark of who wrote it, so replacing the map takes --force).
    assert main(["stmap", str(tmp_path / "fisheye.json"), "--direction", "redistort", "-o", str(out), "--force"]) == 0
    assert "holds part of the lens" in capsys.readouterr().out and read_exr(out)[..., 3].mean() < 0.5
    assert main(["stmap", str(tmp_path / "fisheye.json"), "--direction", "redistort", "--overscan", "auto",
                 "-o", str(out), "--force"]) != 0
    assert "(--fov, e.g. 120, with stmap or a Nuke export)" in capsys.readouterr().err
    assert main(["stmap", str(tmp_path / "fisheye.json"), "--direction", "redistort", "--fov", "120",
                 "--overscan", "auto", "-o", str(out), "--force"]) != 0
    assert "give --fov or --overscan, not both" in capsys.readouterr().err


def test_frame_field_of_view_of_an_equidistant_lens():
    """An equidistant lens with f px per radian sees (W-1)/2 / f radians to either side of its centre."""
    f = 300.0
    K = np.array([[f, 0, (W - 1) / 2], [0, f, (H - 1) / 2], [0, 0, 1]])
    cal = calibration_from_intrinsics(K, (W, H), "fisheye", {})
    seen = frame_field_of_view(cal)
    assert seen["horizontal"] == pytest.approx(math.degrees((W - 1) / f), rel=1e-9)
    assert seen["vertical"] == pytest.approx(math.degrees((H - 1) / f), rel=1e-9)
