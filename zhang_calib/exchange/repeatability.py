"""How sure the numbers are, in words: where the standard deviations come from (pixel noise, or the
photos' disagreement: core/trust/view_jackknife.py) and the split-half check (core/trust/
repeatability.py), for the text summary, the report page and the Blender panel alike."""
from __future__ import annotations

import math

from ..core.trust.repeatability import comparison
from ..core.trust.view_jackknife import times_phrase

#: The kinds of line: fine, worth knowing, or a warning.
FINE, NOTE, WARNING = "fine", "note", "warning"


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _sigmas(value) -> str:
    return f"{value:.1f}" if _number(value) else "-"


def source_line(agreement: dict | None) -> tuple[str, str] | None:
    """(kind, sentence): where the standard deviations come from; None without the quality block."""
    if not agreement:
        return None
    n = agreement.get("views", 0)
    if not n:
        note = agreement.get("note") or "the photos were not compared"
        return NOTE, f"standard deviations from pixel noise alone ({note})"
    widened = agreement.get("widened") or []
    times = agreement.get("times") or {}
    if not widened:
        return FINE, (f"standard deviations from pixel noise: the {n} photos agree with each other as well as it "
                      "predicts")
    return NOTE, (f"standard deviations from how far the {n} photos disagree, wider than pixel noise alone gives: "
                  f"{times_phrase(times, widened, most=len(widened))}")


def repeatability_line(check: dict | None) -> tuple[str, str] | None:
    """(kind, sentence): the split-half check; None without it."""
    if not check:
        return None
    if check.get("note"):
        return NOTE, f"repeatability not checked: {check['note']}"
    if check.get("warning"):
        return WARNING, comparison(check) + ": the lens is less certain than stated (see the warnings)"
    return FINE, comparison(check) + ": as repeatable as stated"


def lines(quality: dict | None) -> list[tuple[str, str]]:
    """Both lines that exist, in order."""
    quality = quality or {}
    found = [source_line(quality.get("view_agreement")), repeatability_line(quality.get("repeatability"))]
    return [line for line in found if line is not None]


def summary_lines(quality: dict | None) -> list[str]:
    """The text summary's block, or [] when the calibration carries neither figure."""
    found = lines(quality)
    if not found:
        return []
    return ["how sure:"] + [f"  {'WARNING: ' if kind == WARNING else ''}{text}" for kind, text in found]


def report_html(quality: dict | None) -> str:
    """The report page's section: the two lines and, when the halves were compared, their table."""
    import html  # here: the summary, which every calibration prints, needs no HTML

    found = lines(quality)
    if not found:
        return ""
    parts = ["<h2>How sure</h2>"]
    for kind, text in found:
        style = " style='color:#a00'" if kind == WARNING else ""
        parts.append(f"<p{style}>{'<b>Warning:</b> ' if kind == WARNING else ''}{html.escape(text)}</p>")
    check = (quality or {}).get("repeatability") or {}
    rows = check.get("parameters") or []
    if rows:
        body = "".join(
            f"<tr><td>{html.escape(row['name'])}</td><td>{row['halves'][0]:.6g}</td><td>{row['halves'][1]:.6g}</td>"
            f"<td>{row['difference']:+.3g}</td><td>{row['sigma']:.3g}</td><td>{_sigmas(row.get('sigmas'))}</td>"
            f"<td>{_sigmas(row.get('sigmas_pixel_noise'))}</td></tr>" for row in rows)
        parts.append("<table><tr><th>parameter</th><th>even photos</th><th>odd photos</th><th>difference</th>"
                     "<th>combined sigma</th><th>in sigmas</th><th>in pixel-noise sigmas</th></tr>" + body + "</table>")
    return "\n".join(parts)
