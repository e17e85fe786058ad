"""zhang_calib.core.tools.blender_camera without Blender: exact round trips and independent references.

The Blender-side proof (projecting through Blender's own camera model) is tests/blender/; here the
formulas are held to their inverses (1e-9) and to two formulas written independently of ours:
Blender's BKE_tracking_camera_to_blender, and libmv's Brown model in its y-up pixel frame.
"""
import numpy as np
import pytest

from zhang_calib.core.tools.blender_camera import (
    BlenderCameraSettings,
    board_to_world,
    calibration_from_clip_camera,
    camera_from_intrinsics,
    clip_camera_from_calibration,
    intrinsics_from_camera,
    matrix_world_from_pose,
    pose_from_matrix_world,
)
from zhang_calib.core.lens.distortion import full_vector, distort
from zhang_calib.core.errors import InputError
from zhang_calib.core.rotation import rodrigues_to_matrix


def K_of(fx, fy, cx, cy):
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


CASES = [
    # (K, image size): landscape, portrait, fx != fy both ways, far off-centre principal points.
    (K_of(532.8, 532.9, 342.4, 234.5), (640, 480)),
    (K_of(1200.0, 1200.0, 500.0, 800.0), (1080, 1920)),
    (K_of(900.0, 750.0, 700.0, 300.0), (1280, 720)),
    (K_of(600.0, 780.0, 250.0, 410.0), (480, 640)),
    (K_of(800.0, 800.0, 10.0, 590.0), (600, 600)),
]


@pytest.mark.parametrize("fit", ["AUTO", "HORIZONTAL", "VERTICAL"])
@pytest.mark.parametrize("K,size", CASES)
def test_camera_round_trip_is_exact(K, size, fit):
    cam = camera_from_intrinsics(K, size, sensor_mm=36.0, fit=fit)
    assert (cam.resolution_x, cam.resolution_y) == size
    assert min(cam.pixel_aspect_x, cam.pixel_aspect_y) == 1.0
    np.testing.assert_allclose(intrinsics_from_camera(cam), K, rtol=0, atol=1e-9)


def test_landscape_values_match_hand_computation():
    # 640x480, fx = fy = 533, centred principal point: lens = 533 * 36 / 640, no shift.
    cam = camera_from_intrinsics(K_of(533.0, 533.0, 319.5, 239.5), (640, 480))
    assert cam.lens == pytest.approx(533.0 * 36 / 640, abs=1e-12)
    assert cam.shift_x == pytest.approx(0.0, abs=1e-15)
    assert cam.shift_y == pytest.approx(0.0, abs=1e-15)
    assert cam.sensor_height == pytest.approx(36 * 480 / 640)


def test_auto_fit_on_portrait_puts_the_sensor_width_on_the_long_side():
    # Blender's AUTO applies sensor_width to the larger side: a full-frame portrait keeps 36 mm tall.
    cam = camera_from_intrinsics(K_of(1500.0, 1500.0, 539.5, 959.5), (1080, 1920), fit="AUTO")
    assert cam.lens == pytest.approx(1500.0 * 36 / 1920, abs=1e-12)
    horizontal = camera_from_intrinsics(K_of(1500.0, 1500.0, 539.5, 959.5), (1080, 1920), fit="HORIZONTAL")
    assert horizontal.lens == pytest.approx(1500.0 * 36 / 1080, abs=1e-12)


def test_pixel_aspect_stretches_the_taller_pixel_axis():
    # fx > fy: pixels are taller than wide (f/pixel_h < f/pixel_w), so pixel_aspect_y = fx/fy.
    cam = camera_from_intrinsics(K_of(900.0, 750.0, 639.5, 359.5), (1280, 720))
    assert (cam.pixel_aspect_x, cam.pixel_aspect_y) == (1.0, pytest.approx(900 / 750))
    cam = camera_from_intrinsics(K_of(750.0, 900.0, 639.5, 359.5), (1280, 720))
    assert (cam.pixel_aspect_x, cam.pixel_aspect_y) == (pytest.approx(900 / 750), 1.0)


def test_camera_matches_blenders_own_tracking_to_camera_conversion():
    # BKE_tracking_camera_to_blender: HORIZONTAL fit, lens = focal * sensor / W,
    # shift = (W/2 - pp_px) / W with pp_px from the clip's bottom-left corner.
    K, size = K_of(1000.0, 1000.0, 700.3, 300.7), (1280, 720)
    clip = clip_camera_from_calibration(K, size, "none", {}, sensor_mm=23.5)
    cam = camera_from_intrinsics(K, size, sensor_mm=23.5, fit="HORIZONTAL")
    W, H = size
    pp_x, pp_y = clip.principal_point_pixels
    assert cam.lens == pytest.approx(clip.focal_length_pixels * 23.5 / W, abs=1e-12)
    assert cam.shift_x == pytest.approx((W / 2 - pp_x) / W, abs=1e-12)
    assert cam.shift_y == pytest.approx((H / 2 - pp_y) / W, abs=1e-12)


