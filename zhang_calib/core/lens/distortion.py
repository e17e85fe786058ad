"""Lens distortion models, all acting on ideal normalised coordinates.

The model *distorts*: given the ideal pinhole point (x, y) = (X/Z, Y/Z) it returns where the lens really
puts it, (x_d, y_d), and the pixel is then u = fx x_d + skew y_d + cx, v = fy y_d + cy. This is OpenCV's
direction and formula. Every model is the same formula with some coefficients pinned to zero:

    r2 = x^2 + y^2
    radial = 1 + k1 r2 + k2 r2^2 + k3 r2^3 + k4 r2^4
    x_d = x radial + 2 p1 x y + p2 (r2 + 2 x^2)
    y_d = y radial + p1 (r2 + 2 y^2) + 2 p2 x y

k4 is an r^8 term (Blender's BROWN), not OpenCV's rational k4. Internally coefficients are a full
vector in FULL_ORDER; a model names the subset it estimates, in its own (OpenCV) order.

Two more families of models share that vector (FAMILIES), each with its own formula:
- `fisheye`: Kannala-Brandt (OpenCV's cv::fisheye) on the ray's angle from the axis, k1..k4 in the slots
  of those names (core/lens/fisheye.py). It holds rays beyond 90 degrees, which no X/Z model can.
- `division1`, `division2`: Blender's DIVISION, x_d = x / (1 + k1 r^2 + k2 r^4) (core/lens/division.py).
- `anamorphic4`, `anamorphic4-rescaled`: 3DE4's Anamorphic Standard, Degree 4 (and Rescaled), with the
  squeeze as the pixel aspect fy / fx (core/lens/anamorphic.py), in slots of their own. The model
  undistorts, as 3DE defines it; distorting takes Newton's method there.
Every function here that distorts takes the model's name, so that the vector is read by its formula.
"""
from __future__ import annotations

import numpy as np

from . import anamorphic, division, fisheye
from ..errors import InputError

#: The polynomial family's slots, first in the coefficient vector.
POLYNOMIAL_ORDER = ("k1", "k2", "p1", "p2", "k3", "k4")
#: The order of the internal full coefficient vector: the polynomial's slots, then the anamorphic's.
FULL_ORDER = POLYNOMIAL_ORDER + anamorphic.COEFFICIENTS
#: Where the anamorphic family's values sit in it.
ANAMORPHIC_SLOTS = slice(len(POLYNOMIAL_ORDER), len(FULL_ORDER))

#: The coefficients each model estimates, in the order they are written to files.
MODELS: dict[str, tuple[str, ...]] = {
    "none": (),
    "radial2": ("k1", "k2"),
    "radial3": ("k1", "k2", "k3"),
    "brown": ("k1", "k2", "p1", "p2", "k3"),
    "brown4": ("k1", "k2", "p1", "p2", "k3", "k4"),
    "fisheye": fisheye.COEFFICIENTS,
    "division1": ("k1",),
    "division2": ("k1", "k2"),
    "anamorphic4": anamorphic.POLYNOMIAL + ("rotation_deg", "squeeze"),
    "anamorphic4-rescaled": anamorphic.POLYNOMIAL + ("rotation_deg", "squeeze", "rescale"),
}

#: The formula each model's coefficients go through (module docstring).
POLYNOMIAL = "polynomial"
FISHEYE = "fisheye"
DIVISION = "division"
ANAMORPHIC = "anamorphic"
FAMILIES: dict[str, str] = {
    "none": POLYNOMIAL,
    "radial2": POLYNOMIAL,
    "radial3": POLYNOMIAL,
    "brown": POLYNOMIAL,
    "brown4": POLYNOMIAL,
    "fisheye": FISHEYE,
    "division1": DIVISION,
    "division2": DIVISION,
    "anamorphic4": ANAMORPHIC,
    "anamorphic4-rescaled": ANAMORPHIC,
}
#: The coefficients Zhang's linear step (core/solve/distortion_estimate.py) may estimate, where not all:
#: the anamorphic squeeze and lens rotation move fx and the frame, which that step holds.
LINEAR_COEFFICIENTS: dict[str, tuple[str, ...]] = {
    "anamorphic4": anamorphic.POLYNOMIAL,
    "anamorphic4-rescaled": anamorphic.POLYNOMIAL,
}
#: Where the fisheye's k1..k4 sit in the FULL_ORDER vector.
FISHEYE_SLOTS = (0, 1, 4, 5)


def model_names(model: str) -> tuple[str, ...]:
    """The coefficient names of `model`, or an InputError naming the models we know."""
    try:
        return MODELS[model]
    except KeyError:
        raise InputError(
            f"unknown distortion model {model!r}; choose one of {', '.join(MODELS)}"
        ) from None


def family(model: str) -> str:
    """POLYNOMIAL, FISHEYE, DIVISION or ANAMORPHIC: the formula of `model`, or an InputError for an
    unknown model."""
    model_names(model)
    return FAMILIES[model]


def linear_coefficients(model: str) -> tuple[str, ...]:
    """The coefficients of `model` that Zhang's linear distortion step estimates (LINEAR_COEFFICIENTS)."""
    return LINEAR_COEFFICIENTS.get(model, model_names(model))


