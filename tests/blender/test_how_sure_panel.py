"""The "How Sure" box: where the standard deviations come from and the split-half check, worded as the
summary words them, icons by kind, and every label within the default sidebar's width (measured in
Blender's UI font, as tests/blender/test_panels.py measures the others)."""
from __future__ import annotations

import bpy

from conftest import SAMPLES

#: The two quality blocks as a calibration writes them: views that disagree, halves that do not repeat.
QUALITY = {
    "view_agreement": {"views": 16, "note": "", "reported": "views", "widened": ["fx", "cx", "cy"],
                       "times": {"fx": 3.1, "fy": 1.2, "cx": 2.3, "cy": 7.6}, "limit_times": {},
                       "std_pixel_noise": {}, "std_views": {}},
    "repeatability": {"note": "", "warning": True, "ratio": 2.9, "parameters": [],
                      "projection": {"region_fraction": 0.41, "median_px": 1.1, "predicted_median_px": 0.38,
                                     "ratio": 2.9, "chance_ratio": 2.5},
                      "worst": {"name": "fx", "sigmas": 3.4}},
}


class Recorder:
    """A stand-in UILayout: every call returns it again; labels' texts and icons are kept."""

    def __init__(self):
        self.texts, self.icons = [], []

    def __getattr__(self, name):
        def call(*args, **kwargs):
            if name == "label":
                self.texts.append(kwargs.get("text", ""))
                self.icons.append(kwargs.get("icon", "NONE"))
            return self
        return call


def test_the_box_words_both_checks_and_fits_the_sidebar(addon):
    from zhang_calib.blender.panels import repeatability, text

    text.begin_redraw()
    box = Recorder()
    repeatability.draw_how_sure(box, bpy.context, QUALITY)
    joined = " ".join(box.texts)  # wrapped sentences read whole again
    assert "Standard deviations from how far the 16 photos disagree" in joined
    assert "cy 7.6 times, fx 3.1, cx 2.3" in joined
    assert "1.1 px apart over the 41% of the frame both covered, 2.9 times" in joined
    assert "the lens is less certain than stated" in joined
    assert {"INFO", "ERROR"} <= set(box.icons)
    too_wide = [(t, round(need), round(room)) for t, need, room in text.FIT_LOG if need > room]
    assert not too_wide, too_wide
    empty = Recorder()
    repeatability.draw_how_sure(empty, bpy.context, {})
    assert "No repeatability figures in this result" in " ".join(empty.texts)


def test_the_box_shows_a_real_calibrations_figures(addon):
    from zhang_calib.blender.panels import text

    settings = bpy.context.scene.zhang_calib
    settings.pattern, settings.cols, settings.rows, settings.square = "chessboard", 9, 6, 0.025
    assert bpy.types.ZHANGCALIB_PT_how_sure.poll(bpy.context) is False  # no result yet
    assert bpy.ops.zhangcalib.add_photos(directory=str(SAMPLES), whole_folder=True) == {"FINISHED"}
    assert bpy.ops.zhangcalib.detect() == {"FINISHED"} and bpy.ops.zhangcalib.calibrate() == {"FINISHED"}
    assert bpy.types.ZHANGCALIB_PT_how_sure.poll(bpy.context)
    text.begin_redraw()
    layout = Recorder()
    bpy.types.ZHANGCALIB_PT_how_sure.draw(type("P", (), {"layout": layout})(), bpy.context)
    joined = " ".join(layout.texts)
    # OpenCV's sample photos disagree more than their pixel noise says; their halves repeat as stated.
    assert "Standard deviations from how far the 12 photos disagree" in joined
    assert "as repeatable as stated" in joined and "CHECKMARK" in layout.icons
