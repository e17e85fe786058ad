"""A lens library as one 3DE lens file keyed on focal length (docs/library.md, "In 3DEqualizer"), measured.

    .venv/bin/python bench/library_3de.py

The synthetic 18-55 mm zoom of core/library/synthetic.py with its principal point held still (3DE's
lens has one lens centre), stations at 18, 30, 42 and 55 mm shot without noise, brown: the file
`library export --format 3de-radial4` writes, read by 3DE's import script re-enacted and evaluated with
LDPK 1.9.2's own plugin class (tests/ldpk.py) at the focal length 3DE's camera has there, over the
trusted region, both directions, against our lens by OpenCV; beside it the fidelity table's figure at
that setting. Goal: within the figure + 0.01 px.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from tests import test_library_exchange as T  # noqa: E402
from tests.test_exchange_tde import import_lens  # noqa: E402
from zhang_calib.core.library.evaluate import calibration_at  # noqa: E402
from zhang_calib.core.trust.quality import trusted_mask  # noqa: E402
from zhang_calib.exchange.fidelity import convert  # noqa: E402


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
        w, h = cal.image_size
        u, v = np.meshgrid(np.arange(0, w, 6.0), np.arange(0, h, 6.0))
        pixels = np.column_stack([u.ravel(), v.ravel()])
        mask = trusted_mask(cal)
        pixels = pixels[mask[pixels[:, 1].astype(int), pixels[:, 0].astype(int)]]
        d, un = T.ldpk_against_ours(imported, cal, pixels)
        figure = convert(cal, "3de-radial4").judged.worst
        print(f"{focal:10.2f}   {max(d.max(), un.max()):15.4f}   {figure:18.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
