"""The division model as Blender's movie clip defines it (libmv's ApplyDivisionDistortionModel).

It distorts ideal normalised points (x, y) = (X/Z, Y/Z), r the *ideal* radius:

    d = 1 + k1 r^2 + k2 r^4
    (x_d, y_d) = (x, y) / d

`division1` estimates k1 (k2 = 0), `division2` both. Barrel distortion is k1 > 0. Like the polynomial
models it is a lens only while the image radius r_d = r / d(r) grows with r, up to the first zero of
d r_d / d r = (1 - k1 r^2 - 3 k2 r^4) / d^2 (`fold_radius_squared`), and while d > 0; points past the
fold are invalid. Being written on X/Z, it holds rays up to 90 degrees from the axis, not beyond.
"""
from __future__ import annotations

import numpy as np


def distort_parts(x: np.ndarray, y: np.ndarray, k1: float, k2: float):
    """(x_d, y_d) of ideal normalised coordinates, arrays of any (equal) shape."""
    r2 = x * x + y * y
    inverse = 1.0 / (1.0 + r2 * (k1 + r2 * k2))
    return x * inverse, y * inverse


def distort_parts_derivatives(x: np.ndarray, y: np.ndarray, k1: float, k2: float):
    """The distortion and its derivatives.

    Returns:
        (x_d, y_d); ((dxd/dx, dxd/dy), (dyd/dx, dyd/dy)); ((dxd/dk1, dyd/dk1), (dxd/dk2, dyd/dk2)).
    """
    r2 = x * x + y * y
    d = 1.0 + r2 * (k1 + r2 * k2)
    inverse = 1.0 / d
    xd, yd = x * inverse, y * inverse
    # d(x/d)/dx = 1/d - x (dd/dx) / d^2 with dd/dx = 2 x (k1 + 2 k2 r^2).
    g = 2.0 * (k1 + 2.0 * k2 * r2) * inverse * inverse
    cross = -x * y * g
    d_xy = ((inverse - x * x * g, cross), (cross, inverse - y * y * g))
    # d(x/d)/dk = -x r^(2n) / d^2.
    d_k1 = (-xd * r2 * inverse, -yd * r2 * inverse)
    d_k2 = (d_k1[0] * r2, d_k1[1] * r2)
    return (xd, yd), d_xy, (d_k1, d_k2)


def fold_radius_squared(k1: float, k2: float) -> float:
    """The smallest ideal r^2 > 0 where the model stops being a lens: r_d stops growing
    (1 - k1 s - 3 k2 s^2 = 0) or d reaches 0 (1 + k1 s + k2 s^2 = 0); inf if neither happens."""
    limits = [float("inf")]
    for coefficients in ([-3.0 * k2, -k1, 1.0], [k2, k1, 1.0]):
        c = np.trim_zeros(coefficients, "f")
        if len(c) < 2:
            continue
        roots = np.roots(c)
        real = roots.real[(np.abs(roots.imag) <= 1e-12 * np.maximum(1.0, np.abs(roots.real))) & (roots.real > 0)]
        if len(real):
            limits.append(float(real.min()))
    return min(limits)
