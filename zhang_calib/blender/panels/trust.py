"""The trusted region in the Quality box: why the rest is not trusted, the model doubt, the lens's fold,
the image circle and the fields of view, short enough for the sidebar (the summary and the report
say the same at length: core/trust/trust_lines.py)."""
from __future__ import annotations

import math

from ...core.trust import field_of_view
from ...core.trust.advice import notes
from ...core.trust.trust_lines import NOTABLE_SHARE, fold_distance_px
from ..wording import panel_words
from . import text

#: How the reasons for distrust read in the panel (core/trust/trusted_region.py: REASONS).
REASONS = {"no_data": "no corner nearby", "model_doubt": "model doubt", "std": "std", "fold": "past the fold"}


def _px(value) -> str:
    if value is None or not math.isfinite(value):
        return "?"
    return f"{value:.0f}" if abs(value) >= 10 else f"{value:.2g}"


def _deg(value) -> str:
    return "?" if value is None or not math.isfinite(value) else f"{value:.1f}\u00b0"


def trust_panel_lines(cal) -> list[tuple[str, str]]:
    """(icon, sentence) lines for the Quality box; [] without a trusted region."""
    quality = getattr(cal, "quality", None) or {}
    trusted = quality.get("trusted")
    if not trusted or "projection_std_aligned_px" not in quality:
        return []
    out = []
    by = trusted.get("untrusted_by") or {}
    reasons = [f"{words} {100 * by[name]:.0f} %" for name, words in REASONS.items() if by.get(name, 0.0) >= NOTABLE_SHARE]
    if reasons:
        out.append(("BLANK1", "Not trusted: " + ", ".join(reasons)))
    doubt = quality.get("model_doubt")
    if doubt is not None:
        rivals = doubt.get("models") or []
        if rivals:
            corners = ", ".join(_px(c) for c in quality.get("corner_model_doubt_px") or [])
            out.append(("QUESTION", f"Model doubt: \u00b1 {corners} px at the corners ({', '.join(rivals)} fit "
                                    "as well)"))
        else:
            out.append(("QUESTION", "Model doubt: none (no other model fits as well)"))
    elif not quality.get("model_selection"):
        out.append(("QUESTION", "Model doubt: not measured (Distortion: Auto compares the models)"))
    fold = fold_distance_px(cal)
    if fold is not None:
        out.append(("ERROR", f"The lens model folds back {fold:.0f} px from the centre: nothing past it is trusted"))
    circle = quality.get("image_circle")
    if circle:
        (cx, cy), r = circle["centre_px"], circle["radius_px"]
        out.append(("MESH_CIRCLE", f"Image circle: radius {r:.0f} px at ({cx:.0f}, {cy:.0f}); black outside"))
    seen = field_of_view.fields_of_view(cal)
    if seen["trusted"]:
        out.append(("CAMERA_DATA", f"Field of view, trusted: {_deg(seen['trusted']['horizontal'])} x "
                                   f"{_deg(seen['trusted']['vertical'])}"))
    if seen["image_circle"]:
        extrapolated = ", extrapolated" if seen["image_circle"]["extrapolated"] else ""
        out.append(("BLANK1", f"Image circle: {_deg(seen['image_circle']['across'])} across{extrapolated}"))
    elif seen["frame"]["folds"] or seen["frame"]["horizontal"] is None:
        out.append(("BLANK1", "Whole frame: unknown (the model folds before its edge)"))
    else:
        extrapolated = ", extrapolated" if seen["frame"]["extrapolated"] else ""
        out.append(("BLANK1", f"Whole frame: {_deg(seen['frame']['horizontal'])} x {_deg(seen['frame']['vertical'])}"
                              f"{extrapolated}"))
    out += [("INFO", panel_words(sentence)) for sentence in notes(cal)]  # the panel's controls, not flags
    return out


#: The lines of the result drawn last: a redraw comes often, the fields of view take a while.
_drawn: dict = {"result": None, "lines": []}


def draw_trust(layout, context, cal) -> None:
    """The trust lines under the quality figures (nothing for a result without them)."""
    if _drawn["result"] is not cal:  # the stored result is parsed again only when its text changes
        _drawn["result"], _drawn["lines"] = cal, trust_panel_lines(cal) if cal is not None else []
    lines = _drawn["lines"]
    if not lines:
        return
    column = layout.column(align=True)
    for icon, line in lines:
        text.wrap(column, context, line, icon=icon)
