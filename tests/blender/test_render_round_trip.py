"""Render round trip: Cycles renders the board plane from 6 known cameras (off-centre shift, a known
lens); we detect, calibrate and rebuild, and the rebuilt cameras must match the originals.

The originals are set up the way a Blender user would, straight from Blender properties (lens,
shift, a location and a look-at rotation), not through our conversion, so the test checks the whole
chain against Blender itself. Tolerances are the issue's: lens 0.2 %, shift 0.002, position 1 mm at
0.5 m, rotation 0.1 degree. Renders are small (640 x 480) and cheap (16 samples, CPU, 16-bit PNG).
"""
from __future__ import annotations

import math

import bpy
import pytest
from mathutils import Euler, Matrix, Vector

from zhang_calib.blender.pipeline import run_calibration, run_detection
from zhang_calib.core.options import CalibrationOptions
from zhang_calib.blender.scene.board_plane import build_board
from zhang_calib.blender.scene.build import build_scene
from zhang_calib.core.patterns import BoardSpec

pytestmark = pytest.mark.slow  # Cycles renders

W, H = 640, 480
LENS, SHIFT_X, SHIFT_Y = 30.0, 0.035, -0.025  # millimetres, frame units: clearly off centre
SPEC = BoardSpec("chessboard", 9, 6, 0.025)    # odd cols + rows: no half-turn ambiguity
CENTRE = Vector((0.1, 0.0625, 0.0))            # the middle of the inner corners, board coordinates
# The board lies face up on the world's XY plane: board coordinates turned over, a half turn about X
# (written here with mathutils, not through our T_world_board, so the convention itself is checked).
WORLD_FROM_BOARD = Matrix.Rotation(math.pi, 4, "X")
# (tilt from the board normal, azimuth, roll), degrees; the camera looks from the board's -Z side,
# which is above the board in the world.
VIEWS = [(0, 0, 0), (45, 0, 10), (45, 90, -15), (45, 180, 5), (45, 270, 20), (40, 45, -30), (40, 135, 0),
         (40, 225, 15), (40, 315, -10)]


def _true_camera(scene, index, tilt, azimuth, roll, distance=0.5):
    cam = bpy.data.cameras.new(f"truth{index}")
    cam.lens, cam.sensor_width, cam.sensor_fit = LENS, 36.0, "AUTO"
    cam.shift_x, cam.shift_y = SHIFT_X, SHIFT_Y
    cam.clip_start = 0.01
    obj = bpy.data.objects.new(f"truth{index}", cam)
    scene.collection.objects.link(obj)
    t, a = math.radians(tilt), math.radians(azimuth)
    direction = Vector((math.sin(t) * math.cos(a), math.sin(t) * math.sin(a), -math.cos(t)))
    location = CENTRE + distance * direction  # board coordinates
    look = (CENTRE - location).normalized()
    # Blender cameras look down -Z; keep the board's +y (down the rows) pointing down in the image.
    rotation = look.to_track_quat("-Z", "Y").to_matrix()
    rotation = rotation @ Euler((0, 0, math.radians(roll))).to_matrix()
    obj.matrix_world = WORLD_FROM_BOARD @ Matrix.Translation(location) @ rotation.to_4x4()
    assert obj.matrix_world.translation.z > 0.3  # above the board, as a user would place it
    return obj


@pytest.fixture(scope="module")
def renders(tmp_path_factory):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    folder = tmp_path_factory.mktemp("renders")
    scene = bpy.context.scene
    collection = bpy.data.collections.new("truth")
    scene.collection.children.link(collection)
    # About 1.5 texels per screen pixel: little texture aliasing left for the samples to average.
    build_board(collection, "truth", SPEC.board(), pixels_per_square=40)
    render = scene.render
    render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 32
    scene.cycles.max_bounces = 0  # an emission plane needs no light paths, only anti-aliasing samples
    scene.cycles.use_denoising = False
    render.resolution_x, render.resolution_y, render.resolution_percentage = W, H, 100
    render.threads_mode, render.threads = "FIXED", 2
    render.image_settings.file_format = "PNG"
    render.image_settings.color_mode = "BW"
    render.image_settings.color_depth = "16"
    scene.view_settings.view_transform = "Standard"
    truths = {}
    for i, (tilt, azimuth, roll) in enumerate(VIEWS):
        obj = _true_camera(scene, i, tilt, azimuth, roll)
        bpy.context.view_layer.update()
        scene.camera = obj
        render.filepath = str(folder / f"render{i + 1:02d}.png")
        bpy.ops.render.render(write_still=True)
        truths[f"render{i + 1:02d}.png"] = (obj.matrix_world.copy(), obj.data.lens, obj.data.shift_x,
                                           obj.data.shift_y)
    return folder, truths


def test_rebuilt_cameras_match_the_rendered_ones(renders):
    folder, truths = renders
    run = run_detection([str(folder)], SPEC)
    assert run.observations is not None and len(run.observations.views) == len(VIEWS), run.failures()
    cal = run_calibration(run.observations, CalibrationOptions(model="none"))
    print("K", cal.K.round(3).tolist(), cal.distortion, cal.rms_px, cal.std)
    assert cal.rms_px < 0.25  # clean renders: detection noise only

    bpy.ops.wm.read_factory_settings(use_empty=True)
    report = build_scene(bpy.context.scene, "rebuilt", cal, run.detected_paths(), sensor_mm=36.0, fit="AUTO")
    worst = {"lens_rel": 0.0, "shift": 0.0, "position_mm": 0.0, "rotation_deg": 0.0}
    for obj in report.cameras:
        matrix, lens, shift_x, shift_y = truths[obj["zhang_calib_view"]]
        worst["lens_rel"] = max(worst["lens_rel"], abs(obj.data.lens / lens - 1))
        worst["shift"] = max(worst["shift"], abs(obj.data.shift_x - shift_x), abs(obj.data.shift_y - shift_y))
        worst["position_mm"] = max(worst["position_mm"],
                                   1000 * (obj.matrix_world.translation - matrix.translation).length)
        difference = matrix.to_3x3().transposed() @ obj.matrix_world.to_3x3()
        worst["rotation_deg"] = max(worst["rotation_deg"], math.degrees(difference.to_quaternion().angle))
    print(f"Blender {bpy.app.version_string} render round trip, worst of {len(VIEWS)} views: {worst}, "
          f"RMS {cal.rms_px:.4f} px")
    assert worst["lens_rel"] < 0.002, worst
    assert worst["shift"] < 0.002, worst
    assert worst["position_mm"] < 1.0, worst
    assert worst["rotation_deg"] < 0.1, worst
