"""The calibration report: one folder with index.html and its PNG figures (exchange/figures.py).

    write_report(cal, "report/")  ->  report/index.html, report/coverage.png, report/uncertainty.png,
                                      report/rms.png, report/residuals.png, report/view-*.png

The page shows, in this order: the verdict (RMS, trusted share, frame corners), the advice, the
coverage and uncertainty maps, the model-choice table, the per-view RMS chart, the residual histogram,
each view's residual vectors over its photo (where the photo can be found), and the text summary.
Plain HTML and inline CSS: it opens from disk in any browser, with nothing to load.
"""
from __future__ import annotations

import html
import math
import os
import re
from pathlib import Path

import cv2
import numpy as np

from ..core.errors import InputError
from ..core.files import check_folder_writable, write_bytes, write_text
from ..core.types import Calibration
from . import figures
from .summary import summary_text

#: Residual figures for at most this many views (the worst first): a page, not a photo album.
MAX_VIEW_FIGURES = 24


def _png(folder: Path, name: str, image: np.ndarray) -> str:
    ok, encoded = cv2.imencode(".png", image)
    if not ok:
        raise InputError(f"could not encode the figure {name}")
    write_bytes(folder / name, encoded.tobytes())
    return name


def find_photo(cal: Calibration, view_name: str, photo_dirs: list[Path]) -> Path | None:
    """The photo of a view: where detection found it, else by its name in one of `photo_dirs`."""
    known = cal.photos.get(view_name)
    candidates = ([Path(known)] if known else []) + [folder / view_name for folder in photo_dirs]
    return next((p for p in candidates if p.is_file()), None)


def _view_file(view_name: str) -> str:
    return "view-" + re.sub(r"[^A-Za-z0-9_.-]+", "_", view_name) + ".png"


def _table(rows: list[list[str]], header: list[str]) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{cell}</td>" for cell in row) + "</tr>" for row in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def _model_table(cal: Calibration) -> str:
    table = (cal.quality or {}).get("model_selection")
    if not table:
        return f"<p>Model {html.escape(cal.model)}, as asked (no model choice).</p>"
    rows = []
    for row in table:
        if row["cv_rms_px"] is None:
            note = row.get("note", "")
            rows.append([html.escape(row["model"]), "not tried" if note.startswith("not tried") else "failed", "",
                         html.escape(note)])
            continue
        corner = "folds" if row.get("corner_std_px") is None else f"+/- {row['corner_std_px']:.2g} px"
        note = ", ".join(([] if row["chosen"] or not row.get("within_noise") else ["within noise of the chosen"])
                         + (["folds inside the frame"] if row.get("folds") else [])
                         + (["clearly worse: its other folds were not run"] if row.get("stopped_early") else []))
        rows.append([("<b>" if row["chosen"] else "") + html.escape(row["model"]) + (" (chosen)</b>" if row["chosen"] else ""),
                     f"{row['cv_rms_px']:.4f} px", f"{row['rms_px']:.4f} px", corner, note])
    return _table(rows, ["model", "held-out RMS", "fit RMS", "worst frame corner", "note"])


def trust_section(cal: Calibration) -> str:
    """Where the lens is trusted, and why not elsewhere (core/trust/trust_lines.py), and the notes."""
    from ..core.trust.advice import notes
    from ..core.trust.trust_lines import trust_lines

    lines = trust_lines(cal)
    if not lines:
        return ""
    items = "".join(f"<li><b>{html.escape(label)}</b>: {html.escape(text)}</li>" for label, text in lines)
    said = notes(cal)
    noted = ("<h3>Notes</h3><ul>" + "".join(f"<li>{html.escape(n)}</li>" for n in said) + "</ul>") if said else ""
    return f"<h2>Where the lens is trusted</h2><ul id='trust'>{items}</ul>{noted}"


STYLE = """body{font-family:sans-serif;max-width:900px;margin:2em auto;color:#222}
img{max-width:100%;border:1px solid #ccc;margin:.3em 0}table{border-collapse:collapse;margin:.5em 0}
td,th{border:1px solid #ccc;padding:.2em .6em;text-align:left}pre{background:#f6f6f6;padding:1em;overflow-x:auto}
.verdict{font-size:1.1em;background:#f0f4ff;padding:.6em 1em}"""


def _views_drawn(cal: Calibration) -> list[int]:
    """The views that get a residual figure: the worst first, at most MAX_VIEW_FIGURES."""
    return sorted(range(len(cal.views)), key=lambda i: -cal.views[i].rms_px)[:MAX_VIEW_FIGURES]


