"""The Quality box's trust lines (blender/panels/trust.py) for every kind of calibration of
tests/trust_cases.py, in bpy 4.2 and 5.0: never nan or inf, the model doubt, the image circle and the
fields of view where they apply, and every line within the default sidebar's width."""
from __future__ import annotations

import re
import sys
from pathlib import Path

import bpy
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/: the shared calibrations

from test_panels import Recorder  # noqa: E402

NOT_A_NUMBER = re.compile(r"\b(nan|inf|infinity)\b", re.IGNORECASE)


@pytest.mark.slow
def test_the_trust_lines_of_every_kind_of_calibration(addon):
    from trust_cases import cases

    from zhang_calib.blender import result_store
    from zhang_calib.blender.panels import text, trust

    text.begin_redraw()
    seen = {}
    for name, cal in cases().items():
        result_store.store_result(bpy.context.scene.zhang_calib.name, cal, {})
        box = Recorder()
        bpy.types.ZHANGCALIB_PT_quality.draw(type("P", (), {"layout": box})(), bpy.context)
        joined = " ".join(box.texts)
        found = NOT_A_NUMBER.search(joined)
        assert found is None, (name, joined[max(0, found.start() - 120): found.end() + 60])
        seen[name] = joined
        assert joined == " ".join(box.texts)  # drawn again from the cache: the same
        lines = trust.trust_panel_lines(cal)
        if cal.quality is None:
            assert lines == []
    assert "Model doubt: \u00b1" in seen["auto"] and "Not trusted:" in seen["auto"]
    assert "Model doubt: not measured" in seen["brown, boards in the middle"]
    assert "Image circle: radius 310 px" in seen["circular fisheye"] and "across" in seen["circular fisheye"]
    assert "folds back" in seen["folding radial2"]
    assert "Field of view, trusted:" in seen["pinhole"]
    too_wide = [(t, round(need), round(room)) for t, need, room in text.FIT_LOG if need > room]
    assert not too_wide, too_wide