def test_skew_and_bad_values_are_refused_with_a_sentence():
    K = K_of(500, 500, 320, 240)
    K[0, 1] = 2.0
    with pytest.raises(InputError, match="skew"):
        camera_from_intrinsics(K, (640, 480))
    with pytest.raises(InputError, match="skew"):
        clip_camera_from_calibration(K, (640, 480), "brown", {})
    with pytest.raises(InputError, match="focal lengths must be positive"):
        camera_from_intrinsics(K_of(-5, 500, 320, 240), (640, 480))
    with pytest.raises(InputError, match="sensor fit"):
        camera_from_intrinsics(K_of(500, 500, 320, 240), (640, 480), fit="DIAGONAL")
    with pytest.raises(InputError, match="the sensor width must lie between 1 and 1000 mm, not 0"):
        camera_from_intrinsics(K_of(500, 500, 320, 240), (640, 480), sensor_mm=0)
    with pytest.raises(InputError, match="image size must be positive"):
        camera_from_intrinsics(K_of(500, 500, 320, 240), (0, 480))
    with pytest.raises(InputError, match="unknown distortion model"):
        clip_camera_from_calibration(K_of(500, 500, 320, 240), (640, 480), "fisheye", {})


def test_intrinsics_from_a_blender_camera_with_both_aspects_set():
    # A user's camera may have pixel_aspect_x and _y both != 1; only their ratio matters.
    cam = BlenderCameraSettings(50.0, 36.0, 24.0, "HORIZONTAL", 0.1, -0.05, 1920, 1080, 2.0, 3.0)
    K = intrinsics_from_camera(cam)
    again = intrinsics_from_camera(camera_from_intrinsics(K, (1920, 1080), 36.0, "HORIZONTAL"))
    np.testing.assert_allclose(again, K, atol=1e-9)
    assert K[0, 0] / K[1, 1] == pytest.approx(1.5)


POSES = [
    (np.array([0.1, -0.2, 0.05]), np.array([-0.1, 0.05, 0.5])),
    (np.array([2.9, 0.3, -0.2]), np.array([0.02, -0.03, 0.8])),
    (np.array([0.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])),
    (np.array([0.0, np.pi, 0.0]), np.array([0.3, 0.1, 2.0])),
]


@pytest.mark.parametrize("rvec,tvec", POSES)
def test_pose_round_trip_is_exact(rvec, tvec):
    M = matrix_world_from_pose(rvec, tvec)
    r2, t2 = pose_from_matrix_world(M)
    np.testing.assert_allclose(rodrigues_to_matrix(r2), rodrigues_to_matrix(rvec), atol=1e-9)
    np.testing.assert_allclose(t2, tvec, atol=1e-9)


#: The board turned over onto the ground, written out independently of the module: a half turn about X.
HALF_TURN_X = np.array([[1.0, 0, 0], [0, np.cos(np.pi), -np.sin(np.pi)], [0, np.sin(np.pi), np.cos(np.pi)]])


