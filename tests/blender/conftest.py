"""Blender tests: run under .venv (bpy 5.0.1) and .venv-bpy42 (bpy 4.2 LTS); scripts/run-tests runs both.

Every test starts from Blender's factory settings with an empty file. `addon` registers our classes
for a test and unregisters them after. `opencv_calibration` is an independent reference calibration of
the sample photos made with OpenCV's own calibrateCamera (not our core), shared by the session.
"""
from __future__ import annotations

import os
from pathlib import Path

import bpy  # a missing bpy must fail loudly here, never skip
import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
SAMPLES = REPO / "tests" / "data" / "opencv-left"


@pytest.fixture(autouse=True, scope="session")
def private_cache(tmp_path_factory):
    """Build Scene writes upright copies and clip sequences into the per-user cache
    (scene/plates.py): point it at a temporary folder, never the real user's."""
    old = os.environ.get("XDG_CACHE_HOME")
    os.environ["XDG_CACHE_HOME"] = str(tmp_path_factory.mktemp("xdg-cache"))
    yield
    if old is None:
        os.environ.pop("XDG_CACHE_HOME", None)
    else:
        os.environ["XDG_CACHE_HOME"] = old


@pytest.fixture(autouse=True)
def factory_scene():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    yield
    bpy.ops.wm.read_factory_settings(use_empty=True)


@pytest.fixture
def addon():
    from zhang_calib import blender

    blender.register()
    try:
        yield blender
    finally:
        blender.unregister()


@pytest.fixture(scope="session")
def opencv_calibration():
    """A Calibration of the 12 sample photos (9x6 inner corners, 25 mm) from cv2.calibrateCamera."""
    import cv2

    from zhang_calib.core.patterns import BoardSpec
    from zhang_calib.core.types import Calibration, ViewResult

    spec = BoardSpec("chessboard", 9, 6, 0.025)
    obj = np.column_stack([spec.object_points(), np.zeros(54)]).astype(np.float32)
    names, image_points = [], []
    for path in sorted(SAMPLES.glob("*.jpg")):
        gray = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        found, corners = cv2.findChessboardCorners(gray, (9, 6))
        assert found, path
        corners = cv2.cornerSubPix(gray, corners, (5, 5), (-1, -1),
                                   (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.1))
        names.append(path.name)
        image_points.append(corners)
    rms, K, dist, rvecs, tvecs = cv2.calibrateCamera([obj] * len(names), image_points, (640, 480), None, None)
    dist = dist.ravel()
    views = []
    for name, r, t, seen in zip(names, rvecs, tvecs, image_points):
        projected, _ = cv2.projectPoints(obj, r, t, K, dist)
        residuals = seen.reshape(-1, 2) - projected.reshape(-1, 2)
        views.append(ViewResult(name, r.ravel(), t.ravel(), float(np.sqrt((residuals ** 2).sum(1).mean())),
                                np.arange(54), residuals, np.ones(54, bool)))
    coefficients = dict(zip(("k1", "k2", "p1", "p2", "k3"), map(float, dist)))
    return Calibration((640, 480), "brown", K, coefficients, spec.board(), float(rms), {}, views,
                       {"K": K, "distortion": coefficients})


@pytest.fixture
def sample_photos(opencv_calibration):
    return {v.name: str(SAMPLES / v.name) for v in opencv_calibration.views}


class WindowManager:
    """Stands in for the window manager a modal operator gets (background mode has no event loop):
    records every call made on it."""

    def __init__(self):
        self.calls = []

    def __getattr__(self, name):
        def call(*args):
            self.calls.append((name, args))
        return call


def compositor_result(scene, path):
    """Run `scene`'s render and compositor and read the result back from a 32-bit EXR at `path`."""
    from zhang_calib.exchange.exr import read_exr

    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    scene.render.filepath = str(path)
    scene.view_settings.view_transform = "Standard"
    bpy.ops.render.render(write_still=True)
    return read_exr(path)
