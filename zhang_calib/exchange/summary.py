"""A plain text summary of a calibration, for people (and for pasting into a ticket)."""
from __future__ import annotations

import math
import os

import numpy as np

from ..core.lens.distortion import model_names
from ..core.files import write_text
from ..core.tools.overscan import required_overscan
from ..core.types import Calibration
from . import repeatability


def _pm(cal: Calibration, name: str) -> str:
    std = cal.std.get(name)
    return f" +/- {std:.3g}" if std is not None and math.isfinite(std) else ""


def _corner_phrase(values, lit=None) -> str:
    """The four corners' figures; "black" for a corner outside the image circle, "folds" past a fold."""
    lit = [True] * len(values) if lit is None else lit
    return " / ".join("black" if not seen else "folds" if v is None else f"{v:.2g}" for v, seen in zip(values, lit))


def _lit_corners(cal: Calibration) -> list[bool]:
    from ..core.lens.image_circle import inside
    from ..core.trust.quality import frame_corners

    return inside((cal.quality or {}).get("image_circle"), frame_corners(cal.image_size)).tolist()


def quality_lines(cal: Calibration) -> list[str]:
    """Where the lens is known: the corners' uncertainty, the trusted share, the coverage, the model
    table (auto) and the advice. Empty without a quality object (an imported or older file)."""
    quality = cal.quality
    if not quality or "coverage" not in quality:
        return []
    from ..core.trust.advice import notes
    from ..core.trust.trust_lines import trust_lines

    cover = quality["coverage"]
    lit = _lit_corners(cal)
    lines = [
        "where the lens is known:",
        f"  frame corners   +/- {_corner_phrase(quality['corner_std_aligned_px'], lit)} px (top-left / top-right / "
        "bottom-left / bottom-right, the rotation re-aligned)",
        f"                  +/- {_corner_phrase(quality['corner_std_px'], lit)} px for a fixed camera ray",
        *(f"  {label:<15} {text}" for label, text in trust_lines(cal)),
        f"  coverage        corners in {100 * cover['covered_fraction']:.0f}% of a {cover['cells'][0]} x "
        f"{cover['cells'][1]} grid{' (the cells inside the image circle)' if quality.get('image_circle') else ''}; "
        f"{100 * cover['radius_fraction']:.0f}% of the way to the farthest "
        f"{'point of the image circle' if quality.get('image_circle') else 'frame corner'}",
        f"  board tilts     {cover['tilt_deg'][0]:.0f} / {cover['tilt_deg'][1]:.0f} / {cover['tilt_deg'][2]:.0f} deg "
        "(least / median / most)",
    ]
    table = quality.get("model_selection")
    if table:
        lines.append("model choice (auto): held-out RMS by cross-validation over views")
        width = max(8, *(len(row["model"]) for row in table))
        for row in table:
            if row["cv_rms_px"] is None:
                note = row.get("note", "")
                lines.append(f"  {row['model']:<{width}} {note if note.startswith('not tried') else 'failed: ' + note}")
                continue
            corner = "folds" if row.get("corner_std_px") is None else f"+/- {row['corner_std_px']:.2g} px"
            mark = "  <- chosen" if row["chosen"] else ("  (within noise)" if row.get("within_noise") else
                                                        "  (clearly worse: stopped early)" if row.get("stopped_early") else "")
            folds = "; folds inside the frame" if row.get("folds") and row.get("corner_std_px") is not None else ""
            lines.append(f"  {row['model']:<{width}} held out {row['cv_rms_px']:.4f} px, fit {row['rms_px']:.4f} px, "
                         f"worst corner {corner}{folds}{mark}")
    lines += grid_lines(cal)
    lines += repeatability.summary_lines(quality)
    advice = quality.get("advice") or []
    if advice:
        lines.append("what to shoot next:")
        lines += [f"  {i}. {text}" for i, text in enumerate(advice, 1)]
    said = notes(cal)
    if said:
        lines.append("notes:")
        lines += [f"  {text}" for text in said]
    return lines


