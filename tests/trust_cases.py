"""Calibrations of every kind the trust sentences must hold up on, for tests/test_trust_sentences.py
and the panel's test in tests/blender: pinhole, polynomial (given and chosen), fisheye, circular
fisheye, division, a lens that folds inside the frame, one where nothing is trusted, an imported lens
without quality figures, and a file from before the trusted mask. Seeded and small (a few seconds)."""
from __future__ import annotations

import copy

import numpy as np

from zhang_calib.core.io import calibration_from_json, calibration_to_json
from zhang_calib.core.lens.camera_model import GLOBAL_NAMES
from zhang_calib.core.lens.distortion import full_vector
from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.solve.calibrate import calibrate
from zhang_calib.core.synthetic import fisheye_scene, random_scene
from zhang_calib.core.trust import advice, quality


#: Small frames: the sweep makes ST maps of every case.
VGA = {"image_size": (640, 480), "K": np.array([[520.0, 0.0, 323.1], [0.0, 520.0, 238.2], [0.0, 0.0, 1.0]])}


def _covariance(cal) -> np.ndarray:
    block = cal.quality["covariance"]
    covariance = np.zeros((len(GLOBAL_NAMES), len(GLOBAL_NAMES)))
    index = [GLOBAL_NAMES.index(n) for n in block["names"]]
    covariance[np.ix_(index, index)] = np.array(block["matrix"])
    return covariance


def folding(cal):
    """`cal` with its radial2 lens bent to fold back at about 0.57 focal lengths, its figures made again."""
    cal.distortion = {"k1": 0.0, "k2": -1.2}
    cal.quality = {**cal.quality, **quality.assess(cal, _covariance(cal), 1.0)}
    cal.quality["advice"] = advice.advise(cal)
    return cal


def cases() -> dict:
    """{name: Calibration}."""
    from zhang_calib.exchange.opencv_files import calibration_from_intrinsics

    rng = np.random.default_rng
    out = {}
    obs, _, _ = random_scene(8, 9, 6, rng(1), noise_px=0.3, full=np.zeros(6), board_fraction=0.4, spread=0.2, **VGA)
    out["pinhole"] = calibrate(obs, CalibrationOptions(model="none"))
    obs, _, _ = random_scene(10, 9, 6, rng(2), noise_px=0.3, board_fraction=0.35, spread=0.05, **VGA)
    out["brown, boards in the middle"] = calibrate(obs, CalibrationOptions(model="brown"))
    obs, _, _ = random_scene(10, 9, 6, rng(3), noise_px=0.3, board_fraction=0.5, spread=0.3, **VGA)
    out["auto"] = calibrate(obs)
    out["auto, nothing trusted"] = calibrate(obs, CalibrationOptions(trust_px=1e-4))
    out["folding radial2"] = folding(calibrate(obs, CalibrationOptions(model="radial2")))
    obs, _, _ = random_scene(10, 9, 6, rng(4), noise_px=0.3, full=full_vector("division1", {"k1": 0.22}),
                             model="division1", **VGA)
    out["division1"] = calibrate(obs, CalibrationOptions(model="division1"))
    obs, _, _ = fisheye_scene(10, 9, 6, rng(5), fov_deg=200.0, image_size=(800, 600))
    out["fisheye past 180 degrees"] = calibrate(obs, CalibrationOptions(model="fisheye"))
    obs, K, _ = fisheye_scene(10, 9, 6, rng(6), fov_deg=190.0, image_size=(800, 640), circle_px=310, edge_share=0.6)
    obs.image_circle = {"centre_px": [float(K[0, 2]), float(K[1, 2])], "radius_px": 310.0}
    out["circular fisheye"] = calibrate(obs, CalibrationOptions(model="fisheye"))
    K = np.array([[532.8, 0.0, 342.5], [0.0, 532.9, 233.9], [0.0, 0.0, 1.0]])
    out["imported, no quality"] = calibration_from_intrinsics(K, (640, 480), "brown", {"k1": -0.28, "k2": 0.07,
                                                                                     "p1": 0.001, "p2": 0.0, "k3": 0.0})
    old = copy.deepcopy(calibration_to_json(out["auto"]))  # the JSON shares the quality object's lists
    old["quality"]["trusted"] = {"threshold_px": 1.0, "fraction": 0.8, "radius_px": 700.0}
    for key in ("model_doubt", "model_doubt_px", "corner_model_doubt_px"):
        old["quality"].pop(key)
    out["a file from before the mask"] = calibration_from_json(old)
    return out
