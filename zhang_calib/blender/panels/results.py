"""The calibration's results, first in the tab once there are any: the lens with its uncertainties and
units, where it is known (coverage, corner uncertainty, the trusted share of the frame), the advice,
and the buttons to copy the summary and to see the quality maps."""
from __future__ import annotations

import math

from bpy.types import Panel

from ...core.tools.blender_camera import camera_from_intrinsics
from ...core.errors import CalibrationError
from ..properties import model_label
from ..wording import panel_words
from . import text
from .common import SidebarPanel, stored_result
from .trust import draw_trust

#: Frame corners in the order the quality figures list them.
CORNERS = ("top left", "top right", "bottom left", "bottom right")


def _finite(x) -> bool:
    return isinstance(x, (int, float)) and math.isfinite(x)


def value_row(layout, context, name: str, value: float, std, unit: str, digits: int) -> None:
    """`name  value unit  ± std unit`, in three columns that fit the default sidebar."""
    row = layout.row(align=True)
    split = row.split(factor=0.16, align=True)
    text.label(split, context, name, fraction=0.16)
    rest = split.split(factor=0.55, align=True)
    shown = f"{value:.{digits}f}" if abs(value) >= 1 or value == 0 else f"{value:.{digits}g}"
    text.label(rest, context, f"{shown} {unit}".rstrip(), fraction=0.84 * 0.55)
    text.label(rest, context, f"\u00b1 {std:.2g} {unit}".rstrip() if _finite(std) else "", fraction=0.84 * 0.45)


def quality_lines(quality: dict) -> list[tuple[str, str]]:
    """(icon, sentence) lines of a calibration's quality figures (core/trust/quality.py's `quality` dict),
    as the results box shows them; keys that are missing are left out."""
    out = []
    coverage = quality.get("coverage") or {}
    if _finite(coverage.get("covered_fraction")):
        cells = coverage.get("cells") or [10, 10]
        out.append(("MOD_MULTIRES", f"Coverage: {100 * coverage['covered_fraction']:.0f} % of the frame "
                                    f"({cells[0]} x {cells[1]} cells)"))
    if _finite(coverage.get("radius_fraction")):
        out.append(("BLANK1", f"The board reached {100 * coverage['radius_fraction']:.0f} % of the way to "
                              "the frame's corners"))
    tilt = coverage.get("tilt_deg")
    if isinstance(tilt, (list, tuple)) and len(tilt) == 3 and all(_finite(t) for t in tilt):
        out.append(("BLANK1", f"Board tilt {tilt[0]:.0f}\u00b0 to {tilt[2]:.0f}\u00b0, median {tilt[1]:.0f}\u00b0"))
    corners = quality.get("corner_std_aligned_px") or quality.get("corner_std_px")
    if isinstance(corners, (list, tuple)) and len(corners) == 4 and all(_finite(c) for c in corners):
        out.append(("ORIENTATION_VIEW", "Frame corners \u00b1 px: " + ", ".join(f"{c:.2g}" for c in corners)
                    + " (TL, TR, BL, BR)"))
    trusted = quality.get("trusted") or {}
    if _finite(trusted.get("fraction")):
        limit = f" (\u00b1 {trusted['threshold_px']:g} px)" if _finite(trusted.get("threshold_px")) else ""
        out.append(("CHECKMARK", f"Trusted: {100 * trusted['fraction']:.0f} % of the frame{limit}"))
    outliers = quality.get("outliers") or {}
    if outliers.get("dropped"):
        views = sorted((outliers.get("by_view") or {}).items(), key=lambda kv: -len(kv[1]))
        where = ", ".join(f"{name} {len(ids)}" for name, ids in views[:3])
        out.append(("INFO", f"{outliers['dropped']} outlier point(s) dropped" + (f": {where}" if where else "")))
    return out


def model_table(quality: dict) -> list[tuple[str, str, bool]]:
    """(model, "cv rms px", chosen) rows of the automatic model choice, or []."""
    rows = []
    for row in quality.get("model_selection") or []:
        if not isinstance(row, dict) or "model" not in row:
            continue
        cv = row.get("cv_rms_px")
        rows.append((model_label(str(row["model"])), f"{cv:.3f} px" if _finite(cv) else "-", bool(row.get("chosen"))))
    return rows


def draw_quality(layout, context, quality) -> None:
    """The quality figures and the advice, or why there are none."""
    if not quality:
        text.wrap(layout, context, "No coverage or uncertainty figures in this result (an older or an "
                  "imported file): calibrate again to see them", icon="INFO")
        return
    column = layout.column(align=True)
    for icon, line in quality_lines(quality):
        text.wrap(column, context, line, icon=icon)
    for sentence in quality.get("advice") or []:
        sentence = panel_words(str(sentence))
        text.wrap(column, context, sentence[:1].upper() + sentence[1:], icon="LIGHT")


