"""A camera whose focal length is animated, rebuilt through a lens library (blender/scene/library_shot.py):
at three frames our keyed camera projects a board, through Blender's own camera model, within 0.01 px of
the library's interpolated lens there; its per-frame ST maps are that lens's; a clip gets the nearest
station and says so."""
from __future__ import annotations

import numpy as np
import pytest
import bpy
from mathutils import Matrix

from conftest import WindowManager, compositor_result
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
    # With a plate, the undistort path reads its per-frame maps too, and the clip is its source.
    tree = shot.compositor.tree
    assert tree.nodes["ZhangCalib kit stmap-undistort source"].clip == clip
    group = tree.nodes["ZhangCalib kit stmap-undistort"].node_tree
    assert group.name == "kit: exact undistort (ST map per frame)"
    maps = [n.image for n in group.nodes if n.bl_idname == "CompositorNodeImage"]
    assert maps and all(m.source == "SEQUENCE" and "undistort" in m.filepath and ".0001.exr" in m.filepath
                        for m in maps)
    assert any("the compositor's exact distort render and undistort plate paths read them" in n for n in shot.notes)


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


def _ramp(path, size):
    """An EXR whose pixel (u, v) holds (u, v): through a Map UV path each output pixel then holds the
    source position it was sampled from (bilinear interpolation reproduces a ramp exactly)."""
    from zhang_calib.exchange.exr import write_exr

    w, h = size
    rows, cols = np.mgrid[0:h, 0:w].astype(np.float32)
    write_exr(path, np.dstack([cols, rows, np.zeros_like(cols), np.ones_like(cols)]))
    return str(path)


def _composite(scene, frame, path):
    """The scene's compositor at `frame`, read back from a 32-bit EXR."""
    scene.frame_set(frame)
    return compositor_result(scene, path)


def test_the_compositor_bends_each_frame_with_that_frames_lens(library, tmp_path):
    """Build Shot's exact paths read the per-frame maps as image sequences: rendered at the first and last
    frames (1001 and 1003, a shot's usual numbering) of a 20 -> 48 mm zoom, the distort path samples the overscanned render where that frame's lens (the
    library's, evaluated independently here) says, to 0.05 px, and the two frames differ by pixels."""
    from zhang_calib.blender.scene.compositor import connect_output
    from zhang_calib.blender.scene.stmap_images import load_stmap_image
    from zhang_calib.blender.scene.stmap_nodes import map_uv_is_bilinear
    from zhang_calib.core.lens.distortion import full_vector
    from zhang_calib.core.lens.undistort import undistort_pixels

    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1001, 1003
    user = zooming_camera(scene, {1001: 20.0, 1003: 48.0})
    shot = build_library_shot(scene, "kit", library, user, SENSOR_MM, plate_dir=tmp_path)
    assert any("the compositor's exact distort render path reads them frame by frame" in n for n in shot.notes)
    tree = shot.compositor.tree
    group = next(n for n in tree.nodes if n.bl_idname == "CompositorNodeGroup").node_tree
    assert group.name == "kit: exact redistort (ST map per frame)"
    images = [n for n in group.nodes if n.bl_idname == "CompositorNodeImage"]
    assert len(images) == (1 if map_uv_is_bilinear() else 4)
    folder = tmp_path / "kit stmaps"
    for node in images:
        assert node.image.source == "SEQUENCE"
        assert (node.frame_start, node.frame_offset, node.frame_duration) == (1001, 1000, 3)
        expected_first = folder / ("redistort.1001.exr" if len(images) == 1 else f"taps/redistort-tap{node.name[-1]}.1001.exr")
        assert bpy.path.abspath(node.image.filepath) == str(expected_first)
        for frame in (1001, 1002, 1003):  # every file of the sequence is on disk
            assert (expected_first.parent / expected_first.name.replace("1001", str(frame))).is_file()
    # The distort path's source: a ramp of the overscanned size in place of the overscan render's frames.
    source = tree.nodes["ZhangCalib kit stmap-redistort source"]
    w_o, h_o = shot.overscan["zhang_calib_render_size"]
    source.image = load_stmap_image(_ramp(tmp_path / "ramp.exr", (w_o, h_o)))
    assert connect_output(scene, "kit", exact=True) == "exact"
    for node in [n for n in tree.nodes if n.bl_idname == "CompositorNodeRLayers"]:
        tree.nodes.remove(node)  # nothing to render: the compositor alone
    factor = shot.overscan["zhang_calib_overscan"]
    W, H = library.image_size
    grid = np.stack(np.meshgrid(np.arange(W, dtype=float), np.arange(H, dtype=float)), axis=-1)
    expected = {}
    for frame in (1001, 1003):
        cal = calibration_at(library, shot.settings[frame][0])
        oc = overscan_camera(cal, factor)
        assert tuple(oc.size) == (w_o, h_o)
        expected[frame], ok = undistort_pixels(np.asarray(cal.K), full_vector(cal.model, cal.distortion), grid,
                                               K_ideal=oc.K)
        out = _composite(scene, frame, tmp_path / f"out{frame}.exr")
        assert out.shape[:2] == (H, W)
        inner = ok & (expected[frame][..., 0] > 1.5) & (expected[frame][..., 0] < w_o - 2.5)
        inner &= (expected[frame][..., 1] > 1.5) & (expected[frame][..., 1] < h_o - 2.5)
        error = np.hypot(*(out[..., :2] - expected[frame]).transpose(2, 0, 1))[inner]
        print(f"Blender {bpy.app.version_string} frame {frame}: median {np.median(error):.2e} px, "
              f"max {error.max():.2e} px over {inner.sum()} pixels")
        assert inner.sum() > 0.95 * W * H and error.max() < 0.05, frame
    # The lenses of the two frames are far apart: a still map would be pixels off at one of them.
    assert np.hypot(*(expected[1003] - expected[1001]).transpose(2, 0, 1)).max() > 10


