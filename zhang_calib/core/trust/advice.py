"""What to shoot next: a short ranked list of sentences from a calibration's quality object.

In order: the frame regions to cover (where the lens is not trusted, worst first), the views to
retake (worst residuals, a board mostly out of the photo), whether to tilt the board more, whether
the principal point is poorly determined, and whether the data support --fix-aspect. Also the
coefficients the photos do not determine, as warnings.
"""
from __future__ import annotations

import math

import numpy as np

from ..types import Calibration

#: A view whose RMS exceeds this many times the median view RMS is flagged, by the CLI, the summary
#: and the Blender panel alike (with at least 3 views).
VIEW_RMS_FACTOR = 2.0
#: A view that shows less than this share of the board's points is "partial".
PARTIAL_SHARE = 0.5
#: Below this steepest tilt the views leave the focal length weak (Zhang finds about 45 degrees best).
TILT_WANTED_DEG = 30.0
#: A principal point whose std exceeds this share of the frame's width is "poorly determined".
PRINCIPAL_POINT_SHARE = 0.01
#: A coefficient is "not determined" when its std exceeds this share of its value.
UNDETERMINED_SHARE = 0.5

#: More regions to cover than this are named in one sentence.
MAX_REGIONS = 3
#: The frame's regions as the advice names them: (name, rows, columns) of the 10 x 10 coverage cells.
REGIONS = (
    ("top-left corner", slice(0, 3), slice(0, 3)), ("top edge", slice(0, 2), slice(3, 7)),
    ("top-right corner", slice(0, 3), slice(7, 10)), ("left edge", slice(3, 7), slice(0, 2)),
    ("right edge", slice(3, 7), slice(8, 10)), ("bottom-left corner", slice(7, 10), slice(0, 3)),
    ("bottom edge", slice(8, 10), slice(3, 7)), ("bottom-right corner", slice(7, 10), slice(7, 10)),
    ("centre", slice(3, 7), slice(3, 7)),
)


def flagged_views(cal: Calibration) -> list:
    """The views whose RMS exceeds VIEW_RMS_FACTOR times the median (none with fewer than 3 views)."""
    if len(cal.views) < 3:
        return []
    median = float(np.median([v.rms_px for v in cal.views]))
    return [v for v in cal.views if v.rms_px > VIEW_RMS_FACTOR * median]


def _grid(layout: dict) -> np.ndarray:
    return np.array([[np.nan if v is None else v for v in row] for row in layout["values"]], dtype=float)


def _region_worst_std(quality: dict, size: tuple[int, int], rows: slice, cols: slice) -> float:
    """The largest aligned std in a region of the frame (inf where the lens folds before it)."""
    values = _grid(quality["projection_std_aligned_px"])
    ny, nx = values.shape
    part = values[rows.start * ny // 10: max(rows.stop * ny // 10, rows.start * ny // 10 + 1),
                  cols.start * nx // 10: max(cols.stop * nx // 10, cols.start * nx // 10 + 1)]
    return float(np.inf if np.isnan(part).any() else part.max())


def _known(worst: float) -> str:
    return "the lens folds back there" if not math.isfinite(worst) else f"the lens there is known to +/- {worst:.0f} px"


def _regions_to_cover(cal: Calibration) -> list[str]:
    """One sentence per frame region the board never reached where the lens is not trusted, worst first;
    more than MAX_REGIONS of them become one sentence."""
    quality = cal.quality
    covered = np.array(quality["coverage"]["covered"], dtype=bool)
    threshold = quality["trusted"]["threshold_px"]
    found = []
    for name, rows, cols in REGIONS:
        if covered[rows, cols].mean() >= 0.25:
            continue
        worst = _region_worst_std(quality, cal.image_size, rows, cols)
        if worst > threshold:
            found.append((worst, name))
    found.sort(key=lambda item: -item[0])
    if len(found) > MAX_REGIONS:
        names = ", ".join(name for _, name in found)
        return [f"cover more of the frame: the board never reached the {names}; at worst {_known(found[0][0])}"]
    return [f"cover the {name} of the frame: the board never reached it, and {_known(worst)}" for worst, name in found]


def _covariance(cal: Calibration):
    block = cal.quality.get("covariance") or {}
    names = block.get("names", [])
    matrix = np.array(block.get("matrix", np.zeros((0, 0))), dtype=float)
    return names, matrix


def advise(cal: Calibration) -> list[str]:
    """The ranked advice for `cal` (which must carry its quality object)."""
    if not cal.quality or "coverage" not in cal.quality:
        return []
    advice = _regions_to_cover(cal)
    median = float(np.median([v.rms_px for v in cal.views])) if cal.views else 0.0
    for view in sorted(flagged_views(cal), key=lambda v: -v.rms_px):
        advice.append(f"retake or drop {view.name}: its RMS is {view.rms_px:.2f} px, over {VIEW_RMS_FACTOR:g} times "
                      f"the median {median:.2f} px (motion blur, a mis-detected corner, a moving board)")
    n_board = len(cal.board.object_points)
    for view in cal.views:
        if n_board and len(view.point_ids) < PARTIAL_SHARE * n_board:
            advice.append(f"{view.name} shows {len(view.point_ids)} of the board's {n_board} points: a fuller view "
                          "constrains the lens better")
    tilt = cal.quality["coverage"]["tilt_deg"]
    focal_given = cal.options.get("focal_px") is not None  # a lens grid's focal length came from outside
    if tilt[2] < TILT_WANTED_DEG and not focal_given:
        fx = f" (fx +/- {cal.std['fx']:.2g} px now)" if "fx" in cal.std else ""
        advice.append(f"tilt the board more: the steepest view is tilted {tilt[2]:.0f} degrees, and views near 45 "
                      f"degrees fix the focal length best{fx}")
    width = cal.image_size[0]
    pp = [(n, cal.std[n]) for n in ("cx", "cy") if n in cal.std]
    if any(std > PRINCIPAL_POINT_SHARE * width for _, std in pp):
        spread = ", ".join(f"{n} +/- {s:.1f} px" for n, s in pp)
        advice.append(f"the principal point is poorly determined ({spread}): add views with the board turned about "
                      "the vertical and the horizontal axes, or use --fix-principal-point")
    names, matrix = _covariance(cal)
    if "fx" in names and "fy" in names and not cal.options.get("fix_aspect"):
        i, j = names.index("fx"), names.index("fy")
        sd = math.sqrt(max(matrix[i, i] + matrix[j, j] - 2 * matrix[i, j], 0.0))
        if abs(cal.fx - cal.fy) <= 2 * sd:
            advice.append(f"fx and fy agree within 2 sigma ({cal.fx:.2f} and {cal.fy:.2f} px, difference +/- "
                          f"{sd:.2f} px): --fix-aspect is supported by the data")
    return advice


def undetermined_coefficients(cal: Calibration) -> list[str]:
    """Warnings for the distortion coefficients whose std exceeds UNDETERMINED_SHARE of their value."""
    out = []
    for name, value in cal.distortion.items():
        std = cal.std.get(name)
        if std is not None and std > UNDETERMINED_SHARE * abs(value):
            out.append(f"{name} = {value:.3g} +/- {std:.2g} is not determined by these photos")
    return out
