"""A lens library as one 3DE lens file keyed on focal length (docs/library.md, "In 3DEqualizer"), measured.

    .venv/bin/python bench/library_3de.py

The synthetic 18-55 mm zoom of core/library/synthetic.py with its principal point held still (3DE's
lens has one lens centre), stations at 18, 30, 42 and 55 mm shot without noise, brown: the file
`library export --format 3de-radial4` writes, read by 3DE's import script re-enacted and evaluated with
LDPK 1.9.2's own plugin class (tests/ldpk.py) at the focal length 3DE's camera has there, over the
trusted region, both directions, against our lens by OpenCV; beside it the fidelity table's figure at
that setting. Goal: within the figure + 0.01 px.

Then between keys, the curves read each way a curve editor could (tests/test_exchange_tde.py:
curve_value): LINEAR as straight lines; a Bezier segment with the written handles; a Hermite cubic with
the written tangents' slopes; and, for a reader that ignored the tangents and drew its own smooth curve,
Catmull-Rom slopes and the monotone cubic (PCHIP) through the keys; beside them the Hermite reading of
the (0, 0) tangents files had before (flat at every key). At a quarter, half and three quarters of the
way between every pair of neighbouring keys (in the zoom setting), over the trusted region (every 12th
pixel), both directions: the largest miss of 3DE's lens against our library's spline there, and the
largest distance from the straight-line reading's own (what the reading adds).
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from tests import test_library_exchange as T  # noqa: E402
from tests.test_exchange_tde import READINGS, import_lens  # noqa: E402
from zhang_calib.core.library.evaluate import calibration_at  # noqa: E402
from zhang_calib.core.trust.quality import trusted_mask  # noqa: E402
from zhang_calib.exchange.fidelity import convert  # noqa: E402

FLAT = "hermite, (0, 0) tangents"


def trusted_pixels(cal, step: float) -> np.ndarray:
    w, h = cal.image_size
    u, v = np.meshgrid(np.arange(0, w, step), np.arange(0, h, step))
    pixels = np.column_stack([u.ravel(), v.ravel()])
    mask = trusted_mask(cal)
    return pixels[mask[pixels[:, 1].astype(int), pixels[:, 0].astype(int)]]


def main() -> int:
    library = T.steady_zoom.__wrapped__()
    built, text = T.steady_zoom_file.__wrapped__(library)
    imported = import_lens(text)
    print(f"{len(built.keys)} keys; worst key's conversion {built.worst_px:.4f} px; "
          f"lens centre miss {built.centre_miss_px:.2g} px")
    between = 0.5 * (built.keys[7].focal_mm + built.keys[8].focal_mm)
    print("setting mm   LDPK vs ours px   fidelity figure px")
    for focal in (18.0, between, 30.0, 36.5, 55.0):
        cal = calibration_at(library, focal)
        d, un = T.ldpk_against_ours(imported, cal, trusted_pixels(cal, 6.0))
        figure = convert(cal, "3de-radial4").judged.worst
        print(f"{focal:10.2f}   {max(d.max(), un.max()):15.4f}   {figure:18.4f}")

    flat = import_lens(text)  # the same keys with the (0, 0) tangents files had before
    flat.curves = {n: [(p, (0.0, 0.0), (0.0, 0.0), m) for p, _, _, m in keys] for n, keys in imported.curves.items()}
    readings = [(r, imported, r) for r in READINGS] + [(FLAT, flat, "hermite")]
    worst = {r: 0.0 for r, *_ in readings}
    added = {r: 0.0 for r, *_ in readings}
    where = {r: 0.0 for r, *_ in readings}
    worst_at = {r: 0.0 for r, *_ in readings}
    settings = [a.focal_mm + s * (b.focal_mm - a.focal_mm) for a, b in zip(built.keys, built.keys[1:])
                for s in (0.25, 0.5, 0.75)]
    for focal in settings:
        cal = calibration_at(library, focal)
        pixels = trusted_pixels(cal, 12.0)
        line_d, line_u, _ = T.ldpk_maps(imported, cal, pixels)
        for label, lens, reading in readings:
            d, un = T.ldpk_against_ours(lens, cal, pixels, reading=reading)
            dd, uu, _ = T.ldpk_maps(lens, cal, pixels, reading=reading)
            apart = max(np.hypot(*(dd - line_d).T).max(), np.hypot(*(uu - line_u).T).max())
            if max(d.max(), un.max()) > worst[label]:
                worst[label], worst_at[label] = max(d.max(), un.max()), focal
            if apart > added[label]:
                added[label], where[label] = apart, focal
    print(f"between keys: {len(settings)} settings from {settings[0]:.2f} to {settings[-1]:.2f} mm")
    print("reading                     vs our spline px (at mm)   vs the straight lines px (at mm)")
    for label, *_ in readings:
        apart = f"{added[label]:24.2g} ({where[label]:5.2f})" if label != "linear" else f"{'(the reference)':>32s}"
        print(f"{label:26s}  {worst[label]:16.4f} ({worst_at[label]:5.2f})   {apart}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
