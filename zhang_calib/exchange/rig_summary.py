"""A plain text summary of a rig, for people: each camera's lens, each camera's place in the rig with
its standard deviations (millimetres, degrees), and the epipolar error of each pair."""
from __future__ import annotations

import math
from collections import Counter

import numpy as np

from ..core.rig.record import Rig


def _pm(std: float | None, digits: str = ".3g") -> str:
    return f" +/- {std:{digits}}" if std is not None and math.isfinite(std) else ""


def camera_lines(rig: Rig) -> list[str]:
    """One line per camera: model, size, RMS and the intrinsics with their std."""
    width = max(6, *(len(c.name) for c in rig.cameras))
    lines = [f"  {'camera':<{width}}  model     size         RMS px  fx, fy, cx, cy (px)"]
    for camera in rig.cameras:
        cal = camera.calibration
        size = f"{cal.image_size[0]}x{cal.image_size[1]}"
        values = ", ".join(f"{getattr(cal, n):.2f}{_pm(cal.std.get(n), '.2g')}" for n in ("fx", "fy", "cx", "cy"))
        lines.append(f"  {camera.name:<{width}}  {cal.model:<8}  {size:<11}  {cal.rms_px:6.3f}  {values}")
    return lines


def pose_lines(rig: Rig) -> list[str]:
    """Each camera's pose relative to the reference: baseline, translation (mm), rotation (deg), with std."""
    lines = []
    for camera in rig.cameras[1:]:
        std = camera.pose_std if camera.pose_std is not None else np.full(6, np.nan)
        t_mm = 1000 * camera.tvec
        angle = float(np.degrees(np.linalg.norm(camera.rvec)))
        axis = camera.rvec / np.linalg.norm(camera.rvec) if angle > 0 else np.zeros(3)
        baseline_std = camera.baseline_std_m
        lines += [
            f"  {camera.name} from {rig.reference.name}: baseline {1000 * camera.baseline_m:.2f}"
            f"{_pm(None if baseline_std is None else 1000 * baseline_std, '.2g')} mm",
            f"    translation ({', '.join(f'{x:.2f}' for x in t_mm)}) mm, std ("
            f"{', '.join(f'{1000 * s:.2g}' for s in std[3:])}) mm",
            f"    rotation {angle:.3f} deg about ({', '.join(f'{a:.3f}' for a in axis)}), std ("
            f"{', '.join(f'{math.degrees(s):.2g}' for s in std[:3])}) deg (x, y, z)",
        ]
    return lines


def instants_phrase(rig: Rig) -> str:
    """'20 instants (paired by number): 18 seen by left and right, 2 by left only'."""
    counts = Counter(tuple(c for c in rig.names if c in instant.views) for instant in rig.instants)
    parts = []
    for seen, count in sorted(counts.items(), key=lambda item: (-len(item[0]), -item[1])):
        who = f"{seen[0]} only" if len(seen) == 1 else ", ".join(seen[:-1]) + " and " + seen[-1]
        parts.append(f"{count} seen by {who}")
    return f"{len(rig.instants)} instants (paired by {rig.pairing.get('rule', '?')}): " + ", ".join(parts)


def rig_summary_text(rig: Rig) -> str:
    """The rig's summary (module docstring), ending in a newline; the warnings are the caller's."""
    lines = [f"rig of {len(rig.cameras)} cameras, reference {rig.reference.name}; RMS {rig.rms_px:.3f} px over "
             "every camera", instants_phrase(rig)]
    lines += camera_lines(rig)
    lines.append("where each camera sits (T_cam_ref: the reference camera's frame to the camera's):")
    lines += pose_lines(rig)
    for row in rig.epipolar:
        a, b = row["cameras"]
        lines.append(f"  epipolar RMS {a}-{b}: {row['rms_px']:.3f} px over {row['points']} corners seen by both at "
                     f"{row['instants']} instant(s)")
    lines.append(f"joint refinement: {rig.iterations} iterations, {rig.termination}")
    return "\n".join(lines) + "\n"