def test_render_overscan_frames_switches_a_shot_to_its_exact_path(library, addon, tmp_path):
    """Render Overscan Frames after Build Shot, with no calibration stored: it records the frames as the
    shot's, and the distort path drives the output; a rebuild of the same shot keeps it, another zoom
    goes back to the plain render until its frames are rendered."""
    from zhang_calib.blender import result_store
    from zhang_calib.blender.scene.compositor import output_source
    from zhang_calib.blender.scene.overscan_render import find_render_scene

    scene = bpy.context.scene
    scene.zhang_calib.name = "kit"
    scene.frame_start, scene.frame_end = 1, 2
    user = zooming_camera(scene, {1: 24.0, 2: 40.0})
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "shot.blend"))  # the frames go next to it
    scene = bpy.context.scene
    user = bpy.data.objects["shot cam"]
    build_library_shot(scene, "kit", library, user, SENSOR_MM)
    assert not result_store.has_result("kit") and output_source(scene, "kit") == "plain"
    render_scene = find_render_scene("kit")
    render_scene.render.engine = "CYCLES"
    render_scene.cycles.samples = 1
    assert bpy.ops.zhangcalib.render_overscan() == {"FINISHED"}
    assert all((tmp_path / "kit overscan" / f"{f:04d}.exr").is_file() for f in (1, 2))
    assert output_source(scene, "kit") == "exact"
    build_library_shot(scene, "kit", library, user, SENSOR_MM)
    assert output_source(scene, "kit") == "exact"  # the same shot: its frames still hold
    user.data.lens = 44.0
    user.data.keyframe_insert("lens", frame=2)
    build_library_shot(scene, "kit", library, user, SENSOR_MM)
    assert output_source(scene, "kit") == "plain"  # another lens at frame 2: those frames are not its


def _modal_shot(library, tmp_path):
    """The Build Shot operator's state as `invoke` leaves it, for a 3-frame zoom, and a context for it."""
    from types import SimpleNamespace

    from zhang_calib.blender.library_ops import ZHANGCALIB_OT_library_shot as BuildShot
    from zhang_calib.core.library.record import save_library

    save_library(library, tmp_path / "kit.json")
    scene = bpy.context.scene
    scene.zhang_calib.name = "kit"
    scene.frame_start, scene.frame_end = 1, 3
    props = scene.zhang_calib_library
    props.path, props.camera = str(tmp_path / "kit.json"), zooming_camera(scene, {1: 20.0, 3: 48.0})
    op = SimpleNamespace(_timer="timer", _done=0, _total=6, reports=[])
    op.report = lambda kind, text: op.reports.append((set(kind).pop(), text))
    for name in ("_start", "_report_shot", "_status", "_stop", "modal"):
        setattr(op, name, getattr(BuildShot, name).__get__(op))
    context = SimpleNamespace(window_manager=WindowManager(), scene=scene, workspace=None)
    op._steps = op._start(context)
    scene.zhang_calib.busy = True
    return op, context


def _event(kind):
    from types import SimpleNamespace

    return SimpleNamespace(type=kind, value="PRESS" if kind == "ESC" else "NOTHING")


def test_build_shot_shows_its_progress_a_step_at_a_time(library, addon, tmp_path):
    """The button's Build Shot runs a step per timer tick: each frame's lens, then each frame's maps,
    with the progress bar and the busy line, and builds the shot at the end."""
    op, context = _modal_shot(library, tmp_path)
    statuses, result = [], {"PASS_THROUGH"}
    for _ in range(20):
        result = op.modal(context, _event("TIMER"))
        if result != {"PASS_THROUGH"}:
            break
        statuses.append(context.scene.zhang_calib.status_text)
    assert result == {"FINISHED"}
    updates = [args[0] for name, args in context.window_manager.calls if name == "progress_update"]
    assert updates == [1, 2, 3, 4, 5, 6]
    assert statuses[0] == "Building the shot: the lens at frame 1, 1 of 6 steps (Esc cancels)"
    assert statuses[-1] == "Building the shot: the ST maps of frame 3, 6 of 6 steps (Esc cancels)"
    assert ("progress_end", ()) in context.window_manager.calls
    settings = context.scene.zhang_calib
    assert not settings.busy and settings.status_text == ""
    assert "kit lens" in bpy.data.objects
    assert any("follows 'shot cam' with the library's lens at each of its 3 frames" in text for _, text in op.reports)


