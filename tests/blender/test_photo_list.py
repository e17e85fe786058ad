"""The photo list and what hangs off it, in bpy 4.2 and 5.0: photos in natural order (take_2 before
take_10, as a file browser shows them); rows that keep the part of a long name that tells them apart,
the whole path in the tooltip; Use Active Clip never offering the clip Build Scene made of the photos,
and its confirmation saying what it replaces; Show Detection's fit timer after its window closed; the
board grid only over the pattern itself."""
from __future__ import annotations

import shutil

import bpy
import numpy as np
import pytest

from conftest import SAMPLES

LONG = "hillside_survey_camera_B_board_take_"


class RowRecorder:
    """A stand-in UILayout keeping the texts of labels and operator buttons, and the operators' properties."""

    def __init__(self):
        self.texts, self.buttons = [], []

    def __getattr__(self, name):
        def call(*args, **kwargs):
            if name == "label":
                self.texts.append(kwargs.get("text", ""))
            if name == "operator":
                button = type("Button", (), {})()
                self.buttons.append((args[0], kwargs.get("text"), button))
                return button
            return self
        return call


@pytest.fixture
def long_names(tmp_path):
    """The 12 sample photos as take_1.jpg ... take_12.jpg behind a long shared prefix."""
    for n, photo in enumerate(sorted(SAMPLES.glob("*.jpg")), 1):
        shutil.copy(photo, tmp_path / f"{LONG}{n}.jpg")
    return tmp_path


def _names(settings):
    return [p.filepath.rsplit("/", 1)[-1] for p in settings.photos]


def test_photos_come_in_natural_order_and_stay_in_it(addon, long_names):
    settings = bpy.context.scene.zhang_calib
    (long_names / "extra").mkdir()
    for n in (2, 10):
        (long_names / f"{LONG}{n}.jpg").rename(long_names / "extra" / f"{LONG}{n}.jpg")
    assert bpy.ops.zhangcalib.add_photos(directory=str(long_names), whole_folder=True) == {"FINISHED"}
    assert _names(settings) == [f"{LONG}{n}.jpg" for n in (1, 3, 4, 5, 6, 7, 8, 9, 11, 12)]
    settings.photos_index = 3
    # Added later, from the file browser's selection: each goes to its place, the active row stays.
    assert bpy.ops.zhangcalib.add_photos(directory=str(long_names / "extra"),
                                         files=[{"name": f"{LONG}10.jpg"}, {"name": f"{LONG}2.jpg"}]) == {"FINISHED"}
    assert _names(settings) == [f"{LONG}{n}.jpg" for n in range(1, 13)]
    assert _names(settings)[settings.photos_index] == f"{LONG}5.jpg"
    # Show Detection's Previous / Next follow the list: after take_9 comes take_10.
    settings.pattern, settings.cols, settings.rows, settings.square = "chessboard", 9, 6, 0.025
    assert bpy.ops.zhangcalib.detect() == {"FINISHED"}
    settings.photos_index = 8
    assert bpy.ops.zhangcalib.show_detection(step=1) == {"FINISHED"}
    assert _names(settings)[settings.photos_index] == f"{LONG}10.jpg"
    # Sorted by RMS and back by name: natural order again.
    assert bpy.ops.zhangcalib.calibrate() == {"FINISHED"} and bpy.ops.zhangcalib.sort_photos() == {"FINISHED"}
    assert _names(settings) != [f"{LONG}{n}.jpg" for n in range(1, 13)]
    assert bpy.ops.zhangcalib.sort_photos(by_name=True) == {"FINISHED"}
    assert _names(settings) == [f"{LONG}{n}.jpg" for n in range(1, 13)]


def test_a_long_name_keeps_its_distinct_end_and_the_tooltip_has_the_whole_path(addon, long_names):
    from zhang_calib.blender.panels import text
    from zhang_calib.blender.panels.photos import shared_prefix

    settings = bpy.context.scene.zhang_calib
    settings.pattern, settings.cols, settings.rows, settings.square = "chessboard", 9, 6, 0.025
    assert bpy.ops.zhangcalib.add_photos(directory=str(long_names), whole_folder=True) == {"FINISHED"}
    assert bpy.ops.zhangcalib.do_all() == {"FINISHED"}  # each row shows its RMS and the eye: least room
    names = [p.view_name for p in settings.photos]
    assert shared_prefix(names) == len(LONG) - 1  # take_1 and take_10 share "take", never "take_1"
    assert shared_prefix(["left1.jpg", "left10.jpg", "left11.jpg"]) == len("left")
    text.begin_redraw()
    shown = []
    ui_list = bpy.types.ZHANGCALIB_UL_photos
    for index, item in enumerate(settings.photos):
        layout = RowRecorder()
        ui_list.draw_item(ui_list, bpy.context, layout, settings, item, 0, settings, "photos_index", index)
        (_, row_text, button), = [b for b in layout.buttons if b[0] == "zhangcalib.photo_row"]
        assert button.index == index
        shown.append(row_text)
    assert len(set(shown)) == len(shown), shown
    for n, row_text in enumerate(shown, 1):
        assert row_text.endswith(f"_{n}.jpg") and text.ELLIPSIS in row_text, row_text
    assert not [t for t, need, room in text.FIT_LOG if need > room]
    # The tooltip of a row's name: the photo's whole path. A click on it makes the row active.
    from zhang_calib.blender.photo_ops import ZHANGCALIB_OT_photo_row

    tip = ZHANGCALIB_OT_photo_row.description(bpy.context, type("P", (), {"index": 4})())
    assert tip == str(long_names / f"{LONG}5.jpg")
    assert bpy.ops.zhangcalib.photo_row(index=4) == {"FINISHED"} and settings.photos_index == 4


