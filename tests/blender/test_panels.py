"""The panels as an artist meets them: the results first with units and the model's name, the quality
box, a hint for the next step after each step, and nothing cut off at the default sidebar width.

Drawn with a stand-in layout that records every call (a real UILayout exists only inside a window's
redraw); the labels' widths are measured in Blender's own UI font (panels/text.py) against the room
the default 291 px sidebar gives them. The real-Blender UI test checks the same at its real scale.
"""
from __future__ import annotations

import re

import bpy
import pytest

from conftest import SAMPLES

#: A quality dict as core/trust/quality.py writes it (the result file's `quality` object).
QUALITY = {
    "projection_std_px": {"step_px": 32, "origin": [0, 0], "values": [[1.0, 1.2], [1.1, 1.3]]},
    "projection_std_aligned_px": {"step_px": 32, "origin": [0, 0], "values": [[0.2, 0.3], [0.25, 0.4]]},
    "corner_std_px": [1.9, 2.1, 1.8, 2.4],
    "corner_std_aligned_px": [0.91, 1.2, 0.8, 1.52],
    "coverage": {"cells": [10, 10], "covered_fraction": 0.43, "radius_fraction": 0.78, "radius_px": 310.0,
                 "tilt_deg": [9.2, 27.5, 41.0]},
    "trusted": {"threshold_px": 1.0, "fraction": 0.97, "radius_px": 310.0},
    "model_selection": [{"model": "radial2", "cv_rms_px": 0.21, "rms_px": 0.2, "chosen": False},
                        {"model": "brown", "cv_rms_px": 0.199, "rms_px": 0.194, "chosen": True}],
    "outliers": {"dropped": 2, "by_view": {"left05.jpg": [12, 40]}},
    "advice": ["Cover the frame's corners: the board never reached the top left; shoot it there",
               "Tilt the board more (up to 45 degrees): the views are close to fronto-parallel"],
}


class Recorder:
    """A stand-in UILayout: every call returns it again; labels' texts are kept."""

    def __init__(self):
        self.texts, self.operators = [], []

    def __getattr__(self, name):
        def call(*args, **kwargs):
            if name == "label":
                self.texts.append(kwargs.get("text", ""))
            if name == "operator":
                self.operators.append(args[0])
            return self
        return call


def draw(panel_name: str) -> Recorder:
    layout = Recorder()
    getattr(bpy.types, panel_name).draw(type("P", (), {"layout": layout})(), bpy.context)
    return layout


def _setup():
    settings = bpy.context.scene.zhang_calib
    settings.pattern, settings.cols, settings.rows, settings.square = "chessboard", 9, 6, 0.025
    return settings


def test_the_hint_says_what_to_do_after_each_step(addon):
    from zhang_calib.blender.panels.common import next_step

    _setup()
    hints = [next_step(bpy.context)]
    assert bpy.ops.zhangcalib.add_photos(directory=str(SAMPLES), whole_folder=True) == {"FINISHED"}
    hints.append(next_step(bpy.context))
    for step in (bpy.ops.zhangcalib.detect, bpy.ops.zhangcalib.calibrate, bpy.ops.zhangcalib.build_scene):
        assert step() == {"FINISHED"}
        hints.append(next_step(bpy.context))
    assert [h.split(":")[0] for h in hints] == ["Next"] * 5
    assert "add photos" in hints[0] and "Detect" in hints[1] and "Calibrate" in hints[2]
    assert "Build Scene" in hints[3] and "look through" in hints[4]
    assert len(set(hints)) == 5


