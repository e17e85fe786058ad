"""3DEqualizer's camera as its lens files and LDPK define it, from K and back.

3DE describes a lens physically, in centimetres (LDPK's built-in parameters tde4_focal_length_cm,
tde4_filmback_width_cm, tde4_filmback_height_cm, tde4_lens_center_offset_x_cm/_y_cm,
tde4_pixel_aspect), and maps an image point to *diagonally normalised* coordinates as LDPK's
ldp_builtin::map_unit_to_dn does:

    p_cm = ((x_unit - 1/2) w_fb - x_lco, (y_unit - 1/2) h_fb - y_lco),   p_dn = p_cm / r_fb,
    r_fb = sqrt(w_fb^2 + h_fb^2) / 2   (half the filmback diagonal)

with unit coordinates running from (0, 0) at the frame's lower-left corner to (1, 1) at its upper-right
corner (y up). For our pixels (integer centres, y down): x_unit = (u + 0.5) / W, y_unit = 1 - (v + 0.5) / H.

The mapping from K (skew 0):
- w_fb = the chosen sensor width (3.6 cm for 36 mm); the pixel aspect is fy / fx (a pixel is that many
  times wider than tall), and h_fb = w_fb H / (W pixel_aspect), so w_fb / W and h_fb / H are the
  physical sizes of a pixel;
- focal = fx w_fb / W (= fy h_fb / H);
- the lens centre is the principal point: x_lco = ((cx + 0.5) / W - 1/2) w_fb,
  y_lco = (1/2 - (cy + 0.5) / H) h_fb.
Then an ideal normalised point (X/Z, Y/Z) sits at focal (X/Z, -Y/Z) / r_fb in diagonally normalised
coordinates: 3DE's coefficients act on our normalised coordinates times `scale` = focal / r_fb.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..errors import InputError
from ..validation import check_camera_without_skew, pixel_size


@dataclass(frozen=True)
class TdeCamera:
    """3DE's description of a camera, in centimetres.

    Attributes:
        focal_cm: focal length.
        filmback_cm: (width, height) of the filmback.
        lens_center_offset_cm: (x, y) of the lens centre from the filmback centre, y up.
        pixel_aspect: pixel width over pixel height.
        image_size: (W, H) pixels (not part of 3DE's lens, needed to go back to K).
    """

    focal_cm: float
    filmback_cm: tuple[float, float]
    lens_center_offset_cm: tuple[float, float]
    pixel_aspect: float
    image_size: tuple[int, int]

    @property
    def half_diagonal_cm(self) -> float:
        """r_fb: half the filmback diagonal, the unit of diagonally normalised coordinates."""
        return math.hypot(*self.filmback_cm) / 2.0

    @property
    def scale(self) -> float:
        """Diagonally normalised units per normalised unit (focal / r_fb)."""
        return self.focal_cm / self.half_diagonal_cm

    def as_dict(self) -> dict:
        return asdict(self)


def tde_camera_from_intrinsics(K: np.ndarray, image_size, sensor_mm: float = 36.0) -> TdeCamera:
    """3DE's camera for the pinhole K (module docstring); `intrinsics_from_tde_camera` inverts it.

    Args:
        K: (3, 3) pixels, skew 0.
        image_size: (W, H) pixels.
        sensor_mm: the filmback width, millimetres.
    Raises:
        InputError: skew, non-positive focal lengths or sensor.
    """
    K = np.asarray(K, dtype=float)
    w, h = check_camera_without_skew(K, image_size, sensor_mm, "3DEqualizer's camera")
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    w_fb = sensor_mm / 10.0
    pixel_aspect = fy / fx
    h_fb = w_fb * h / (w * pixel_aspect)
    return TdeCamera(
        focal_cm=float(fx * w_fb / w),
        filmback_cm=(float(w_fb), float(h_fb)),
        lens_center_offset_cm=(float(((cx + 0.5) / w - 0.5) * w_fb), float((0.5 - (cy + 0.5) / h) * h_fb)),
        pixel_aspect=float(pixel_aspect),
        image_size=(w, h),
    )


def intrinsics_from_tde_camera(cam: TdeCamera) -> np.ndarray:
    """The (3, 3) K, pixels, of a 3DE camera: the inverse of `tde_camera_from_intrinsics`."""
    w, h = pixel_size(cam.image_size)
    w_fb, h_fb = cam.filmback_cm
    if not (w_fb > 0 and h_fb > 0 and cam.focal_cm > 0):
        raise InputError("a 3DE lens needs a positive focal length and filmback")
    fx = cam.focal_cm * w / w_fb
    fy = cam.focal_cm * h / h_fb
    cx = (cam.lens_center_offset_cm[0] / w_fb + 0.5) * w - 0.5
    cy = (0.5 - cam.lens_center_offset_cm[1] / h_fb) * h - 0.5
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class TdeModel:
    """One 3DE lens distortion model as our lens files write it: a row of `TDE_MODELS`.

    Attributes:
        format: our export format's name, e.g. "3de-radial4".
        label: 3DE's name of the model (LDPK's getModelName), the line a lens file names it by.
        lens_model: the core/tools/lens_models.py formula of its fitted parameters.
        parameters: every parameter of the model, in 3DE's order (LDPK's parameter table), which is the
            order a lens file lists them in.
        fixed: the parameters written with a fixed value because our lenses have none of what they
            describe (cylindric bending, anamorphic squeeze, lens rotation, ...): {name: value}.
        ldpk_class: the LDPK plugin class that implements it (tests evaluate the files with it).
    """

    format: str
    label: str
    lens_model: str
    parameters: tuple[str, ...]
    fixed: dict
    ldpk_class: str

    @property
    def fitted(self) -> tuple[str, ...]:
        """The parameters fitted to our lens, in 3DE's order."""
        return tuple(p for p in self.parameters if p not in self.fixed)


