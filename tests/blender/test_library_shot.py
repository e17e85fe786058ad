"""A camera whose focal length is animated, rebuilt through a lens library (blender/scene/library_shot.py):
at three frames our keyed camera projects a board, through Blender's own camera model, within 0.01 px of
the library's interpolated lens there; its per-frame ST maps are that lens's; a clip gets the nearest
station and says so."""
from __future__ import annotations

import numpy as np
import pytest
import bpy
from mathutils import Matrix

from projection_helpers import pixels_through_blender
from zhang_calib.blender.scene.library_shot import build_library_shot
from zhang_calib.core.library.build import build_library
from zhang_calib.core.library.evaluate import calibration_at
from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.tools.overscan import overscan_camera
from zhang_calib.core.tools.stmap import build_stmap
from zhang_calib.core.library.synthetic import zoom_station
from zhang_calib.core.library.build import StationInput

SENSOR_MM = 23.5


@pytest.fixture(scope="module")
def library():
    rng = np.random.default_rng(4)
    inputs = []
    for f in (18.0, 30.0, 42.0, 55.0):
        settings, obs = zoom_station(f, rng, n_views=8, image_size=(360, 240))  # small maps: fast
        inputs.append(StationInput(f"synthetic/{f:g}mm", settings, {"focal": "given"}, obs))
    return build_library(inputs, CalibrationOptions(model="radial3", fix_aspect=True))


def zooming_camera(scene, lenses: dict):
    cam = bpy.data.cameras.new("shot cam")
    obj = bpy.data.objects.new("shot cam", cam)
    scene.collection.objects.link(obj)
    obj.matrix_world = Matrix.Translation((0.3, -2.0, 1.2)) @ Matrix.Rotation(1.2, 4, "X")
    for frame, lens in lenses.items():
        cam.lens = lens
        cam.keyframe_insert("lens", frame=frame)
    from zhang_calib.blender.scene.animated_camera import _fcurves
    for curve in _fcurves(cam.animation_data.action):
        for key in curve.keyframe_points:
            key.interpolation = "LINEAR"
    return obj


def test_keyed_intrinsics_project_the_board_like_the_library(library, tmp_path):
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, 3
    user = zooming_camera(scene, {1: 20.0, 3: 48.0})
    shot = build_library_shot(scene, "kit", library, user, SENSOR_MM, plate_dir=tmp_path)
    assert [round(f, 6) for f, _ in shot.settings.values()] == [20.0, 34.0, 48.0]
    xs, ys = np.meshgrid(np.linspace(-0.25, 0.25, 7), np.linspace(-0.15, 0.15, 5))
    depth = 1.5
    cv_points = np.column_stack([xs.ravel(), ys.ravel(), np.full(xs.size, depth)])  # OpenCV camera frame
    for frame in (1, 2, 3):
        scene.frame_set(frame)
        focal = shot.settings[frame][0]
        cal = calibration_at(library, focal)
        camera = shot.camera.evaluated_get(bpy.context.evaluated_depsgraph_get())
        # OpenCV camera axes (x right, y down, z forward) are Blender's (x, -y, -z), in the user's camera.
        world = np.array([user.matrix_world @ __import__("mathutils").Vector((x, -y, -z)) for x, y, z in cv_points])
        got = pixels_through_blender(scene, camera, world)
        K = np.asarray(cal.K)
        expected = (cv_points[:, :2] / depth) @ K[:2, :2].T + K[:2, 2]
        assert np.abs(got - expected).max() < 0.01, frame
    # Frame 2's undistort map, read back from its EXR, is the library's lens at 34 mm.
    factor = shot.overscan["zhang_calib_overscan"]
    cal = calibration_at(library, 34.0)
    expected = build_stmap(cal, "undistort", overscan_camera(cal, factor)).rgba()
    image = bpy.data.images.load(str(tmp_path / "kit stmaps" / "undistort.0002.exr"))
    image.colorspace_settings.name = "Non-Color"
    pixels = np.array(image.pixels[:], np.float32).reshape(image.size[1], image.size[0], 4)[::-1]
    assert pixels.shape == expected.shape
    valid = expected[..., 3] > 0
    assert np.abs(pixels[..., :2][valid] - expected[..., :2][valid]).max() < 1e-5


