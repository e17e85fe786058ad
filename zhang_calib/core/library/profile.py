"""The lens's parameters in the form the spline runs through: the radial coefficients replaced by the
radial distortion they make at fixed fractions of the frame.

A station's k1, k2, k3 are strongly correlated (a little more k1 and a little less k2 bend the frame
nearly the same), so each is far less certain than the distortion they make together. Interpolated
one by one, their errors would no longer cancel, and the lens between two good stations could be
worse than either. So each model's radial polynomial P(rho) = sum_n c_n rho^(2n) (the polynomial
models' k1 r^2 + k2 r^4 + k3 r^6 + k4 r^8, the division models' denominator, the fisheye's theta_d /
theta - 1, all linear in their coefficients) is sampled at m radii, rho_j = (j / m) rho_corner, with
rho_corner = half the frame's diagonal / fx (the frame corner's radius, or angle for a fisheye, to
first order), m the number of radial coefficients that vary between stations, and divided by
rho_corner^2: q_j = P(rho_j) / rho_corner^2, the k1 that alone would bend the frame as much there.
Each station so speaks only of its own frame (a long station's polynomial is never read past the
radius its board reached), the values vary slowly with zoom (a lens whose k1 stayed put would give
constant q_j), and m values give the m coefficients back exactly (a Vandermonde system in rho^2). fx, fy, skew, cx, cy, the tangential terms and an anamorphic lens's coefficients and squeeze pass
through as they are (its fx then follows fy / squeeze: evaluate.calibration_from_vector).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: g index (core/lens/camera_model.GLOBAL_NAMES) of each radial coefficient -> its power of rho^2.
RADIAL_POWERS = {5: 1, 6: 2, 9: 3, 10: 4}
#: Relative step of the numerical Jacobians.
STEP = 1e-7


@dataclass(frozen=True)
class Profile:
    """The map between parameters g (11,) and their profile form q (11,) for one image size.

    Attributes:
        image_size: (W, H) pixels.
        slots: the g indices of the radial coefficients sampled (ascending power).
    """

    image_size: tuple[int, int]
    slots: tuple[int, ...]

    def _vandermonde(self, fx: float) -> np.ndarray:
        m = len(self.slots)
        corner = 0.5 * np.hypot(*self.image_size) / fx
        rho = corner * np.arange(1, m + 1) / m
        return np.column_stack([rho ** (2 * RADIAL_POWERS[s]) for s in self.slots]) / corner ** 2

    def forward(self, g: np.ndarray) -> np.ndarray:
        q = np.array(g, float)
        if self.slots:
            q[list(self.slots)] = self._vandermonde(q[0]) @ q[list(self.slots)]
        return q

    def backward(self, q: np.ndarray) -> np.ndarray:
        g = np.array(q, float)
        if self.slots:
            g[list(self.slots)] = np.linalg.solve(self._vandermonde(g[0]), g[list(self.slots)])
        return g

    def jacobian(self, x: np.ndarray, backward: bool = False) -> np.ndarray:
        """(11, 11) d forward / d g at g = x, or d backward / d q at q = x, by central differences."""
        f = self.backward if backward else self.forward
        x = np.asarray(x, float)
        J = np.zeros((len(x), len(x)))
        for k in range(len(x)):
            h = STEP * max(abs(x[k]), 1e-3 if k < 5 else 1e-6)
            up, down = x.copy(), x.copy()
            up[k] += h
            down[k] -= h
            J[:, k] = (f(up) - f(down)) / (2 * h)
        return J


def profile_for(image_size, values: np.ndarray, model_slots: tuple[int, ...]) -> Profile:
    """The profile of stations with (n, 11) parameters: the model's radial slots whose value is not the
    same at every station (a coefficient held fixed stays as it is)."""
    values = np.asarray(values, float)
    varying = tuple(s for s in sorted(model_slots) if s in RADIAL_POWERS and np.ptp(values[:, s]) > 0)
    return Profile(tuple(int(v) for v in image_size), varying)
