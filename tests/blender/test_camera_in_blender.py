"""Blender's own camera model agrees with ours: K -> camera -> K, and board corners projected through
matrix_world + calc_matrix_camera (and world_to_camera_view) equal the calibrated pinhole projection.

Blender keeps camera settings in float32 (7 significant digits), so "exact" here is 1e-6 relative:
fx ~ 1000 px reads back within 1e-3 px; the projection bound is the issue's 0.01 px.
"""
import bpy
import numpy as np
import pytest

from zhang_calib.core.tools.blender_camera import (
    BlenderCameraSettings,
    board_to_world,
    camera_from_intrinsics,
    intrinsics_from_camera,
    matrix_world_from_pose,
)
from zhang_calib.core.lens.projection import project
from zhang_calib.core.rotation import rodrigues_to_matrix
from zhang_calib.blender.scene.cameras import apply_render_settings, fill_camera_data

from projection_helpers import pixels_through_blender, pixels_through_world_to_camera_view


def K_of(fx, fy, cx, cy):
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


CASES = [
    (K_of(532.8, 532.9, 342.4, 234.5), (640, 480)),      # landscape, the sample camera
    (K_of(1500.0, 1500.0, 500.0, 1000.0), (1080, 1920)),  # portrait, off centre
    (K_of(900.0, 750.0, 700.0, 300.0), (1280, 720)),     # fx > fy
    (K_of(600.0, 780.0, 250.0, 410.0), (480, 640)),      # fy > fx, portrait
]


def _camera_object(K, size, fit):
    settings = camera_from_intrinsics(K, size, 36.0, fit)
    scene = bpy.context.scene
    apply_render_settings(scene, settings)
    cam = bpy.data.cameras.new("test")
    fill_camera_data(cam, settings)
    obj = bpy.data.objects.new("test", cam)
    scene.collection.objects.link(obj)
    return scene, obj


def _read_back(scene, cam) -> BlenderCameraSettings:
    r = scene.render
    return BlenderCameraSettings(cam.lens, cam.sensor_width, cam.sensor_height, cam.sensor_fit, cam.shift_x,
                                 cam.shift_y, r.resolution_x, r.resolution_y, r.pixel_aspect_x, r.pixel_aspect_y)


@pytest.mark.parametrize("fit", ["AUTO", "HORIZONTAL", "VERTICAL"])
@pytest.mark.parametrize("K,size", CASES)
def test_K_to_blender_camera_to_K(K, size, fit):
    scene, obj = _camera_object(K, size, fit)
    back = intrinsics_from_camera(_read_back(scene, obj.data))
    np.testing.assert_allclose(back, K, rtol=1e-6, atol=1e-6 * K[0, 0])


def _board_grid():
    xs, ys = np.meshgrid(np.linspace(-0.1, 0.3, 9), np.linspace(-0.1, 0.2, 7))
    return np.column_stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)])


@pytest.mark.parametrize("fit", ["AUTO", "HORIZONTAL", "VERTICAL"])
@pytest.mark.parametrize("K,size", CASES)
def test_projection_through_blender_matches_the_pinhole(K, size, fit):
    # A pose looking at the board from 0.6 m, tilted, so points cover the frame off its centre.
    rvec, tvec = np.array([0.25, -0.3, 0.1]), np.array([-0.08, -0.04, 0.6])
    scene, obj = _camera_object(K, size, fit)
    from mathutils import Matrix

    obj.matrix_world = Matrix(matrix_world_from_pose(rvec, tvec).tolist())
    X = _board_grid()
    expected = project(K, np.zeros(6), rvec, tvec, X)
    got = pixels_through_blender(scene, obj, board_to_world(X))
    assert np.abs(got - expected).max() < 0.01
    got2 = pixels_through_world_to_camera_view(scene, obj, board_to_world(X))
    if scene.render.pixel_aspect_x == scene.render.pixel_aspect_y:
        # world_to_camera_view ignores the pixel aspect (it frames by the resolution only), so it
        # matches only for square pixels; calc_matrix_camera is the model the renderer uses.
        assert np.abs(got2 - expected).max() < 0.01


