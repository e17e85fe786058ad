"""How well Blender's movie-clip lens models hold a fisheye (docs/wide-lenses.md, "The movie clip").

    .venv/bin/python bench/fisheye_clip_fidelity.py

For synthetic fisheyes of 100, 120 and 150 degrees across the diagonal (core/synthetic.py:
fisheye_scene, 20 views, 0.3 px), calibrated with the fisheye model, prints exchange/fidelity.py's
table for the four clip models: RMS and worst error over the trusted region and over the frame (rays
past 75 degrees from the axis left out, fidelity.PINHOLE_REACH_DEG), and which model Build Scene gives
the clip.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.solve.calibrate import calibrate  # noqa: E402
from zhang_calib.core.synthetic import fisheye_scene  # noqa: E402
from zhang_calib.exchange.fidelity import best_clip_model, fidelity_table, format_table  # noqa: E402

CLIP_TARGETS = ["blender-polynomial", "blender-division", "blender-nuke", "blender-brown"]

for fov in (100.0, 120.0, 150.0):
    obs, _, _ = fisheye_scene(20, 9, 6, np.random.default_rng(2), fov_deg=fov)
    cal = calibrate(obs, CalibrationOptions(model="fisheye"))
    print(f"\n{fov:.0f} degrees across the diagonal:")
    print(format_table(fidelity_table(cal, names=CLIP_TARGETS)), end="")
    print(f"Build Scene's clip: {best_clip_model(cal).summary}")