def test_the_clip_takes_the_nearest_station(library, tmp_path):
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, 2
    user = zooming_camera(scene, {1: 40.0, 2: 44.0})
    clip_image = tmp_path / "plate.png"
    image = bpy.data.images.new("plate", 360, 240)
    image.filepath_raw, image.file_format = str(clip_image), "PNG"
    image.save()
    clip = bpy.data.movieclips.load(str(clip_image))
    shot = build_library_shot(scene, "kit", library, user, SENSOR_MM, plate_dir=tmp_path, clip=clip)
    assert shot.station == "42mm@2m" and clip["zhang_calib_station"] == "42mm@2m"
    station = next(s for s in library.stations if s.name == "42mm@2m")
    assert clip.tracking.camera.focal_length_pixels == pytest.approx(station.calibration.fx, rel=1e-6)
    assert any("station 42mm@2m, the nearest to the shot's median 44 mm" in n for n in shot.notes)


def test_a_frame_outside_the_range_is_refused_by_frame(library, tmp_path):
    from zhang_calib.core.errors import InputError

    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, 4
    user = zooming_camera(scene, {1: 40.0, 4: 70.0})
    with pytest.raises(InputError, match=r"frame 3 of 'shot cam': focal length 60 mm is outside the library's range"):
        build_library_shot(scene, "kit", library, user, SENSOR_MM, plate_dir=tmp_path)


def test_the_panel_takes_a_library(library, addon, tmp_path):
    """Lens Library in the panel: the lens at a setting becomes the current result; Build Shot keys the
    shot's camera's lens; both refuse what they cannot do, with a report."""
    from zhang_calib.blender import result_store
    from zhang_calib.core.library.record import save_library

    path = tmp_path / "kit.json"
    save_library(library, path)
    scene = bpy.context.scene
    scene.zhang_calib.name = "kit"
    props = scene.zhang_calib_library
    props.path = str(path)
    props.focal_mm = 36.0
    assert bpy.ops.zhangcalib.library_at() == {"FINISHED"}
    cal, _ = result_store.load_result("kit")
    assert cal.K[0, 0] == pytest.approx(calibration_at(library, 36.0).K[0, 0], rel=1e-9)
    props.focal_mm = 80.0
    with pytest.raises(RuntimeError, match="focal length 80 mm is outside the library's range"):
        bpy.ops.zhangcalib.library_at()
    with pytest.raises(RuntimeError, match="choose the shot's camera"):
        bpy.ops.zhangcalib.library_shot()


def test_an_anamorphic_shot_holds_one_squeeze_and_says_what_it_costs(tmp_path):
    """An anamorphic lens's pixel aspect is its squeeze, which its distortion reads too: the shot's one
    aspect becomes every frame's squeeze (fx stays fy / squeeze), its cost is measured across the frame,
    and the hint is one --fix squeeze, not --fix-aspect (which the anamorphic model refuses)."""
    from zhang_calib.blender.scene.library_shot import _moved_px, _one_aspect
    from zhang_calib.core.lens.distortion import FULL_ORDER
    from zhang_calib.core.library.settings import LensSettings
    from zhang_calib.core.synthetic import random_scene

    size, rng, inputs = (360, 240), np.random.default_rng(12), []
    for f, squeeze in ((18.0, 1.45), (30.0, 1.5), (42.0, 1.55)):
        fy = f / 24.0 * size[0]
        K = np.array([[fy / squeeze, 0.0, size[0] / 2 + 3.0], [0.0, fy, size[1] / 2 - 2.0], [0.0, 0.0, 1.0]])
        full = np.zeros(len(FULL_ORDER))
        for slot, value in (("cx02", -0.01 * 18.0 / f), ("cy02", -0.02 * 18.0 / f), ("squeeze", squeeze)):
            full[FULL_ORDER.index(slot)] = value
        obs, _, _ = random_scene(10, 9, 6, rng, noise_px=0.1, image_size=size, K=K, full=full, model="anamorphic4",
                                 board_fraction=0.7, spread=0.3)
        inputs.append(StationInput(f"synthetic/{f:g}mm", LensSettings(f, 2.0), {"focal": "given"}, obs))
    library = build_library(inputs, CalibrationOptions(model="anamorphic4"))
    frames = {1: calibration_at(library, 20.0), 2: calibration_at(library, 40.0)}
    held, aspect, worst = _one_aspect(frames, library.image_size)
    for frame, cal in held.items():
        assert cal.distortion["squeeze"] == aspect and cal.fy / cal.fx == pytest.approx(aspect, rel=1e-12)
        assert cal.fx == frames[frame].fx
    assert worst == max(_moved_px(frames[f], held[f]) for f in frames) > 1.0
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, 3
    shot = build_library_shot(scene, "anamorphic kit", library, zooming_camera(scene, {1: 20.0, 3: 40.0}), SENSOR_MM,
                              plate_dir=tmp_path)
    (warning,) = [n for n in shot.notes if n.startswith("warning: the library's pixel aspect")]
    assert "px off in the frame: build the library with one squeeze, --fix squeeze=" in warning
    assert "--fix-aspect" not in warning
