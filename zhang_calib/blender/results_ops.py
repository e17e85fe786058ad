"""Small actions on the results: copy the summary to the clipboard, and give the scene the colour
management that lets plates through untouched."""
from __future__ import annotations

from bpy.types import Operator

from . import result_store
from .polls import has_result
from .reporting import reports_errors
from .scene.colour import make_plate_safe, plate_altering


def summary_for_clipboard(cal) -> str:
    """The command line's summary of `cal`: the lens, the per-photo RMS, where the lens is known, what
    to shoot next and the warnings, each once (exchange/summary.py)."""
    from ..exchange.summary import summary_text

    return summary_text(cal)


class ZHANGCALIB_OT_copy_summary(Operator):
    """Copy the calibration's summary (lens, uncertainties, per-photo RMS, quality, warnings) to the clipboard"""

    bl_idname = "zhangcalib.copy_summary"
    bl_label = "Copy Summary"

    @classmethod
    def poll(cls, context):
        return has_result(context)

    @reports_errors
    def execute(self, context):
        cal, _ = result_store.load_result(context.scene.zhang_calib.name)
        text = summary_for_clipboard(cal)
        context.window_manager.clipboard = text
        self.report({"INFO"}, f"copied the summary ({len(text.splitlines())} lines)")
        return {"FINISHED"}


class ZHANGCALIB_OT_use_standard_view(Operator):
    """Set this scene's colour management to the Standard view transform on an sRGB display, with no look, exposure, curves or dither: plates then come out as they went in"""

    bl_idname = "zhangcalib.use_standard_view"
    bl_label = "Standard View"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return context.scene is not None and bool(plate_altering(context.scene))

    def execute(self, context):
        reasons = plate_altering(context.scene)
        make_plate_safe(context.scene)
        self.report({"INFO"}, f"colour management: Standard (was {', '.join(reasons)})")
        return {"FINISHED"}


CLASSES = (ZHANGCALIB_OT_copy_summary, ZHANGCALIB_OT_use_standard_view)
