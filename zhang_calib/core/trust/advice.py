"""What to shoot next: a short ranked list of sentences from a calibration's quality object.

In order: the frame regions to cover (where the lens is not trusted, worst first; never a region
outside the image circle, which shows no picture), the views to retake (worst residuals, a board
mostly out of the photo), whether to tilt the board more, and whether the principal point is poorly
determined. Only advice: what the data say without asking for photos (fx and fy agree, so
--fix-aspect is supported) is a note (`notes`). Also the coefficients the photos do not determine,
as warnings.
"""
from __future__ import annotations

import math

import numpy as np

from . import trusted_region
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


def _px(value: float) -> str:
    return f"{value:.0f}" if value >= 10 else f"{value:.2g}"


def _region_points(values: np.ndarray, rows: slice, cols: slice) -> tuple[slice, slice]:
    """The std grid's rows and columns of a region given in 10 x 10 coverage cells."""
    ny, nx = values.shape
    return (slice(rows.start * ny // 10, max(rows.stop * ny // 10, rows.start * ny // 10 + 1)),
            slice(cols.start * nx // 10, max(cols.stop * nx // 10, cols.start * nx // 10 + 1)))


def _why_untrusted(cal: Calibration, rows: slice, cols: slice) -> tuple[float, str] | None:
    """(how bad, what is wrong there) for a region of the frame with untrusted grid points inside the
    image circle, or None where every such point is trusted (or there is none)."""
    quality = cal.quality
    layout = quality["projection_std_aligned_px"]
    aligned = trusted_region.grid_values(layout)
    gy, gx = _region_points(aligned, rows, cols)
    mask = trusted_region.grid_mask(cal)
    lit = ~np.zeros(aligned.shape, bool)
    circle = quality.get("image_circle")
    if circle:
        from ..lens.image_circle import inside

        lit = inside(circle, trusted_region.grid_points(layout))
    untrusted = (~mask & lit)[gy, gx]
    if not untrusted.any():
        return None
    std = aligned[gy, gx][untrusted]
    if np.isnan(std).any():
        return math.inf, "the lens model folds back there"
    threshold = quality["trusted"]["threshold_px"]
    parts, worst = [], float(std.max())
    if worst > threshold:
        parts.append(f"the lens there is known to +/- {_px(worst)} px")
    if "model_doubt_px" in quality:
        doubt = trusted_region.grid_values(quality["model_doubt_px"])[gy, gx][untrusted]
        if np.isfinite(doubt).any() and np.nanmax(doubt) > threshold:
            worst = max(worst, float(np.nanmax(doubt)))
            parts.append(f"the models the photos cannot tell apart differ there by up to {_px(np.nanmax(doubt))} px")
    if not parts:
        parts.append("the lens there is only the model's extrapolation from the board's corners")
    return worst, " and ".join(parts)


def _regions_to_cover(cal: Calibration) -> list[str]:
    """One sentence per frame region the board never reached where the lens is not trusted, worst first;
    more than MAX_REGIONS of them become one sentence. Regions outside the image circle are not named."""
    quality = cal.quality
    covered = np.array(quality["coverage"]["covered"], dtype=bool)
    inside = np.array(quality["coverage"].get("inside", np.ones(covered.shape, int)), dtype=bool)
    found = []
    for name, rows, cols in REGIONS:
        lit = inside[rows, cols]
        if not lit.any() or covered[rows, cols][lit].mean() >= 0.25:
            continue
        why = _why_untrusted(cal, rows, cols)
        if why is not None:
            found.append((why[0], name, why[1]))
    found.sort(key=lambda item: -item[0])
    if len(found) > MAX_REGIONS:
        names = ", ".join(name for _, name, _ in found)
        return [f"cover more of the frame: the board never reached the {names}; at worst {found[0][2]}"]
    return [f"cover the {name} of the frame: the board never reached it, and {why}" for _, name, why in found]


def _covariance(cal: Calibration):
    block = cal.quality.get("covariance") or {}
    names = block.get("names", [])
    matrix = np.array(block.get("matrix", np.zeros((0, 0))), dtype=float)
    return names, matrix


def _models_apart(cal: Calibration) -> list[str]:
    """More photos where the models the photos cannot tell apart differ by more than the threshold even
    where the board was: only more (or sharper) views can tell them apart there."""
    doubt = cal.quality.get("model_doubt") or {}
    worst = {m: v for m, v in (doubt.get("worst_px") or {}).items() if v is not None and math.isfinite(v)}
    threshold = cal.quality["trusted"]["threshold_px"]
    if not worst or max(worst.values()) <= threshold:
        return []
    model = max(worst, key=worst.get)
    return [f"add photos: {cal.model} and {model} differ by up to {_px(worst[model])} px even where the board was, "
            "and the held-out errors cannot tell them apart; more views, sharp, with the board tilted and near the "
            "frame's edges, let them"]


def advise(cal: Calibration) -> list[str]:
    """The ranked advice for `cal` (which must carry its quality object)."""
    if not cal.quality or "coverage" not in cal.quality:
        return []
    advice = _regions_to_cover(cal) + _models_apart(cal)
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
    return advice


def notes(cal: Calibration) -> list[str]:
    """What the data say that needs no photos: for now, whether fx = fy is supported (--fix-aspect).
    A difference is given as a difference, with its one-sigma beside it."""
    if not cal.quality or "covariance" not in cal.quality:
        return []
    out = []
    names, matrix = _covariance(cal)
    if "fx" in names and "fy" in names and not cal.options.get("fix_aspect"):
        i, j = names.index("fx"), names.index("fy")
        sd = math.sqrt(max(matrix[i, i] + matrix[j, j] - 2 * matrix[i, j], 0.0))
        difference = cal.fx - cal.fy
        if math.isfinite(difference) and math.isfinite(sd) and abs(difference) <= 2 * sd:
            out.append(f"fx - fy = {difference:+.2f} px +/- {sd:.2f} px (1 sigma), within 2 sigma of 0: the data "
                       "support --fix-aspect")
    return out


def undetermined_coefficients(cal: Calibration) -> list[str]:
    """Warnings for the distortion coefficients whose std exceeds UNDETERMINED_SHARE of their value."""
    out = []
    for name, value in cal.distortion.items():
        std = cal.std.get(name)
        if std is not None and std > UNDETERMINED_SHARE * abs(value):
            out.append(f"{name} = {value:.3g} +/- {std:.2g} is not determined by these photos")
    return out
