"""The core must import and calibrate in plain Python, with neither bpy, mathutils nor OpenCV."""
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

SCRIPT = """
import sys
for name in ("bpy", "mathutils", "cv2"):
    sys.modules[name] = None  # any import of them now raises ImportError
import numpy as np
import zhang_calib.core.solve.calibrate as c
import zhang_calib.core.io, zhang_calib.core.tools.blender_camera, zhang_calib.core.patterns
from zhang_calib.core.synthetic import random_scene
obs, K, _ = random_scene(3, 9, 6, np.random.default_rng(0))
cal = c.calibrate(obs)
print("ok", round(cal.fx))
"""


def test_core_runs_without_bpy_mathutils_or_opencv():
    out = subprocess.run([sys.executable, "-c", SCRIPT], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    word, fx = out.stdout.split()
    assert word == "ok" and abs(int(fx) - 1000) < 20  # the scene's fx is 1000 px
