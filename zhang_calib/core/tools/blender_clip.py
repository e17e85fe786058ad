"""Blender movie-clip settings for any of its four lens models, and back.

`core/tools/blender_camera.py` maps our own models exactly (radial ones to POLYNOMIAL, brown ones to BROWN).
A fitted DIVISION or NUKE lens, or a POLYNOMIAL fit of a lens with tangential terms, needs the same
clip camera (focal length, principal point, pixel aspect) with other coefficients; this module writes
and reads those. Coefficients are given in core/tools/lens_models.py's terms (our normalised coordinates,
y down), and converted here to the properties of Blender's MovieTrackingCamera.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from .blender_camera import ClipCameraSettings, calibration_from_clip_camera, clip_camera_from_calibration
from ..errors import InputError

#: Blender's distortion_model -> the lens_models name of its formula.
CLIP_LENS_MODELS = {
    "POLYNOMIAL": "blender-polynomial",
    "DIVISION": "blender-division",
    "NUKE": "blender-nuke",
    "BROWN": "blender-brown",
}


def clip_settings(K: np.ndarray, image_size, clip_model: str, parameters, sensor_mm: float = 36.0
                  ) -> ClipCameraSettings:
    """The clip camera holding K and a lens in one of Blender's four models.

    Args:
        K: (3, 3) pixels, skew 0.
        image_size: (W, H) pixels.
        clip_model: 'POLYNOMIAL', 'DIVISION', 'NUKE' or 'BROWN'.
        parameters: the coefficients in core/tools/lens_models.py's order for that model: (k1, k2, k3),
            (division_k1, division_k2), (nuke_k1, nuke_k2), or (k1, k2, p1, p2, k3, k4) in our convention.
        sensor_mm: the clip's sensor width, millimetres.
    Raises:
        InputError: an unknown model, a wrong number of coefficients, or skew.
    """
    if clip_model not in CLIP_LENS_MODELS:
        raise InputError(f"Blender's clip has no {clip_model!r} model; choose one of {', '.join(CLIP_LENS_MODELS)}")
    p = [float(c) for c in parameters]
    wanted = {"POLYNOMIAL": 3, "DIVISION": 2, "NUKE": 2, "BROWN": 6}[clip_model]
    if len(p) != wanted:
        raise InputError(f"the {clip_model} model takes {wanted} coefficients, not {len(p)}")
    if clip_model == "BROWN":
        names = ("k1", "k2", "p1", "p2", "k3", "k4")
        return clip_camera_from_calibration(K, image_size, "brown4", dict(zip(names, p)), sensor_mm)
    base = clip_camera_from_calibration(K, image_size, "none", {}, sensor_mm)
    keys = {"POLYNOMIAL": ("k1", "k2", "k3"), "DIVISION": ("division_k1", "division_k2"),
            "NUKE": ("nuke_k1", "nuke_k2")}[clip_model]
    return replace(base, distortion_model=clip_model, coefficients=dict(zip(keys, p)))


def lens_from_clip(clip: ClipCameraSettings, image_size) -> tuple[np.ndarray, str, tuple[float, ...]]:
    """(K (3, 3), lens_models name, coefficients) of clip settings: the inverse of `clip_settings`."""
    model = clip.distortion_model
    if model not in CLIP_LENS_MODELS:
        raise InputError(f"Blender's clip has no {model!r} model; choose one of {', '.join(CLIP_LENS_MODELS)}")
    K, _, distortion = calibration_from_clip_camera(
        replace(clip, distortion_model="BROWN" if model == "BROWN" else "POLYNOMIAL"), image_size)
    c = clip.coefficients
    if model == "BROWN":
        p = tuple(distortion[n] for n in ("k1", "k2", "p1", "p2", "k3", "k4"))
    elif model == "POLYNOMIAL":
        p = tuple(float(c.get(n, 0.0)) for n in ("k1", "k2", "k3"))
    elif model == "DIVISION":
        p = tuple(float(c.get(n, 0.0)) for n in ("division_k1", "division_k2"))
    else:
        p = tuple(float(c.get(n, 0.0)) for n in ("nuke_k1", "nuke_k2"))
    return K, CLIP_LENS_MODELS[model], p