@pytest.mark.parametrize("how", ["Esc", "the Cancel button"])
def test_build_shot_cancelled_leaves_the_scene_as_it_was(library, addon, tmp_path, how):
    """Esc, or the busy line's Cancel, stops Build Shot between steps; until its last step it has only
    evaluated lenses and written map files, so the scene has no camera, overscan scene or nodes of it."""
    from zhang_calib.blender.scene.node_tree import compositor_tree, is_our_node
    from zhang_calib.blender.scene.overscan_render import find_render_scene

    op, context = _modal_shot(library, tmp_path)
    for _ in range(4):  # the three lenses and the first frame's maps
        assert op.modal(context, _event("TIMER")) == {"PASS_THROUGH"}
    if how == "Esc":
        result = op.modal(context, _event("ESC"))
    else:
        assert bpy.ops.zhangcalib.cancel_detection() == {"FINISHED"}
        result = op.modal(context, _event("TIMER"))
    assert result == {"CANCELLED"}
    assert op.reports == [("WARNING", "Build Shot cancelled after 4 of 6 steps: the scene is as it was (ST map "
                                      "files written so far stay)")]
    settings = context.scene.zhang_calib
    assert not settings.busy and not settings.cancel_requested and settings.status_text == ""
    assert "kit lens" not in bpy.data.objects and "kit" not in bpy.data.collections
    tree = compositor_tree(context.scene)
    assert tree is None or not any(is_our_node(n, "kit") for n in tree.nodes)
    assert find_render_scene("kit") is None and context.scene.render.resolution_x == 1920  # Blender's default


def test_a_rendered_zoom_lands_where_each_frames_lens_puts_it(library, tmp_path):
    """End to end, as a user would: Build Shot, render the overscan scene's frames (Cycles, one sample at
    each pixel centre, a plane whose emission is its own world position), then the main scene's compositor
    at each frame. Every plate pixel holds the world point it sees: projected through the library's lens
    at that frame (distortion included) from the shot's camera, it must land back on that pixel."""
    from mathutils import Vector

    from test_build_exact_paths import _point_sampling_cycles, _position_plane
    from zhang_calib.blender.scene.compositor import connect_output
    from zhang_calib.core.lens.distortion import full_vector
    from zhang_calib.core.lens.projection import project

    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, 2
    user = zooming_camera(scene, {1: 20.0, 2: 48.0})
    user.matrix_world = Matrix.Translation((0.2, -0.1, 3.0)) @ Matrix.Rotation(0.1, 4, "Z")  # looking down
    _position_plane(scene.collection)
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "zoom.blend"))
    scene, user = bpy.context.scene, bpy.data.objects["shot cam"]
    shot = build_library_shot(scene, "kit", library, user, SENSOR_MM)
    render_scene = next(s for s in bpy.data.scenes if s.camera == shot.overscan)
    _point_sampling_cycles(render_scene)
    render_scene.render.image_settings.color_depth = "32"  # positions, not colours: full float
    bpy.ops.render.render(animation=True, scene=render_scene.name)
    assert connect_output(scene, "kit", exact=True) == "exact"
    tree = shot.compositor.tree
    for node in [n for n in tree.nodes if n.bl_idname == "CompositorNodeRLayers"]:
        tree.nodes.remove(node)
    W, H = library.image_size
    grid = np.stack(np.meshgrid(np.arange(W, dtype=float), np.arange(H, dtype=float)), axis=-1).reshape(-1, 2)
    to_camera = user.matrix_world.inverted()
    lenses = {frame: calibration_at(library, shot.settings[frame][0]) for frame in (1, 2)}

    def seen_through(cal, points):
        return project(np.asarray(cal.K), full_vector(cal.model, cal.distortion), np.zeros(3), np.zeros(3), points,
                       cal.model)

    for frame in (1, 2):
        out = _composite(scene, frame, tmp_path / f"plate{frame}.exr")
        assert out.shape[:2] == (H, W) and np.abs(out[..., 3] - 1).max() < 1e-4  # every pixel filled
        blender = np.array([to_camera @ Vector((x, y, 0.0)) for x, y in out[..., :2].reshape(-1, 2)])
        opencv = blender * np.array([1.0, -1.0, -1.0])  # Blender's camera axes (x, -y, -z)
        error = np.hypot(*(seen_through(lenses[frame], opencv) - grid).T)
        print(f"Blender {bpy.app.version_string} rendered zoom, frame {frame} ({shot.settings[frame][0]:g} mm): "
              f"median {np.median(error):.2e} px, max {error.max():.2e} px over {W}x{H} plate pixels")
        assert error.max() < 0.05, (frame, np.median(error), error.max())
    # Frame 2's world points seen through frame 1's lens are far off: the frames were told apart.
    wrong = np.hypot(*(seen_through(lenses[1], opencv) - grid).T)
    print(f"frame 2's render seen through frame 1's lens: up to {wrong.max():.1f} px off")
    assert wrong.max() > 50
