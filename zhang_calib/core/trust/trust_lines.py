"""Where the lens is trusted, in sentences: one list for the summary, the report page and the panel.

`trust_lines(cal)` gives (label, sentence) pairs, in this order, each only where it applies:

- "trusted": the share of the frame, where the trusted pixels end, and the rules (trusted_region.py);
- "not trusted": why the rest is not, each reason with its share of the frame;
- "model doubt": the largest aligned difference to the models the photos cannot tell apart, at the
  frame corners and where the board was (model_doubt.py), or why it was not measured;
- "lens fold": where the chosen model folds back inside the frame, and whether every model the
  photos support does;
- "image circle": the disc the lens lights (core/lens/image_circle.py);
- "field of view": the trusted region's, the image circle's and the frame's, each extrapolated one
  saying so (field_of_view.py).

Every number is finite by construction: an unknown figure is a word ("unknown", "folds"), never nan.
"""
from __future__ import annotations

import math

import numpy as np

from . import field_of_view, trusted_region
from ..lens import image_circle
from ..types import Calibration

#: A reason for distrust covering less of the frame than this is not named.
NOTABLE_SHARE = 0.005
#: How the reasons read, in trusted_region.REASONS order (outside the circle is said apart).
REASON_WORDS = {"fold": "past the lens model's fold", "no_data": "no corner seen nearby",
                "std": "std above {threshold} px", "model_doubt": "model doubt above {threshold} px"}


def _number(value, digits: str | None = None) -> str:
    """A figure in words: two significant digits (whole pixels from 10 up), or "unknown"."""
    if value is None or not math.isfinite(value):
        return "unknown"
    return format(value, digits or (".0f" if abs(value) >= 10 else ".2g"))


def _names(names: list[str]) -> str:
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]


def _degrees(value) -> str:
    return "unknown" if value is None or not math.isfinite(value) else f"{value:.1f}"


def _share(value: float) -> str:
    return f"{100 * value:.0f}%" if value >= 0.01 or value == 0 else "under 1%"


def fold_distance_px(cal: Calibration) -> float | None:
    """The distance from the principal point to the nearest grid point (inside the image circle)
    where the chosen lens has no ray: where it folds back; None where it does not fold in the frame."""
    quality = cal.quality or {}
    layout = quality.get("projection_std_px")
    if not layout:
        return None
    values = trusted_region.grid_values(layout)
    points = trusted_region.grid_points(layout)
    lit = image_circle.inside(quality.get("image_circle"), points)
    folded = ~np.isfinite(values) & lit
    if not folded.any():
        return None
    return float(np.hypot(points[folded][:, 0] - cal.cx, points[folded][:, 1] - cal.cy).min())


def _frame_corners(cal: Calibration) -> np.ndarray:
    w, h = cal.image_size
    return np.array([[0.0, 0.0], [w - 1.0, 0.0], [0.0, h - 1.0], [w - 1.0, h - 1.0]])


def _trusted(cal: Calibration, trusted: dict) -> str:
    threshold = f"{trusted['threshold_px']:g}"
    rules = [f"aligned std{' and model doubt' if trusted.get('model_doubt_measured') else ''} at most "
             f"{threshold} px"]
    if "reach_squares" in trusted:
        rules.append(f"within {trusted['reach_squares']:g} board squares of a corner seen")
    if (cal.quality or {}).get("image_circle"):
        rules.append("inside the image circle")
    if not trusted.get("fraction"):
        return f"nothing in the frame ({'; '.join(rules)})"
    return (f"{_share(trusted['fraction'])} of the frame, out to {_number(trusted.get('radius_px'), '.0f')} px from "
            f"the principal point ({'; '.join(rules)})")


def _not_trusted(trusted: dict) -> str | None:
    by = trusted.get("untrusted_by") or {}
    threshold = f"{trusted['threshold_px']:g}"
    parts = [f"{REASON_WORDS[name].format(threshold=threshold)} {_share(by[name])}"
             for name in REASON_WORDS if by.get(name, 0.0) >= NOTABLE_SHARE]
    if not parts:
        return None
    return "; ".join(parts) + " of the frame" + (" (a point may fail more than one)" if len(parts) > 1 else "")


