"""How well each lens model holds the calibration: Blender's four clip models (which Build Scene may
use, and which it did), and every export target's conversion, from the fidelity stored with the result
(result_store.fidelity_rows)."""
from __future__ import annotations

from bpy.types import Panel

from ...core.tools.blender_clip import CLIP_LENS_MODELS
from ...exchange.fidelity import EXACT, LOSSLESS
from .. import result_store
from ..scene import ownership
from ..scene.clip_lens import CLIP_MODELS
from . import text
from .common import SidebarPanel, build_is_stale, stored_result

#: Short names of the export targets for the 291 px sidebar (the fidelity rows' labels are longer).
SHORT_LABELS = {
    "blender-polynomial": "Clip Polynomial", "blender-division": "Clip Division", "blender-nuke": "Clip Nuke",
    "blender-brown": "Clip Brown", "opencv": "OpenCV", "colmap": "COLMAP", "3de-radial4": "3DE Radial 4",
    "3de-classic": "3DE Classic", "3de-fisheye8": "3DE Fisheye 8",
}
BADGES = {EXACT: "exact", LOSSLESS: "\u2264 0.01", "lossy": "lossy"}


def px(value) -> str:
    """A worst error for a narrow column: "fails", "<0.01", "0.49" or "53"."""
    if value is None:
        return "fails"
    if value < 0.01:
        return "<0.01"
    return f"{value:.2f}" if value < 10 else f"{value:.0f}"


def row_figures(row: dict) -> tuple[str, str, str]:
    """(worst over the trusted region, worst over the frame, badge) of a stored fidelity row."""
    trusted = "n/a" if row.get("trusted") is None else px(row["trusted"][1])
    return trusted, px(row["frame"][1]), BADGES.get(row["badge"], row["badge"])


def figures_header(layout, context, first: str) -> None:
    text.wrap(layout, context, "Worst error, px: where the board was / over the whole frame", icon="INFO")
    split = layout.split(factor=0.42, align=True)
    text.label(split, context, first, fraction=0.42)
    rest = split.split(factor=0.33, align=True)
    text.label(rest, context, "Board", fraction=0.58 * 0.33)
    rest = rest.split(factor=0.5, align=True)
    text.label(rest, context, "Frame", fraction=0.58 * 0.67 * 0.5)
    text.label(rest, context, "", fraction=0.58 * 0.67 * 0.5)


def figures_row(layout, context, first_widget, row: dict) -> None:
    """[first widget] board frame badge, the first drawn by `first_widget(sub_layout)`."""
    split = layout.split(factor=0.42, align=True)
    first_widget(split)
    rest = split.split(factor=0.33, align=True)
    trusted, frame, badge = row_figures(row)
    text.label(rest, context, trusted, fraction=0.58 * 0.33)
    rest = rest.split(factor=0.5, align=True)
    text.label(rest, context, frame, fraction=0.58 * 0.67 * 0.5)
    text.label(rest, context, badge, fraction=0.58 * 0.67 * 0.5)


def clip_model_in_use(name: str) -> str | None:
    """The lens model the built movie clip's tracking camera has, as Blender holds it."""
    import bpy

    clip = ownership.find(bpy.data.movieclips, name, "clip")
    return None if clip is None else clip.tracking.camera.distortion_model


class ZHANGCALIB_PT_clip_lens(SidebarPanel, Panel):
    """Blender's four clip lens models: which Build Scene may use, what each loses, which it used."""

    bl_label = "Clip Lens Models"
    bl_parent_id = "ZHANGCALIB_PT_main"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        settings = context.scene.zhang_calib
        layout = self.layout
        text.wrap(layout, context, "Build Scene gives the movie clip the allowed model closest to the lens",
                  icon="TRACKING")
        if stored_result(settings.name) is None:
            layout.prop(settings, "clip_models")
            return
        rows = {r["target"]: r for r in result_store.load_fidelity(settings.name) if "target" in r}
        figures_header(layout, context, "Allowed")
        for model in CLIP_MODELS:
            row = rows.get(CLIP_LENS_MODELS[model])
            if row is None:
                layout.prop_enum(settings, "clip_models", model)
                continue
            figures_row(layout, context, lambda sub, m=model: sub.prop_enum(settings, "clip_models", m), row)
        used = clip_model_in_use(settings.name)
        if used and build_is_stale(settings.name):  # the table is this calibration's, the clip an earlier one's
            text.wrap(layout, context, "The built clip has an earlier calibration's lens: Rebuild", icon="ERROR")
        elif used:
            text.label(layout, context, f"The built clip uses {used.capitalize()}", icon="CHECKMARK")


class ZHANGCALIB_PT_fidelity(SidebarPanel, Panel):
    """Every export target's lens conversion and what it costs."""

    bl_label = "Lens Fidelity"
    bl_parent_id = "ZHANGCALIB_PT_deliver"
    bl_options = {"DEFAULT_CLOSED"}

    @classmethod
    def poll(cls, context):
        return SidebarPanel.poll(context) and stored_result(context.scene.zhang_calib.name) is not None

    def draw(self, context):
        layout = self.layout
        rows = result_store.load_fidelity(context.scene.zhang_calib.name)
        if not rows:
            text.wrap(layout, context, "No fidelity figures: this lens cannot be converted", icon="ERROR")
            return
        figures_header(layout, context, "Target")
        for row in rows:
            name = SHORT_LABELS.get(row.get("target"), row["label"])
            figures_row(layout, context, lambda sub, n=name: text.label(sub, context, n, fraction=0.42), row)
        text.wrap(layout, context, "A lossy target changes the picture: use the ST maps for exact distortion",
                  icon="INFO")


CLASSES = (ZHANGCALIB_PT_clip_lens,)
FIDELITY_CLASSES = (ZHANGCALIB_PT_fidelity,)