def anamorphic_values(model: str, full: np.ndarray):
    """(p, rescaled): the anamorphic family's (13,) slice of `full` and whether `model` reads its rescale."""
    return np.asarray(full, dtype=float)[ANAMORPHIC_SLOTS], "rescale" in model_names(model)


def slot(name: str) -> int:
    """The index of coefficient `name` in FULL_ORDER."""
    return FULL_ORDER.index(name)


def fisheye_k(full: np.ndarray) -> np.ndarray:
    """(4,) fisheye coefficients (k1, k2, k3, k4) from a (6,) FULL_ORDER vector."""
    return np.asarray(full, dtype=float)[list(FISHEYE_SLOTS)]


def full_vector(model: str, coefficients: dict[str, float] | None) -> np.ndarray:
    """The FULL_ORDER vector for `model` from a {name: value} dict (missing names are 0, or the identity
    lens's value: a squeeze of 1)."""
    names = model_names(model)
    coefficients = coefficients or {}
    unknown = set(coefficients) - set(names)
    if unknown:
        raise InputError(
            f"model {model!r} has no coefficient(s) {', '.join(sorted(unknown))}; "
            f"it has {', '.join(names) or 'none'}"
        )
    full = np.array([float(coefficients.get(n, 0.0)) for n in FULL_ORDER])
    if family(model) == ANAMORPHIC:  # the slots it reads but does not estimate hold the identity
        for name, value in anamorphic.IDENTITY.items():
            if name not in coefficients:
                full[slot(name)] = value
    return full


def as_dict(model: str, full: np.ndarray) -> dict[str, float]:
    """The {name: value} dict of `model`'s coefficients taken from a FULL_ORDER vector."""
    return {n: float(full[FULL_ORDER.index(n)]) for n in model_names(model)}


def distort(xy: np.ndarray, full: np.ndarray, model: str = "brown") -> np.ndarray:
    """Distort ideal normalised points.

    Args:
        xy: (..., 2) ideal normalised coordinates (X/Z, Y/Z): rays in front of the camera.
        full: coefficients in FULL_ORDER.
        model: the model whose formula reads `full` (FAMILIES); every polynomial model is one formula.
    Returns:
        (..., 2) distorted normalised coordinates.
    """
    xy = np.asarray(xy, dtype=float)
    xd, yd = distort_xy(model, xy[..., 0], xy[..., 1], full)
    return np.stack([xd, yd], axis=-1)


def distort_xy(model: str, x: np.ndarray, y: np.ndarray, full: np.ndarray):
    """(x_d, y_d) of ideal normalised x, y arrays of any (equal) shape, through `model`'s formula."""
    kind = family(model)
    if kind == FISHEYE:
        return fisheye.distort_rays(x, y, np.ones_like(x), fisheye_k(full))
    if kind == DIVISION:
        return division.distort_parts(x, y, full[0], full[1])
    if kind == ANAMORPHIC:
        xd, yd, _ = anamorphic.distort_parts(*anamorphic_values(model, full), x, y)
        return xd, yd
    return distort_parts(x, y, full)


def distort_xy_derivatives(model: str, x: np.ndarray, y: np.ndarray, full: np.ndarray,
                           coefficients=range(len(FULL_ORDER))):
    """`distort_parts_derivatives` for any model (same arguments and returns, `model` first).

    The returned coefficient pairs are None for the FULL_ORDER slots a model does not use.
    """
    kind = family(model)
    if kind == POLYNOMIAL:
        return distort_parts_derivatives(x, y, full, coefficients)
    d_coef: list = [None] * len(FULL_ORDER)
    wanted = set(coefficients)
    if kind == ANAMORPHIC:
        first = ANAMORPHIC_SLOTS.start
        own = [k - first for k in wanted if k >= first]
        (xd, yd), d_xy, pairs = anamorphic.distort_parts_derivatives(*anamorphic_values(model, full), x, y, own)
        for k in own:
            d_coef[first + k] = pairs[k]
        return (xd, yd), d_xy, tuple(d_coef)
    if kind == FISHEYE:
        (xd, yd), ((a, b, _), (c, d, _)), d_k = fisheye.distort_rays_derivatives(x, y, np.ones_like(x),
                                                                                  fisheye_k(full))
        for slot, pair in zip(FISHEYE_SLOTS, d_k):
            if slot in wanted:
                d_coef[slot] = pair
        return (xd, yd), ((a, b), (c, d)), tuple(d_coef)
    (xd, yd), d_xy, (d_k1, d_k2) = division.distort_parts_derivatives(x, y, full[0], full[1])
    for slot, pair in ((0, d_k1), (1, d_k2)):
        if slot in wanted:
            d_coef[slot] = pair
    return (xd, yd), d_xy, tuple(d_coef)