def test_built_view_cameras_project_the_board_like_the_calibration(addon, opencv_calibration, sample_photos):
    from zhang_calib.blender.scene.build import build_scene

    cal = opencv_calibration
    scene = bpy.context.scene
    report = build_scene(scene, "opencv-left", cal, sample_photos)
    corners = np.column_stack([cal.board.object_points, np.zeros(len(cal.board.object_points))])
    corners_world = board_to_world(corners)
    # The board plane covers every corner, on the world's XY plane: its mesh is where the cameras look.
    plane = np.array([report.board.matrix_world @ v.co for v in report.board.data.vertices])
    assert np.all(plane[:, 2] == 0)
    for axis in (0, 1):
        assert plane[:, axis].min() < corners_world[:, axis].min() < corners_world[:, axis].max() < plane[:, axis].max()
    worst = 0.0
    for view, cam_obj in zip(cal.views, report.cameras):
        assert cam_obj.name == view.name.rsplit(".", 1)[0]
        expected = project(cal.K, np.zeros(6), view.rvec, view.tvec, corners)
        got = pixels_through_blender(scene, cam_obj, corners_world)
        worst = max(worst, np.abs(got - expected).max())
    assert worst < 0.01, worst
    # The animated camera holds each view's pose at its frame.
    for view in cal.views:
        scene.frame_set(report.frames[view.name])
        expected = project(cal.K, np.zeros(6), view.rvec, view.tvec, corners)
        got = pixels_through_blender(scene, report.animated, corners_world)
        assert np.abs(got - expected).max() < 0.01, view.name


def test_camera_centre_is_where_opencv_puts_it(opencv_calibration, sample_photos, addon):
    from zhang_calib.blender.scene.build import build_scene

    report = build_scene(bpy.context.scene, "c", opencv_calibration, sample_photos)
    for view, obj in zip(opencv_calibration.views, report.cameras):
        R = rodrigues_to_matrix(view.rvec)
        centre_board = -R.T @ view.tvec
        np.testing.assert_allclose(np.array(obj.matrix_world.translation), board_to_world(centre_board[None])[0],
                                   atol=1e-6)


def _assert_above_looking_down(obj):
    M = np.array(obj.matrix_world)
    assert M[2, 3] > 0.1, (obj.name, M[:3, 3])  # the sample photos are taken from 0.3-0.6 m
    assert -M[2, 2] < 0, (obj.name, -M[:3, 2])   # its viewing direction, local -Z, points down


def test_cameras_are_above_the_board_looking_down(opencv_calibration, sample_photos, addon):
    # Match-movers expect the board on the ground and the cameras above it (world z > 0), each looking
    # down: Blender cameras look along their local -Z, so that axis must have a negative world z.
    from zhang_calib.blender.scene.build import build_scene

    scene = bpy.context.scene
    report = build_scene(scene, "above", opencv_calibration, sample_photos)
    assert len(report.cameras) == len(opencv_calibration.views)
    for obj in report.cameras:
        _assert_above_looking_down(obj)
    for view in opencv_calibration.views:
        scene.frame_set(report.frames[view.name])
        _assert_above_looking_down(report.animated)
    # The board's printed face (every polygon's normal: the plane is cut along the pattern's grid, so its
    # wireframe draws the squares) faces up, at the cameras.
    polygons = report.board.data.polygons
    assert len(polygons) == 12 * 9  # 9 x 6 inner corners: 10 x 7 squares, cut at each, and the paper's edges
    for polygon in polygons:
        normal = np.array(report.board.matrix_world.to_3x3() @ polygon.normal)
        np.testing.assert_allclose(normal, [0, 0, 1], atol=1e-6)
    # Frustums at the board's scale (half its 0.2 m side), not Blender's 1 m, so the board stays visible.
    for obj in [*report.cameras, report.animated, report.overscan]:
        assert obj.data.display_size == pytest.approx(0.1, rel=1e-6)
