"""A plain text summary of a calibration, for people (and for pasting into a ticket)."""
from __future__ import annotations

import math
import os
from pathlib import Path

from ..core.distortion import model_names
from ..core.overscan import required_overscan
from ..core.types import Calibration


def _pm(cal: Calibration, name: str) -> str:
    std = cal.std.get(name)
    return f" +/- {std:.3g}" if std is not None and math.isfinite(std) else ""


def summary_text(cal: Calibration) -> str:
    """The summary as a string: image size, K, distortion (with 1-sigma where known), RMS, views."""
    w, h = cal.image_size
    lines = [
        "zhang_calib calibration summary",
        f"image size      {w} x {h} px",
        f"model           {cal.model}",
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
        lines.append(f"RMS reprojection {cal.rms_px:.4f} px over {len(cal.views)} views")
    for view in cal.views:
        lines.append(f"  {view.name:<24} {view.rms_px:.4f} px  ({int(view.inlier.sum())} points)")
    if cal.rejected:
        lines.append(f"outliers rejected: {len(cal.rejected)}")
    for warning in cal.warnings:
        lines.append(f"warning: {warning}")
    return "\n".join(lines) + "\n"


def write_summary(cal: Calibration, path: str | os.PathLike) -> None:
    """Write `summary_text(cal)` to `path` atomically."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.partial")
    tmp.write_text(summary_text(cal), encoding="utf-8")
    os.replace(tmp, path)