#: Every 3DE model we write, by format name. A new model is one row here, its formula in
#: core/tools/lens_models.py, a fidelity target (exchange/fidelity.py) and an export format
#: (exchange/formats.py).
TDE_MODELS: dict[str, TdeModel] = {m.format: m for m in (
    TdeModel("3de-radial4", "3DE4 Radial - Standard, Degree 4", "tde-radial4",
             ("Distortion - Degree 2", "U - Degree 2", "V - Degree 2", "Quartic Distortion - Degree 4",
              "U - Degree 4", "V - Degree 4", "Phi - Cylindric Direction", "B - Cylindric Bending"),
             {"Phi - Cylindric Direction": 0.0, "B - Cylindric Bending": 0.0},
             "tde4_ldp_radial_decentered_deg_4_cylindric"),
    TdeModel("3de-classic", "3DE Classic LD Model", "tde-classic",
             ("Distortion", "Anamorphic Squeeze", "Curvature X", "Curvature Y", "Quartic Distortion"),
             {"Anamorphic Squeeze": 1.0}, "tde4_ldp_classic_3de_mixed"),
    TdeModel("3de-fisheye8", "3DE4 Radial - Fisheye, Degree 8", "tde-fisheye8",
             ("Distortion - Degree 2", "Quartic Distortion - Degree 4", "Degree 6", "Degree 8"),
             {}, "tde4_ldp_radial_deg_8"),
)}


_ANAMORPHIC_PARAMETERS = ("Cx02 - Degree 2", "Cy02 - Degree 2", "Cx22 - Degree 2", "Cy22 - Degree 2",
                          "Cx04 - Degree 4", "Cy04 - Degree 4", "Cx24 - Degree 4", "Cy24 - Degree 4",
                          "Cx44 - Degree 4", "Cy44 - Degree 4", "Lens Rotation", "Squeeze-X", "Squeeze-Y")
#: Our anamorphic models (core/lens/anamorphic.py) -> the 3DE model of the same formula. Nothing is fitted:
#: the file holds our lens exactly (exchange/tde.py: tde_anamorphic_parameters), so these rows are not
#: conversion targets like TDE_MODELS' and have no lens_models formula.
TDE_ANAMORPHIC_MODELS: dict[str, TdeModel] = {
    "anamorphic4": TdeModel("3de-anamorphic4", "3DE4 Anamorphic - Standard, Degree 4", "",
                            _ANAMORPHIC_PARAMETERS, {"Squeeze-X": 1.0, "Squeeze-Y": 1.0},
                            "tde4_ldp_anamorphic_deg_4_rotate_squeeze_xy"),
    "anamorphic4-rescaled": TdeModel("3de-anamorphic4", "3DE4 Anamorphic - Rescaled, Degree 4", "",
                                     _ANAMORPHIC_PARAMETERS + ("Rescale",), {"Squeeze-X": 1.0, "Squeeze-Y": 1.0},
                                     "tde4_ldp_anamorphic_deg_4_rotate_squeeze_xy_rescaled"),
}


def tde_model(name: str) -> TdeModel:
    """The row for a format name or a 3DE model label; an InputError naming the ones we know."""
    for model in TDE_MODELS.values():
        if name in (model.format, model.label):
            return model
    raise InputError(f"unknown 3DE lens model {name!r}; we write {', '.join(TDE_MODELS)} "
                     f"({', '.join(repr(m.label) for m in TDE_MODELS.values())})")