def grid_lines(cal: Calibration) -> list[str]:
    """A lens grid's record (core/solve/grid.py): where the focal length came from, the shots, and what they
    did not determine. Empty for any other calibration."""
    grid = (cal.quality or {}).get("grid")
    if not grid:
        return []
    how = "measured" if grid["focal_measured"] else "given"
    std = f" +/- {grid['focal_std_px']:.3g}" if grid.get("focal_std_px") else ""
    tilts = ", ".join(f"{t:.1f}" for t in grid["tilt_deg"])
    pp = grid["principal_point_std_px"]
    lines = [
        "lens grid:",
        f"  focal length    {grid['focal_px']:.4f} px{std}, {how}: {grid['focal_source']}",
        f"  shots           {len(grid['straight_on_views'])} straight-on, {len(grid['tilted_views'])} tilted "
        f"(tilts {tilts} deg)",
        "  principal point " + ("held at the frame's centre" if pp is None else
                                f"+/- {pp[0]:.2g}, {pp[1]:.2g} px (free)"),
    ]
    if grid["held"]:
        lines.append(f"  not measured    {', '.join(grid['held'])} (given or held)")
    return lines


def summary_text(cal: Calibration, warnings: bool = True) -> str:
    """The summary as a string: image size, K, distortion (with 1-sigma where known), RMS, views,
    where the lens is known, and (unless `warnings` is False, for a caller that prints them apart)
    every warning."""
    from ..core.trust.advice import flagged_views

    w, h = cal.image_size
    chosen = " (chosen by --model auto)" if cal.options.get("model") == "auto" else ""
    lines = [
        "zhang_calib calibration summary",
        f"image size      {w} x {h} px",
        f"model           {cal.model}{chosen}",
        f"fx              {cal.fx:.4f} px{_pm(cal, 'fx')}",
        f"fy              {cal.fy:.4f} px{_pm(cal, 'fy')}",
        f"cx              {cal.cx:.4f} px{_pm(cal, 'cx')}",
        f"cy              {cal.cy:.4f} px{_pm(cal, 'cy')}",
        f"skew            {cal.skew:.6g} px{_pm(cal, 'skew')}",
    ]
    if cal.theta_deg is not None:
        lines.append(f"axis angle      {cal.theta_deg:.4f} deg")
    for name in model_names(cal.model):
        lines.append(f"{name:<15} {cal.distortion.get(name, 0.0):.8g}{_pm(cal, name)}")
    lines.append(
        f"horizontal FOV  {math.degrees(2 * math.atan2(w / 2, cal.fx)):.3f} deg (pinhole, no distortion)"
    )
    try:
        lines.append(f"overscan needed {required_overscan(cal):.4f} (to undistort the whole frame)")
    except Exception as error:  # a summary must never fail on a pathological model
        lines.append(f"overscan needed unknown ({error})")
    if math.isfinite(cal.rms_px):
        every = ""
        if cal.rms_px_all is not None and cal.rejected:
            every = f"; {cal.rms_px_all:.4f} px over every point, the {len(cal.rejected)} dropped included"
        lines.append(f"RMS reprojection {cal.rms_px:.4f} px over {len(cal.views)} views{every}")
    flagged = {v.name for v in flagged_views(cal)}
    for view in cal.views:
        mark = "  <- over twice the median" if view.name in flagged else ""
        lines.append(f"  {view.name:<24} {view.rms_px:.4f} px  ({np.count_nonzero(view.inlier)} points){mark}")
    lines += quality_lines(cal)
    if warnings:
        lines += [f"warning: {warning}" for warning in cal.warnings]
    return "\n".join(lines) + "\n"


def write_summary(cal: Calibration, path: str | os.PathLike) -> None:
    """Write `summary_text(cal)` to `path` atomically."""
    write_text(path, summary_text(cal))