def _doubt(cal: Calibration) -> str | None:
    quality = cal.quality
    measured = quality.get("model_doubt")
    if measured is None:
        if quality.get("model_selection"):
            return None
        return ("not measured: the model was given; --model auto compares the models the photos cannot tell "
                "apart and adds their differences to the trusted region")
    rivals = measured.get("models") or []
    if not rivals:
        return f"none: no other model's held-out error is within noise of {cal.model}'s"
    corners = quality.get("corner_model_doubt_px") or [None] * 4
    lit = image_circle.inside(quality.get("image_circle"), _frame_corners(cal))
    corners = [_number(c) if seen else "black" for c, seen in zip(corners, lit)]
    where = [v for v in (measured.get("worst_px") or {}).values() if v is not None and math.isfinite(v)]
    covered = f", at most {_number(max(where))} px where the board was" if where else ""
    return (f"+/- {' / '.join(corners)} px at the frame corners (top-left / top-right / "
            f"bottom-left / bottom-right){covered}: how far {cal.model} lies from {_names(rivals)} (held-out errors "
            "within noise of its) once a rotation aligns them")


def _fold(cal: Calibration) -> str | None:
    distance = fold_distance_px(cal)
    if distance is None:
        return None
    text = (f"the {cal.model} model folds back {distance:.0f} px from the principal point (its formula turns round "
            "there and maps two directions to one pixel): nothing past it is trusted, and no ST map holds it")
    rows = [r for r in (cal.quality.get("model_selection") or []) if r.get("within_noise")]
    if rows and all(r.get("folds") for r in rows):
        text += "; every model the photos support folds inside the frame, so shoot the board out to the frame's edges"
    return text


def _circle(circle: dict) -> str:
    (cx, cy), r = circle["centre_px"], circle["radius_px"]
    found = "found in the photos" if circle.get("from") == "photos" else "as given"
    return (f"centre ({cx:.0f}, {cy:.0f}) px, radius {r:.0f} px, {found}: outside it the frame is black, and "
            "nothing there is trusted, asked to be covered or mapped")


def field_of_view_sentences(cal: Calibration) -> list[str]:
    """The fields of view of the trusted region, then of the image circle or the whole frame, in words."""
    seen = field_of_view.fields_of_view(cal)
    out = []
    trusted = seen["trusted"]
    known = bool((cal.quality or {}).get("trusted"))
    if not known:
        out.append("the trusted region: unknown (this calibration has no quality figures)")
    elif trusted is None:
        out.append("the trusted region: none, so no field of view is vouched for by the photos")
    else:
        out.append(f"the trusted region sees {_degrees(trusted['horizontal'])} x {_degrees(trusted['vertical'])} "
                   f"degrees (horizontal x vertical through the principal point), out to "
                   f"{_degrees(trusted['max_from_axis'])} degrees from the axis")
    circle = seen["image_circle"]
    if circle is not None:
        text = (f"the image circle spans {_degrees(circle['across'])} degrees across, "
                f"{_degrees(circle['max_from_axis'])} from the axis at its rim")
        out.append(text + ("; extrapolated: past the trusted region only the model's formula gives it"
                           if circle["extrapolated"] else ""))
        return out
    frame = seen["frame"]
    if frame["folds"] or frame["horizontal"] is None or frame["vertical"] is None:
        out.append("the whole frame: unknown, the lens model folds back before the frame's edge")
    else:
        text = (f"the whole frame spans {_degrees(frame['horizontal'])} x {_degrees(frame['vertical'])} degrees, "
                f"{_degrees(frame['diagonal'])} across the diagonal")
        out.append(text + ("; extrapolated: past the trusted region only the model's formula gives it"
                           if frame["extrapolated"] and known else ""))
    return out


def trust_lines(cal: Calibration) -> list[tuple[str, str]]:
    """(label, sentence) pairs saying where the lens is trusted (module docstring); [] without a quality
    object or a trusted region (an imported or older file)."""
    quality = cal.quality
    if not quality or "trusted" not in quality or "projection_std_aligned_px" not in quality:
        return []
    trusted = quality["trusted"]
    lines = [("trusted", _trusted(cal, trusted))]
    for label, text in (("not trusted", _not_trusted(trusted)), ("model doubt", _doubt(cal)), ("lens fold", _fold(cal))):
        if text:
            lines.append((label, text))
    if quality.get("image_circle"):
        lines.append(("image circle", _circle(quality["image_circle"])))
    lines += [("field of view", text) for text in field_of_view_sentences(cal)]
    return lines
