"""Use Active Clip: a movie clip in the scene as the calibration's source, in bpy 4.2 and 5.0.

- Which scene frame shows which frame of a clip is measured by rendering a Movie Clip node (each
  frame of a generated clip has its own grey level), for movies and sequences, with the clip moved
  in time and offset; `active_clip.ClipTiming` must say the same.
- The stored 6 s test clip (tests/data/video) is detected, calibrated and built through the panel's
  operators, as an artist would: the chosen frames become the photo list, the clip's tracking camera
  gets the lens, and the animated camera, keyed at each chosen frame's scene frame, projects the
  board onto the corners detected in that frame.
- `blend clip.mp4` does the same headless.
"""
from pathlib import Path

import bpy
import cv2
import numpy as np
import pytest

from projection_helpers import pixels_through_blender
from zhang_calib.blender.active_clip import clip_timing, view_number
from zhang_calib.blender.panels.common import next_step
from zhang_calib.blender.panels.photos import row_name
from zhang_calib.cli import main
from zhang_calib.core.tools.blender_camera import board_to_world
from zhang_calib.core.lens.distortion import FULL_ORDER, full_vector
from zhang_calib.core.lens.projection import project

REPO = Path(__file__).resolve().parents[2]
CLIP = REPO / "tests" / "data" / "video" / "board-6s.mp4"
PATTERN = ["--pattern", "chessboard", "--cols", "9", "--rows", "6", "--square", "25mm"]
SIZE = (64, 48)