def test_the_results_show_units_the_models_name_and_the_quality_box_and_everything_fits(addon):
    from zhang_calib.blender.panels import results, text

    _setup()
    assert bpy.ops.zhangcalib.add_photos(directory=str(SAMPLES), whole_folder=True) == {"FINISHED"}
    assert bpy.ops.zhangcalib.do_all() == {"FINISHED"}
    text.begin_redraw()
    panels = ["ZHANGCALIB_PT_main", "ZHANGCALIB_PT_results", "ZHANGCALIB_PT_quality", "ZHANGCALIB_PT_model_choice",
              "ZHANGCALIB_PT_photos", "ZHANGCALIB_PT_pattern",
              "ZHANGCALIB_PT_model", "ZHANGCALIB_PT_clip_lens", "ZHANGCALIB_PT_deliver", "ZHANGCALIB_PT_fidelity"]
    drawn = {name: draw(name) for name in panels}
    shown = drawn["ZHANGCALIB_PT_results"].texts
    assert "Lens model: Radial k1 k2 (auto)" in shown  # the name, not the id; the default chose it
    assert sum(t.endswith(" px") and t[0].isdigit() for t in shown) >= 4  # fx fy cx cy, each in px
    # The focal length in mm is fx over the image width times the 36 mm sensor (the sample photos: 640 px).
    focal = re.search(r"Focal length (\d+\.\d\d) mm \(36 mm sensor\)", " ".join(shown))
    fx = float(re.search(r"fx (\d+\.\d+) px", " ".join(shown)).group(1))
    assert focal and float(focal.group(1)) == pytest.approx(fx * 36 / 640, abs=0.006), focal
    assert {"zhangcalib.copy_summary", "zhangcalib.show_quality"} <= set(drawn["ZHANGCALIB_PT_results"].operators)
    # The real quality figures of the calibration, and its model choice (auto chose radial2).
    assert any(t.startswith("Coverage: ") for t in drawn["ZHANGCALIB_PT_quality"].texts)
    assert "Radial k1 k2" in drawn["ZHANGCALIB_PT_model_choice"].texts
    # What Build Scene said stays in the main panel: the render size it set, the clip's lens model.
    main_texts = " ".join(drawn["ZHANGCALIB_PT_main"].texts)
    assert "The scene now renders at 640 x 480 px" in main_texts and "Movie clip lens: POLYNOMIAL" in main_texts
    # The clip lens models with their fidelity, and every export target's, as stored with the result.
    from zhang_calib.blender import result_store

    rows = {r["target"]: r for r in result_store.load_fidelity(bpy.context.scene.zhang_calib.name)}
    clip_rows = [rows[t] for t in ("blender-polynomial", "blender-division", "blender-nuke", "blender-brown")]
    lens = drawn["ZHANGCALIB_PT_clip_lens"].texts
    for badge in ("exact", "lossy"):
        assert lens.count(badge) == sum(r["badge"] == badge for r in clip_rows) > 0, (badge, lens)
    assert "The built clip uses Polynomial" in lens  # radial2 is exactly POLYNOMIAL, the first allowed
    fidelity = drawn["ZHANGCALIB_PT_fidelity"].texts
    assert fidelity.count("exact") == sum(r["badge"] == "exact" for r in rows.values())
    from zhang_calib.exchange.fidelity import TARGETS

    assert set(rows) == set(TARGETS)  # every export target, one row each
    # A quality box drawn from a hand-made quality dict (the result file's `quality` object).
    box = Recorder()
    results.draw_quality(box, bpy.context, QUALITY)
    results.draw_model_table(box, bpy.context, QUALITY)
    joined = " ".join(box.texts)  # wrapped sentences read whole again
    for expected in ("Coverage: 43 % of the frame (10 x 10 cells)", "Trusted: 97 % of the frame (\u00b1 1 px)",
                     "Board tilt 9\u00b0 to 41\u00b0, median 28\u00b0", "0.91, 1.2, 0.8, 1.5", "2 outlier point(s)",
                     "Cover the frame's corners", "Radial k1 k2", "0.199 px"):
        assert expected in joined, (expected, joined)
    # Nothing is cut off at the default sidebar width: every label fits the room its column gives it.
    too_wide = [(t, round(need), round(room)) for t, need, room in text.FIT_LOG if need > room]
    assert not too_wide, too_wide
    assert len(text.FIT_LOG) > 60


def test_copy_summary_copies_the_summary_and_the_quality_lines_once(addon):
    from zhang_calib.blender import result_store
    from zhang_calib.blender.results_ops import summary_for_clipboard

    _setup()
    assert bpy.ops.zhangcalib.add_photos(directory=str(SAMPLES), whole_folder=True) == {"FINISHED"}
    assert bpy.ops.zhangcalib.detect() == {"FINISHED"} and bpy.ops.zhangcalib.calibrate() == {"FINISHED"}
    # The operator runs (the bpy module keeps no clipboard without a display; the real-Blender UI test
    # clicks the button); what it copies:
    assert bpy.ops.zhangcalib.copy_summary() == {"FINISHED"}
    cal, _ = result_store.load_result(bpy.context.scene.zhang_calib.name)
    for quality in (cal.quality, QUALITY):  # the calibration's own, and a hand-made one with every key
        cal.quality = quality
        copied = summary_for_clipboard(cal)
        assert copied.startswith("zhang_calib calibration summary") and "left13.jpg" in copied
        lines = [line.strip() for line in copied.splitlines() if line.strip()]
        assert len(lines) == len(set(lines)), [line for line in lines if lines.count(line) > 1]
        # The quality block's own lines once each (the trust lines may name the frame corners too).
        assert sum(line.startswith("coverage") for line in lines) == 1
        assert sum(line.startswith("frame corners") for line in lines) == 1
        for advice in quality["advice"]:
            assert copied.count(advice) == 1, advice


def test_quality_maps_are_the_reports_figures_as_images(addon):
    import numpy as np

    from clip_probe import image_rgb
    from zhang_calib.blender import result_store
    from zhang_calib.exchange.figures import coverage_figure, uncertainty_figure

    _setup()
    assert bpy.ops.zhangcalib.add_photos(directory=str(SAMPLES), whole_folder=True) == {"FINISHED"}
    assert bpy.ops.zhangcalib.detect() == {"FINISHED"} and bpy.ops.zhangcalib.calibrate() == {"FINISHED"}
    assert bpy.ops.zhangcalib.show_quality() == {"FINISHED"}  # no window here: it names the images
    cal, _ = result_store.load_result(bpy.context.scene.zhang_calib.name)
    for key, figure in (("coverage", coverage_figure), ("uncertainty", uncertainty_figure)):
        image = bpy.data.images[f"Calibration {key}"]
        assert image["zhang_calib_check"] == "quality"  # the Image Editor's header then switches between them
        expected = figure(cal)[..., ::-1] / 255.0
        assert np.abs(image_rgb(image) - expected).max() < 1e-6, key