@pytest.mark.parametrize("rvec,tvec", POSES)
def test_matrix_world_puts_the_camera_at_its_centre_looking_at_the_board(rvec, tvec):
    # Independent of the formula: the camera centre is C = -R^T t in board coordinates, the world is the
    # board turned over about X, and Blender cameras look down local -Z with local +Y up, i.e. OpenCV's
    # +z and -y.
    R = rodrigues_to_matrix(rvec)
    M = matrix_world_from_pose(rvec, tvec)
    np.testing.assert_allclose(M[:3, 3], HALF_TURN_X @ (-R.T @ tvec), atol=1e-12)
    np.testing.assert_allclose(-M[:3, 2], HALF_TURN_X @ R.T @ [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(M[:3, 1], HALF_TURN_X @ R.T @ [0, -1, 0], atol=1e-12)
    np.testing.assert_allclose(M[3], [0, 0, 0, 1])
    assert np.linalg.det(M[:3, :3]) == pytest.approx(1.0)


def test_board_to_world_is_a_half_turn_about_x():
    points = np.array([[0.1, 0.2], [-0.3, 0.05], [0.0, 0.0]])
    np.testing.assert_allclose(board_to_world(points), [[0.1, -0.2, 0], [-0.3, -0.05, 0], [0, 0, 0]], atol=1e-15)
    xyz = np.array([[0.1, 0.2, 0.3]])
    np.testing.assert_allclose(board_to_world(xyz), (HALF_TURN_X @ xyz.T).T, atol=1e-15)
    with pytest.raises(InputError, match=r"\(N, 2\) or \(N, 3\)"):
        board_to_world(np.zeros(3))


def test_a_camera_facing_the_board_is_above_it_looking_down():
    # The board seen head-on from 1 m (the board's front faces OpenCV's -z, the camera's side):
    # in Blender's Z-up world the camera is 1 m above the origin, looking straight down.
    M = matrix_world_from_pose(np.zeros(3), np.array([0.0, 0.0, 1.0]))
    np.testing.assert_allclose(M[:3, 3], [0, 0, 1], atol=1e-15)
    np.testing.assert_allclose(-M[:3, 2], [0, 0, -1], atol=1e-15)
    # The image's x (right) is the board's +X and the image's up is the board's -Y (= world +Y):
    # the top of the print is at the top of the photo and of the viewport's top view.
    np.testing.assert_allclose(M[:3, 0], [1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(M[:3, 1], [0, 1, 0], atol=1e-15)


def test_pose_from_a_scaled_camera_is_refused():
    M = matrix_world_from_pose(*POSES[0])
    M[:3, :3] *= 2
    with pytest.raises(InputError, match="scale"):
        pose_from_matrix_world(M)


def libmv_brown_in_y_up_pixels(clip, size, uv_ideal_cv):
    """libmv's ApplyBrownDistortionModel (written from libmv, not from our model) on y-down pixels.

    libmv works from the bottom-left corner, y up:
        x_d = x radial + p1 (r2 + 2 x^2) + 2 p2 x y,   y_d = y radial + p2 (r2 + 2 y^2) + 2 p1 x y.
    """
    W, H = size
    f = clip.focal_length_pixels
    ppx, ppy = clip.principal_point_pixels
    c = clip.coefficients
    # y-down integer-centre pixels -> y-up corner-origin pixels
    X = uv_ideal_cv[:, 0] + 0.5
    Y = H - uv_ideal_cv[:, 1] - 0.5
    x = (X - ppx) / f
    y = (Y - ppy) / (f * clip.pixel_aspect)
    r2 = x * x + y * y
    radial = 1 + r2 * (c["brown_k1"] + r2 * (c["brown_k2"] + r2 * (c["brown_k3"] + r2 * c["brown_k4"])))
    p1, p2 = c["brown_p1"], c["brown_p2"]
    xd = x * radial + p1 * (r2 + 2 * x * x) + 2 * p2 * x * y
    yd = y * radial + p2 * (r2 + 2 * y * y) + 2 * p1 * x * y
    Xd = f * xd + ppx
    Yd = f * clip.pixel_aspect * yd + ppy
    return np.column_stack([Xd - 0.5, H - Yd - 0.5])


@pytest.mark.parametrize("model", ["brown", "brown4"])
def test_brown_mapping_reproduces_our_distortion_in_libmvs_frame(model):
    size = (1280, 720)
    K = K_of(1000.0, 1010.0, 650.2, 355.9)
    coefs = {"k1": -0.21, "k2": 0.08, "p1": 0.0031, "p2": -0.0017, "k3": -0.01}
    if model == "brown4":
        coefs["k4"] = 0.004
    clip = clip_camera_from_calibration(K, size, model, coefs)
    assert clip.distortion_model == "BROWN"
    assert (clip.coefficients["brown_p1"], clip.coefficients["brown_p2"]) == (coefs["p2"], -coefs["p1"])

    rng = np.random.default_rng(4)
    uv = rng.uniform([0, 0], size, (200, 2))
    xy = (uv - K[:2, 2]) / [K[0, 0], K[1, 1]]
    ours = distort(xy, full_vector(model, coefs)) * [K[0, 0], K[1, 1]] + K[:2, 2]
    np.testing.assert_allclose(libmv_brown_in_y_up_pixels(clip, size, uv), ours, atol=1e-9)


def test_radial_models_map_to_polynomial():
    K, size = K_of(800, 800, 320, 240), (640, 480)
    clip = clip_camera_from_calibration(K, size, "radial2", {"k1": -0.2, "k2": 0.05})
    assert clip.distortion_model == "POLYNOMIAL"
    assert clip.coefficients == {"k1": -0.2, "k2": 0.05, "k3": 0.0}
    clip = clip_camera_from_calibration(K, size, "radial3", {"k1": -0.2, "k2": 0.05, "k3": 0.01})
    assert clip.coefficients == {"k1": -0.2, "k2": 0.05, "k3": 0.01}
    clip = clip_camera_from_calibration(K, size, "none", {})
    assert clip.coefficients == {"k1": 0.0, "k2": 0.0, "k3": 0.0}


@pytest.mark.parametrize(
    "model,coefs",
    [
        ("radial3", {"k1": -0.2, "k2": 0.05, "k3": 0.01}),
        ("brown4", {"k1": -0.2, "k2": 0.05, "p1": 0.001, "p2": -0.002, "k3": 0.01, "k4": 0.003}),
    ],
)
def test_clip_round_trip_is_exact(model, coefs):
    K, size = K_of(812.5, 815.0, 330.25, 228.75), (640, 480)
    clip = clip_camera_from_calibration(K, size, model, coefs)
    assert clip.principal_point_pixels == (330.75, 480 - 228.75 - 0.5)
    K2, model2, coefs2 = calibration_from_clip_camera(clip, size)
    np.testing.assert_allclose(K2, K, atol=1e-9)
    assert model2 == model
    for name, value in coefs.items():
        assert coefs2[name] == pytest.approx(value, abs=1e-15)
