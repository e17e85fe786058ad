"""How sure the numbers are: where the standard deviations come from, and whether the even and the odd
photos, calibrated apart, agree as the stated uncertainty says they should (exchange/repeatability.py
words it, for the summary and the report too)."""
from __future__ import annotations

from bpy.types import Panel

from ...exchange.repeatability import FINE, WARNING, lines
from . import text
from .common import SidebarPanel, stored_result

#: The icon of each kind of line.
ICONS = {FINE: "CHECKMARK", WARNING: "ERROR"}


def draw_how_sure(layout, context, quality) -> None:
    """The lines, or why there are none."""
    found = lines(quality)
    if not found:
        text.wrap(layout, context, "No repeatability figures in this result (an older or an imported file): "
                  "calibrate again to see them", icon="INFO")
        return
    column = layout.column(align=True)
    for kind, sentence in found:
        text.wrap(column, context, sentence[:1].upper() + sentence[1:], icon=ICONS.get(kind, "INFO"))


class ZHANGCALIB_PT_how_sure(SidebarPanel, Panel):
    """Where the standard deviations come from, and the split-half check."""

    bl_label = "How Sure"
    bl_parent_id = "ZHANGCALIB_PT_results"

    @classmethod
    def poll(cls, context):
        return SidebarPanel.poll(context) and stored_result(context.scene.zhang_calib.name) is not None

    def draw(self, context):
        draw_how_sure(self.layout, context, getattr(stored_result(context.scene.zhang_calib.name), "quality", None))


CLASSES = (ZHANGCALIB_PT_how_sure,)