def distort_parts(x: np.ndarray, y: np.ndarray, full: np.ndarray):
    """The distortion on separate x and y arrays of any (equal) shape: (x_d, y_d)."""
    k1, k2, p1, p2, k3, k4 = full[:6]
    r2 = x * x + y * y
    radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * (k3 + r2 * k4)))
    two_xy = 2.0 * x * y
    xd = x * radial + p1 * two_xy + p2 * (r2 + 2.0 * x * x)
    yd = y * radial + p1 * (r2 + 2.0 * y * y) + p2 * two_xy
    return xd, yd


def distort_parts_derivatives(x: np.ndarray, y: np.ndarray, full: np.ndarray, coefficients=range(len(FULL_ORDER))):
    """The distortion and its derivatives on separate arrays of any (equal) shape.

    Args:
        x, y: ideal normalised coordinates.
        full: FULL_ORDER coefficients.
        coefficients: FULL_ORDER indices whose derivatives are wanted (the others come back as None).
    Returns:
        (x_d, y_d), the 2 x 2 derivative ((dxd/dx, dxd/dy), (dyd/dx, dyd/dy)), and for each FULL_ORDER
        coefficient the pair (dxd/dc, dyd/dc) or None; the pairs do not depend on `full` (the model is
        linear in its coefficients).
    """
    k1, k2, p1, p2, k3, k4 = full[:6]
    xx, yy, xy = x * x, y * y, x * y
    r2 = xx + yy
    # radial = 1 + k1 r2 + k2 r2^2 + k3 r2^3 + k4 r2^4 by Horner, without the trailing zero terms
    # (this runs on every point at every iteration), and twice its derivative in r2.
    radial_coefficients = [k1, k2, k3, k4]
    while len(radial_coefficients) > 1 and radial_coefficients[-1] == 0.0:
        radial_coefficients.pop()
    poly = radial_coefficients[-1]
    d_poly = len(radial_coefficients) * radial_coefficients[-1]
    for power in range(len(radial_coefficients) - 2, -1, -1):
        poly = radial_coefficients[power] + r2 * poly
        d_poly = (power + 1) * radial_coefficients[power] + r2 * d_poly
    radial = 1.0 + r2 * poly
    d_radial = 2.0 * d_poly  # 2 d radial / d r2, since d r2 / dx = 2 x
    two_xy = 2.0 * xy
    tx = r2 + 2.0 * xx
    ty = r2 + 2.0 * yy
    xd = x * radial
    yd = y * radial
    cross = xy * d_radial  # dxd/dy = dyd/dx
    d00 = radial + xx * d_radial
    d11 = radial + yy * d_radial
    if p1 != 0.0 or p2 != 0.0:
        xd = xd + p1 * two_xy + p2 * tx
        yd = yd + p1 * ty + p2 * two_xy
        cross = cross + 2.0 * (p1 * x + p2 * y)
        d00 = d00 + 2.0 * p1 * y + 6.0 * p2 * x
        d11 = d11 + 6.0 * p1 * y + 2.0 * p2 * x
    d_coef: list = [None] * len(FULL_ORDER)
    wanted = set(coefficients)
    powers = {0: r2}  # the radial terms' d x_d / d k = x r2^n
    if wanted & {1, 4, 5}:
        r4 = powers[1] = r2 * r2
        if 4 in wanted:
            powers[4] = r4 * r2
        if 5 in wanted:
            powers[5] = r4 * r4
    for index in wanted & {0, 1, 4, 5}:
        d_coef[index] = (x * powers[index], y * powers[index])
    if 2 in wanted:  # p1
        d_coef[2] = (two_xy, ty)
    if 3 in wanted:  # p2
        d_coef[3] = (tx, two_xy)
    return (xd, yd), ((d00, cross), (cross, d11)), tuple(d_coef)


def distort_jacobians(xy: np.ndarray, full: np.ndarray, model: str = "brown"):
    """Distortion and its derivatives.

    Args:
        xy: (N, 2) ideal normalised points.
        full: FULL_ORDER coefficients.
        model: as in `distort`.
    Returns:
        xd: (N, 2) distorted points;
        d_xy: (N, 2, 2) derivative of xd with respect to (x, y);
        d_coef: (N, 2, len(full)) derivative of xd with respect to the FULL_ORDER coefficients (0 for the
            slots the model does not use).
    """
    (xd, yd), d_xy, d_coef = distort_xy_derivatives(model, xy[:, 0], xy[:, 1], full)
    d_coef = d_coef[:len(full)]  # a polynomial model's vector may stop at its six slots
    # Filled in place: the same values as stacking them, without two dozen stacks on every call.
    n = len(xy)
    jac_xy = np.empty((n, 2, 2), np.result_type(*d_xy[0], *d_xy[1]))
    for i, row in enumerate(d_xy):
        for j, value in enumerate(row):
            jac_xy[:, i, j] = value
    pairs = [pair for pair in d_coef if pair is not None]
    jac_coef = np.zeros((n, 2, len(d_coef)), np.result_type(xd, *(v for pair in pairs for v in pair)))
    for k, pair in enumerate(d_coef):
        if pair is not None:
            jac_coef[:, 0, k], jac_coef[:, 1, k] = pair
    out = np.empty((n, 2), np.result_type(xd, yd))
    out[:, 0], out[:, 1] = xd, yd
    return out, jac_xy, jac_coef