def test_elide_keeps_the_end_and_as_much_of_the_start_as_fits(addon):
    from zhang_calib.blender.panels import text

    context = bpy.context
    name = f"{LONG}17.jpg"
    room = text.text_px(context, name) / 2
    cut = text.elide(context, name, room, len(LONG) - 1)
    assert cut.startswith("hillside") and cut.endswith(text.ELLIPSIS + "_17.jpg") and text.text_px(context, cut) <= room
    tiny = text.elide(context, name, text.text_px(context, text.ELLIPSIS + "7.jpg") + 1, len(LONG) - 1)
    assert tiny == text.ELLIPSIS + "7.jpg"  # the end first, always
    assert text.elide(context, "left01.jpg", 1000) == "left01.jpg"


def test_a_message_naming_a_long_photo_keeps_the_name_s_end_on_its_line(addon):
    """A wrapped message (a warning naming photos) cannot break a name: its middle is elided instead,
    so the line fits and ends in the part that tells the photos apart."""
    from zhang_calib.blender.panels import text

    context = bpy.context
    message = f"3 point(s) beyond 4 sigma were kept: {LONG}10.jpg (1), {LONG}17.jpg (2)"
    room = text.room_px(context)
    wrapped = text.lines(context, message)
    assert all(text.text_px(context, line) <= room for line in wrapped), wrapped
    names = [word for line in wrapped for word in line.split() if word.startswith("hills")]
    assert len(names) == 2 and names[0].endswith("_10.jpg") and names[1].endswith("_17.jpg"), names


def test_use_active_clip_never_offers_the_clip_made_of_the_photos(addon, tmp_path):
    from zhang_calib.blender.active_clip import active_clip
    from zhang_calib.blender.source_ops import replace_message

    settings = bpy.context.scene.zhang_calib
    settings.pattern, settings.cols, settings.rows, settings.square = "chessboard", 9, 6, 0.025
    assert bpy.ops.zhangcalib.add_photos(directory=str(SAMPLES), whole_folder=True) == {"FINISHED"}
    assert bpy.ops.zhangcalib.do_all() == {"FINISHED"}
    (ours,) = bpy.data.movieclips
    bpy.context.scene.active_clip = ours  # as the Movie Clip Editor sets it when the clip is opened there
    assert active_clip(bpy.context) is None and not bpy.ops.zhangcalib.use_active_clip.poll()
    footage = bpy.data.movieclips.load(str(SAMPLES / "left01.jpg"))
    assert active_clip(bpy.context) == footage  # the one clip that is not ours
    bpy.context.scene.active_clip = footage
    assert active_clip(bpy.context) == footage and bpy.ops.zhangcalib.use_active_clip.poll()
    message = replace_message(settings, footage)
    assert message == ("The 12 photos in the list (and what was detected in them) will be replaced by the frames "
                       "Detect chooses from 'left01.jpg'; the files stay on disk"), message


def test_show_detections_fit_timer_leaves_a_closed_window_alone(addon):
    from zhang_calib.blender.image_window import live_area

    assert live_area(0, 0) is None  # no window here: what a closed one looks like to the timer


def test_the_board_grid_covers_the_pattern_not_the_paper(addon, opencv_calibration, sample_photos, tmp_path):
    from zhang_calib.blender.scene.build import build_scene

    report = build_scene(bpy.context.scene, "grid", opencv_calibration, sample_photos, plate_dir=tmp_path)
    grid = np.array([tuple(v.co) for v in report.grid.data.vertices])
    board = np.array([tuple(v.co) for v in report.board.data.vertices])
    points = opencv_calibration.board.object_points  # 9 x 6 inner corners, 25 mm apart
    # The outer lines are the chessboard's outer square edges, one square beyond the inner corners...
    span = np.ptp(points, axis=0)
    assert np.allclose(np.ptp(grid[:, :2], axis=0), span + 2 * 0.025, atol=1e-6)
    # ... inside the paper of our own board plane, which has a square of white margin more each side.
    assert np.allclose(np.ptp(board[:, :2], axis=0), span + 4 * 0.025, atol=1e-6)