def _grey_clip(folder: Path):
    """A 20-frame MJPG movie and the same frames as shot_0005.png ... shot_0024.png: the n-th (from 0) is
    grey 10 n + 5."""
    (folder / "seq").mkdir()
    writer = cv2.VideoWriter(str(folder / "grey.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 25, SIZE)
    for n in range(20):
        image = np.full((SIZE[1], SIZE[0], 3), 10 * n + 5, np.uint8)
        writer.write(image)
        cv2.imwrite(str(folder / "seq" / f"shot_{n + 5:04d}.png"), image)
    writer.release()
    return folder / "grey.avi", folder / "seq"


def _shown_frame(scene, clip, frame: int, out: Path) -> int:
    """Which of the grey frames (n, from 0) the clip shows at scene `frame`, read off a render of its node."""
    scene.frame_set(frame)
    scene.render.resolution_x, scene.render.resolution_y = SIZE
    scene.render.resolution_percentage = 100
    scene.render.engine = "BLENDER_WORKBENCH"
    scene.view_settings.view_transform = "Standard"
    if "compositing_node_group" in bpy.types.Scene.bl_rna.properties:  # 5.0's compositor
        tree = scene.compositing_node_group or bpy.data.node_groups.new("probe", "CompositorNodeTree")
        scene.compositing_node_group = tree
        if not tree.interface.items_tree:
            tree.interface.new_socket("Image", in_out="OUTPUT", socket_type="NodeSocketColor")
        output = "NodeGroupOutput"
    else:
        scene.use_nodes = True
        tree = scene.node_tree
        output = "CompositorNodeComposite"
    tree.nodes.clear()
    node = tree.nodes.new("CompositorNodeMovieClip")
    node.clip = clip
    tree.links.new(node.outputs["Image"], tree.nodes.new(output).inputs[0])
    scene.render.filepath = str(out)
    scene.render.image_settings.file_format = "PNG"
    bpy.ops.render.render(write_still=True)
    return int(round((cv2.imread(str(out)).mean() - 5) / 10))


@pytest.mark.parametrize("kind", ["movie", "sequence"])
def test_the_timing_says_which_frame_blender_shows(tmp_path, kind):
    movie, sequence = _grey_clip(tmp_path)
    # A sequence loaded from its 6th file starts there: Blender's frame 0 is shot_0010, file number 10.
    clip = bpy.data.movieclips.load(str(movie if kind == "movie" else sequence / "shot_0010.png"))
    first = 0 if kind == "movie" else 10
    scene = bpy.context.scene
    for start, offset in ((1, 0), (10, 0), (10, 3)):
        clip.frame_start, clip.frame_offset = start, offset
        timing = clip_timing(clip)
        assert timing.first_number == first
        for number in (first + offset, first + offset + 1, first + offset + 4):
            grey_index = _shown_frame(scene, clip, timing.scene_frame(number), tmp_path / "shot.png")
            shown = grey_index + (5 if kind == "sequence" else 0)  # the movie's frame, or the file's number
            assert shown == number, (kind, start, offset, number)
        last = clip.frame_duration - 1 + first
        assert timing.numbers_shown(start, start + 1000) == (first + offset, last)
        assert timing.numbers_shown(start - 50, start - 40) is None


def _load_test_clip(scene, frame_start=101, frame_offset=0):
    clip = bpy.data.movieclips.load(str(CLIP))
    clip.frame_start, clip.frame_offset = frame_start, frame_offset
    scene.active_clip = clip
    return clip


def test_use_active_clip_detects_calibrates_and_builds(addon):
    scene = bpy.context.scene
    clip = _load_test_clip(scene)
    scene.frame_start, scene.frame_end = 111, 190  # the clip's frames 10 to 89
    settings = scene.zhang_calib
    settings.cols, settings.rows, settings.square = 9, 6, 0.025
    settings.max_frames = 12
    assert bpy.ops.zhangcalib.use_active_clip() == {"FINISHED"}
    assert settings.source == "CLIP" and settings.clip == clip
    assert "press Detect to choose frames" in next_step(bpy.context)
    assert bpy.ops.zhangcalib.detect() == {"FINISHED"}
    rows = list(settings.photos)
    assert row_name(settings, rows[0]) == f"frame {view_number(rows[0].view_name) + 101}"  # the timeline's number
    assert 3 <= len(rows) <= 12 and "frames chosen" in settings.clip_summary
    numbers = [view_number(r.view_name) for r in rows]
    assert all(r.view_name.startswith("board-6s.mp4#") for r in rows) and all(10 <= n <= 89 for n in numbers)
    assert all(Path(r.filepath).suffix == ".png" and Path(r.filepath).is_file() for r in rows)
    assert bpy.ops.zhangcalib.calibrate() == {"FINISHED"}
    from zhang_calib.blender import result_store

    cal, _ = result_store.load_result(settings.name)
    assert abs(cal.fx - 467.2) / 467.2 < 0.01 and cal.rms_px < 0.5  # the clip's truth: fx 467.2 px
    assert bpy.ops.zhangcalib.build_scene() == {"FINISHED"}
    assert (scene.frame_start, scene.frame_end) == (111, 190)  # the user's shot, left as it was
    assert len(bpy.data.movieclips) == 1  # the user's clip, no clip of stills
    assert clip.tracking.camera.focal_length_pixels == pytest.approx(cal.fx, rel=1e-6)
    cameras = sorted(o.name for o in bpy.data.objects if o.get("zhang_calib_view"))
    assert cameras == sorted(f"board-6s#{view_number(v.name):03d}" for v in cal.views)  # one per frame, by number
    animated = next(o for o in bpy.data.objects if o.name.endswith(" views"))
    obs, _, _ = result_store.load_observations(settings.name)
    detected = {v.name: v for v in obs.views}
    for view in cal.views:
        # At the view's scene frame (number - 0 + frame_start 101 - frame_offset 0), the animated
        # camera is the view's camera: Blender projects the board where the pinhole K puts it, and
        # with the lens added that is where the corners were detected in that frame.
        scene.frame_set(view_number(view.name) + 101)
        seen = detected[view.name]
        board = cal.board.object_points[seen.point_ids]
        blender = pixels_through_blender(scene, animated, board_to_world(board))
        pinhole = project(cal.K, np.zeros(len(FULL_ORDER)), view.rvec, view.tvec, board)
        assert np.abs(blender - pinhole).max() < 1e-3, view.name
        lens = project(cal.K, full_vector(cal.model, cal.distortion), view.rvec, view.tvec, board)
        assert np.sqrt(((lens - seen.image_points) ** 2).sum(1).mean()) < 0.6, view.name
    # Look Through on a frame's row goes to that frame too, so the clip shows what the camera was built from.
    looked = rows[-1].view_name
    assert bpy.ops.zhangcalib.look_through(view_name=looked) == {"FINISHED"}
    assert scene.frame_current == view_number(looked) + 101 and scene.camera.get("zhang_calib_view") == looked
    assert animated.data.background_images[0].alpha == 1.0  # the plate as shot, not faded


def test_a_clip_of_another_size_is_refused_before_building(addon, tmp_path):
    scene = bpy.context.scene
    _load_test_clip(scene)
    settings = scene.zhang_calib
    settings.cols, settings.rows, settings.square, settings.max_frames = 9, 6, 0.025, 8
    scene.frame_start, scene.frame_end = 101, 160
    assert bpy.ops.zhangcalib.use_active_clip() == {"FINISHED"}
    assert bpy.ops.zhangcalib.detect() == {"FINISHED"}
    assert bpy.ops.zhangcalib.calibrate() == {"FINISHED"}
    other = bpy.data.movieclips.load(str(_grey_clip(tmp_path)[0]))
    settings.clip = other
    with pytest.raises(RuntimeError, match=r"the clip 'grey.avi' is 64 x 48 px, but the calibration is 640 x 480 px"):
        bpy.ops.zhangcalib.build_scene()
    assert not [o for o in bpy.data.objects if o.type == "CAMERA"]


def test_no_clip_and_a_range_without_the_clip_are_refused(addon):
    scene = bpy.context.scene
    assert bpy.ops.zhangcalib.use_active_clip.poll() is False
    _load_test_clip(scene, frame_start=1000)
    settings = scene.zhang_calib
    assert bpy.ops.zhangcalib.use_active_clip() == {"FINISHED"}
    scene.frame_start, scene.frame_end = 1, 250
    with pytest.raises(RuntimeError, match=r"the clip 'board-6s.mp4' shows none of its frames in the scene's "
                                           r"frame range 1-250; set the range over the shot of the board"):
        bpy.ops.zhangcalib.detect()
    assert bpy.ops.zhangcalib.use_photos() == {"FINISHED"} and settings.source == "PHOTOS"


def test_blend_takes_a_clip(addon, tmp_path, capsys):
    out = tmp_path / "clip.blend"
    assert main(["blend", str(CLIP), *PATTERN, "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "frames chosen" in printed and "saved" in printed
    bpy.ops.wm.open_mainfile(filepath=str(out))
    scene = bpy.context.scene
    settings = scene.zhang_calib
    (clip,) = bpy.data.movieclips
    assert Path(bpy.path.abspath(clip.filepath)).resolve() == CLIP and settings.source == "CLIP" and settings.clip == clip
    assert (scene.frame_start, scene.frame_end) == (1, clip.frame_duration)
    animated = next(o for o in bpy.data.objects if o.name.endswith(" views"))
    keyed = sorted({int(k.co[0]) for fc in _fcurves(animated) for k in fc.keyframe_points})
    assert keyed == sorted(view_number(p.view_name) + 1 for p in settings.photos)


def _fcurves(obj):
    from zhang_calib.blender.scene.animated_camera import _fcurves as curves

    return curves(obj.animation_data.action)


def test_blend_reads_the_clip_frames_it_is_told(addon, tmp_path, capsys):
    out = tmp_path / "part.blend"
    assert main(["blend", str(CLIP), *PATTERN, "--start", "20", "--end", "79", "--every", "2", "--max-frames", "5",
                 "--out", str(out)]) == 0
    capsys.readouterr()
    bpy.ops.wm.open_mainfile(filepath=str(out))
    scene, settings = bpy.context.scene, bpy.context.scene.zhang_calib
    numbers = [view_number(p.view_name) for p in settings.photos]
    assert 3 <= len(numbers) <= 5 and all(20 <= n <= 79 and n % 2 == 0 for n in numbers), numbers
    # The scene's range is the frames read, so the panel's Detect reads them again; Max frames as given.
    assert (scene.frame_start, scene.frame_end, settings.max_frames) == (21, 80, 5)


def test_blend_refuses_clip_options_for_photos(addon, tmp_path, capsys):
    photos = Path(__file__).resolve().parents[1] / "data" / "opencv-left"
    code = main(["blend", str(photos / "left01.jpg"), str(photos / "left02.jpg"), *PATTERN, "--max-frames", "5",
                 "--out", str(tmp_path / "x.blend")])
    assert code == 2 and not (tmp_path / "x.blend").exists()
    assert capsys.readouterr().err.strip() == "error: --max-frames only works on one video or image sequence, not on photos"