def report_files(cal: Calibration, folder: str | os.PathLike) -> list[tuple[Path, str]]:
    """(file, kind) of every file `write_report` writes into `folder`, index.html first, so they can
    be checked before any work (core/files.py: check_output_folder)."""
    folder = Path(folder)
    names = ["coverage.png", "uncertainty.png", "rms.png", "residuals.png"]
    names += [_view_file(cal.views[i].name) for i in _views_drawn(cal)]
    return [(folder / "index.html", "a web page")] + [(folder / name, "a PNG image") for name in names]


def write_report(cal: Calibration, folder: str | os.PathLike, photo_dirs: list[str | os.PathLike] = ()) -> Path:
    """Write the report into `folder` (made if missing; its parent must exist). Returns index.html.

    Args:
        cal: the calibration (with its quality object for the maps and the advice).
        photo_dirs: folders to look for the views' photos in, by view name, after where detection
            found them.
    Raises:
        InputError: the folder cannot be made or written.
    """
    folder = Path(folder)
    check_folder_writable(folder, "the report folder")
    if folder.exists() and not folder.is_dir():
        raise InputError(f"the report folder {folder} is a file; give a folder")
    folder.mkdir(exist_ok=True)
    dirs = [Path(d) for d in photo_dirs]
    quality = cal.quality or {}
    files = {
        "coverage": _png(folder, "coverage.png", figures.coverage_figure(cal)),
        "uncertainty": _png(folder, "uncertainty.png", figures.uncertainty_figure(cal)),
        "rms": _png(folder, "rms.png", figures.rms_bar_chart(cal)),
        "histogram": _png(folder, "residuals.png", figures.residual_histogram(cal)),
    }
    worst_first = _views_drawn(cal)
    views = []
    for i in worst_first:
        view = cal.views[i]
        path = find_photo(cal, view.name, dirs)
        photo = None
        if path is not None:
            from ..detect import read_image  # OpenCV's reader with our EXIF rule

            try:
                photo = read_image(path)
            except InputError:
                photo = None
        views.append((view.name, _png(folder, _view_file(view.name), figures.residual_figure(cal, i, photo)),
                      path is not None))
    trusted = quality.get("trusted")
    rms = f"RMS {cal.rms_px:.4f} px" if math.isfinite(cal.rms_px) else "RMS unknown"
    verdict = f"{rms} over {len(cal.views)} views, model {html.escape(cal.model)}"
    if trusted:
        corners = " / ".join("folds" if c is None else f"{c:.2g}" for c in quality["corner_std_aligned_px"])
        doubt = " and model doubt" if trusted.get("model_doubt_measured") else ""
        verdict += (f"; the lens is trusted on {100 * trusted['fraction']:.0f}% of the frame (std{doubt} at most "
                    f"{trusted['threshold_px']:g} px, with data nearby); frame corners +/- {corners} px")
    advice = quality.get("advice") or []
    parts = [
        # The generator marks the folder as ours, so a later report may write into it (core/files.py).
        "<!doctype html><html><head><meta charset='utf-8'><meta name=\"generator\" content=\"zhang_calib\">"
        "<title>Calibration report</title>",
        f"<style>{STYLE}</style></head><body>",
        "<h1>Calibration report</h1>",
        f"<p class='verdict'>{verdict}</p>",
        trust_section(cal),
        "<h2>What to shoot next</h2>",
        ("<ol>" + "".join(f"<li>{html.escape(a)}</li>" for a in advice) + "</ol>") if advice else
        "<p>Nothing: the photos cover the frame.</p>" if quality.get("coverage") else
        "<p>Nothing to say: this calibration has no quality figures (an imported or older file).</p>",
        "".join(f"<p>warning: {html.escape(w)}</p>" for w in cal.warnings),
        "<h2>Coverage</h2>", f"<img id='coverage' src='{files['coverage']}' alt='coverage'>",
        "<h2>Projection uncertainty</h2>", f"<img id='uncertainty' src='{files['uncertainty']}' alt='uncertainty'>",
        "<h2>Model choice</h2>", _model_table(cal),
        "<h2>Per-view RMS</h2>", f"<img id='rms' src='{files['rms']}' alt='per-view RMS'>",
        "<h2>Residuals</h2>", f"<img id='histogram' src='{files['histogram']}' alt='residual histogram'>",
        f"<h2>Residual vectors, worst view first ({len(views)} of {len(cal.views)})</h2>",
        "".join(f"<img class='view' src='{name}' alt='{html.escape(view)}'>" + ("" if found else
                f"<p>{html.escape(view)}: photo not found</p>") for view, name, found in views),
        "<h2>Summary</h2>", f"<pre>{html.escape(summary_text(cal))}</pre>",
        "</body></html>",
    ]
    index = folder / "index.html"
    write_text(index, "\n".join(parts))
    return index