def draw_model_table(layout, context, quality) -> None:
    rows = model_table(quality or {})
    if not rows:
        text.wrap(layout, context, "The model was given, not chosen (Distortion: Auto chooses it)", icon="INFO")
        return
    text.label(layout, context, "Held-out RMS of each model:", icon="PRESET")
    column = layout.column(align=True)
    for name, cv, chosen in rows:
        split = column.split(factor=0.6, align=True)
        text.label(split, context, name, icon="CHECKMARK" if chosen else "BLANK1", fraction=0.6)
        text.label(split, context, cv, fraction=0.4)


class _ResultPanel(SidebarPanel):
    @classmethod
    def poll(cls, context):
        return SidebarPanel.poll(context) and stored_result(context.scene.zhang_calib.name) is not None


class ZHANGCALIB_PT_results(_ResultPanel, Panel):
    bl_label = "Results"
    bl_parent_id = "ZHANGCALIB_PT_main"

    def draw(self, context):
        settings = context.scene.zhang_calib
        layout = self.layout
        cal = stored_result(settings.name)
        if cal is None:
            return
        box = layout.box()
        column = box.column(align=True)
        indent = text.BOX_INDENT_PX
        rms = f"RMS {cal.rms_px:.3f} px" if _finite(cal.rms_px) else "RMS unknown"
        text.label(column, context, f"{rms}, {len(cal.views)} photos", icon="CHECKMARK", indent_px=indent)
        rms_all = getattr(cal, "rms_px_all", None)
        if _finite(rms_all) and _finite(cal.rms_px) and abs(rms_all - cal.rms_px) > 5e-4:
            text.label(column, context, f"RMS over all points {rms_all:.3f} px", icon="BLANK1", indent_px=indent)
        chosen = " (auto)" if cal.options.get("model") == "auto" else ""
        text.label(column, context, f"Lens model: {model_label(cal.model)}{chosen}", icon="BLANK1", indent_px=indent)
        grid = box.column(align=True)
        for name, value in (("fx", cal.fx), ("fy", cal.fy), ("cx", cal.cx), ("cy", cal.cy)):
            value_row(grid, context, name, value, cal.std.get(name), "px", 3)
        if cal.theta_deg is not None:
            value_row(grid, context, "skew", cal.skew, cal.std.get("skew"), "px", 4)
        for name, value in cal.distortion.items():
            value_row(grid, context, name, value, cal.std.get(name), "", 4)
        try:
            K = [[cal.fx, 0, cal.cx], [0, cal.fy, cal.cy], [0, 0, 1]]
            cam = camera_from_intrinsics(K, cal.image_size, settings.sensor_width, settings.sensor_fit)
            text.wrap(box, context, f"Focal length {cam.lens:.2f} mm ({settings.sensor_width:g} mm sensor)",
                      icon="CAMERA_DATA", indent_px=indent)
        except CalibrationError as error:
            text.wrap(box, context, str(error), icon="ERROR", indent_px=indent)
        for warning in cal.warnings:
            text.wrap(layout, context, panel_words(warning), icon="ERROR")
        if cal.rejected and not (getattr(cal, "quality", None) or {}).get("outliers"):
            text.label(layout, context, f"{len(cal.rejected)} outlier point(s) dropped", icon="INFO")
        row = layout.row(align=True)
        row.operator("zhangcalib.copy_summary", icon="COPYDOWN")
        sub = row.row(align=True)
        sub.enabled = getattr(cal, "quality", None) is not None
        sub.operator("zhangcalib.show_quality", icon="IMAGE_DATA")


class ZHANGCALIB_PT_quality(_ResultPanel, Panel):
    """Where the lens is known: coverage, the frame corners' uncertainty, the trusted share, the advice."""

    bl_label = "Quality"
    bl_parent_id = "ZHANGCALIB_PT_results"

    def draw(self, context):
        cal = stored_result(context.scene.zhang_calib.name)
        draw_quality(self.layout, context, getattr(cal, "quality", None))
        draw_trust(self.layout, context, cal)


class ZHANGCALIB_PT_model_choice(_ResultPanel, Panel):
    """The automatic model choice's table."""

    bl_label = "Model Choice"
    bl_parent_id = "ZHANGCALIB_PT_results"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        draw_model_table(self.layout, context, getattr(stored_result(context.scene.zhang_calib.name), "quality", None))


CLASSES = (ZHANGCALIB_PT_results, ZHANGCALIB_PT_quality, ZHANGCALIB_PT_model_choice)
