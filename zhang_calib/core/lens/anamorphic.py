"""3DEqualizer's "3DE4 Anamorphic - Standard, Degree 4" and its "Rescaled" variant, in our normalised
coordinates.

3DE defines the model in the *undistorting* direction (LDPK's tde4_ldp_anamorphic_deg_4_rotate_squeeze_xy,
`undistort`), and so does this module: a distorted normalised point (x_d, y_d) = ((u - cx) / fx,
(v - cy) / fy) goes to its ideal point (x, y) = (X/Z, Y/Z) by

    p = P^-1 (x_d, y_d)           P = diag(s, 1), s = squeeze (times rescale, in the rescaled variant)
    a = R^-1 p                    R: the lens rotation, `rotation_deg` counter-clockwise as 3DE shows it
    b = A(a)                      the polynomial below
    (x, y) = R P b

    A_x(a) = a_x (1 + X2 a_x^2 + Y2 a_y^2 + X4 a_x^4 + XY a_x^2 a_y^2 + Y4 a_y^4)   with the cx.. below
    A_y(a) = a_y (1 + ...the same monomials...)                                      with the cy..
    X2 = c02 + c22,  Y2 = c02 - c22,  X4 = c04 + c24 + c44,  XY = 2 c04 - 6 c44,  Y4 = c04 - c24 + c44

(c_ij multiplies cos(i phi) r^j in polar form: LDPK's generic_anamorphic_distortion<4>). `squeeze` is the
pixel aspect fy / fx: the camera's fx is always fy / squeeze (core/lens/camera_model.py: focal_x), which
is 3DE's pixel aspect and its filmback, so P is 3DE's pixel-aspect extender exactly. 3DE's Squeeze-X and
Squeeze-Y are 1 here: with the lens rotation at 0 they only rescale fx and fy, which the squeeze and the
focal length already are, and with a small rotation they are all but that. The rescaled variant (3DE's
"Rescaled": a plate whose pixel aspect was reformatted to 1) multiplies P's x factor by `rescale`.

The coefficients act on our normalised coordinates; 3DE's act on its diagonally normalised ones, which
are ours times focal / r_fb (core/tools/tde.py: TdeCamera.scale), so a degree-2 coefficient is 3DE's
times scale^2 and a degree-4 one 3DE's times scale^4. 3DE's y is up and ours down: the same rotation
angle turns the other way in our coordinates, which R accounts for.

The projection needs the other direction, distorting an ideal point. Only A has no closed inverse: it
is solved by Newton's method on its analytic Jacobian (x_d = P R A^-1(P^-1 R^-1 (x, y))), and the
derivatives of the result follow from the implicit function theorem, so the refinement's Jacobians are
exact. A point where Newton does not converge, or where A folds (its Jacobian's determinant is not
positive between the centre and the point), has no image: NaN, and `ok` False.

Every function takes `p`, the model's (13,) slice of the coefficient vector in COEFFICIENTS order, and
`rescaled`, whether the variant reads `rescale` (otherwise it is 1).
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import InputError

#: The polynomial's coefficients in LDPK's order (its parameters 0-9).
POLYNOMIAL = ("cx02", "cy02", "cx22", "cy22", "cx04", "cy04", "cx24", "cy24", "cx44", "cy44")
#: Every value the family reads, in its slice of the coefficient vector.
COEFFICIENTS = POLYNOMIAL + ("rotation_deg", "squeeze", "rescale")
#: The values a coefficient takes when a model does not estimate it (the identity lens).
IDENTITY = {"squeeze": 1.0, "rescale": 1.0}
#: Each coefficient's polynomial degree (how it scales with the normalisation: scale^degree).
DEGREE = {name: int(name[-1]) for name in POLYNOMIAL}
ROTATION, SQUEEZE, RESCALE = 10, 11, 12

#: Newton's tolerance on |A(a) - w| (normalised units; 1e-14 is 1e-10 px at f = 10000) and its steps.
TOLERANCE = 1e-14
NEWTON_STEPS = 30
#: Where along the segment from the centre the fold check looks (fractions of the way).
_FOLD_SAMPLES = (0.5, 1.0)


def _monomial_weights(p, axis: int):
    """(X2, Y2, X4, XY, Y4) of the x (axis 0) or y (axis 1) polynomial from its c02 .. c44."""
    c02, c22, c04, c24, c44 = (p[axis + 2 * k] for k in range(5))
    return c02 + c22, c02 - c22, c04 + c24 + c44, 2.0 * c04 - 6.0 * c44, c04 - c24 + c44


def squeeze_of(p, rescaled: bool) -> float:
    """s, P's x factor: the squeeze, times the rescale in the rescaled variant."""
    return float(p[SQUEEZE]) * (float(p[RESCALE]) if rescaled else 1.0)


def _rotation(p):
    """(cos, sin) of the lens rotation as it acts in our y-down coordinates."""
    angle = np.radians(float(p[ROTATION]))
    return np.cos(angle), np.sin(angle)


def _frames(p, rescaled: bool):
    """(M_d, M_d^-1, M_i, M_i^-1) as 2 x 2 arrays: the distorted side's M_d = P R (a = M_d^-1 x_d) and the
    ideal side's M_i = R P ((x, y) = M_i b); R turns by -rotation_deg in y-down coordinates."""
    c, s = _rotation(p)
    sq = squeeze_of(p, rescaled)
    R = np.array([[c, s], [-s, c]])
    P, P_inv = np.diag([sq, 1.0]), np.diag([1.0 / sq, 1.0])
    return P @ R, R.T @ P_inv, R @ P, P_inv @ R.T


def polynomial(p, ax, ay):
    """A(a) on arrays: (b_x, b_y)."""
    x2, y2 = ax * ax, ay * ay
    X2, Y2, X4, XY, Y4 = _monomial_weights(p, 0)
    bx = ax * (1.0 + x2 * (X2 + x2 * X4 + y2 * XY) + y2 * (Y2 + y2 * Y4))
    X2, Y2, X4, XY, Y4 = _monomial_weights(p, 1)
    by = ay * (1.0 + x2 * (X2 + x2 * X4 + y2 * XY) + y2 * (Y2 + y2 * Y4))
    return bx, by


def polynomial_jacobian(p, ax, ay):
    """dA/da on arrays: ((dbx/dax, dbx/day), (dby/dax, dby/day)). Horner-like, few temporaries: it runs on
    every pixel of a map, a few times."""
    x2, y2 = ax * ax, ay * ay
    xy = ax * ay
    X2, Y2, X4, XY, Y4 = _monomial_weights(p, 0)
    j00 = 1.0 + x2 * (3.0 * X2 + x2 * (5.0 * X4) + y2 * (3.0 * XY)) + y2 * (Y2 + y2 * Y4)
    j01 = xy * (2.0 * Y2 + x2 * (2.0 * XY) + y2 * (4.0 * Y4))
    X2, Y2, X4, XY, Y4 = _monomial_weights(p, 1)
    j10 = xy * (2.0 * X2 + x2 * (4.0 * X4) + y2 * (2.0 * XY))
    j11 = 1.0 + x2 * (X2 + x2 * X4 + y2 * (3.0 * XY)) + y2 * (3.0 * Y2 + y2 * (5.0 * Y4))
    return (j00, j01), (j10, j11)


def polynomial_coefficient_terms(ax, ay):
    """d b / d c for the POLYNOMIAL coefficients, in their order: a list of (dbx, dby); each coefficient
    moves one axis only (the model is linear in them)."""
    x2, y2 = ax * ax, ay * ay
    r2 = x2 + y2
    zero = np.zeros_like(ax)
    # cos(i phi) r^j of the polar form: (0, 2) r^2, (2, 2) x^2 - y^2, (0, 4) r^4, (2, 4) x^4 - y^4,
    # (4, 4) x^4 - 6 x^2 y^2 + y^4.
    harmonics = (r2, x2 - y2, r2 * r2, x2 * x2 - y2 * y2, x2 * x2 - 6.0 * x2 * y2 + y2 * y2)
    terms = []
    for h in harmonics:
        terms.append((ax * h, zero))
        terms.append((zero, ay * h))
    return terms


def undistort_parts(p, rescaled: bool, xd, yd):
    """The model itself (module docstring): distorted normalised (x_d, y_d) arrays to ideal (x, y)."""
    _, Md_inv, Mi, _ = _frames(p, rescaled)
    ax = Md_inv[0, 0] * xd + Md_inv[0, 1] * yd
    ay = Md_inv[1, 0] * xd + Md_inv[1, 1] * yd
    bx, by = polynomial(p, ax, ay)
    return Mi[0, 0] * bx + Mi[0, 1] * by, Mi[1, 0] * bx + Mi[1, 1] * by


def _det(J):
    (a, b), (c, d) = J
    return a * d - b * c


def _unfolded(p, ax, ay):
    """True where A's Jacobian determinant stays positive from the centre out to a (sampled)."""
    ok = np.ones(np.shape(ax), bool)
    for t in _FOLD_SAMPLES:
        ok &= _det(polynomial_jacobian(p, t * ax, t * ay)) > 0
    return ok


def undistorted_ok(p, rescaled: bool, xd, yd):
    """Where the model holds distorted (x_d, y_d): finite, and A unfolded out to the point."""
    _, Md_inv, _, _ = _frames(p, rescaled)
    ax = Md_inv[0, 0] * xd + Md_inv[0, 1] * yd
    ay = Md_inv[1, 0] * xd + Md_inv[1, 1] * yd
    return np.isfinite(ax) & np.isfinite(ay) & _unfolded(p, ax, ay)


def _invert_polynomial(p, wx, wy):
    """a with A(a) = w, by damped Newton; (ax, ay, converged). Newton runs on the points not yet converged
    only, from the first-order inverse a = w (w / A(w)), which leaves it two or three steps."""
    shape = np.shape(wx)
    wx = np.asarray(wx, dtype=float).reshape(-1)
    wy = np.asarray(wy, dtype=float).reshape(-1)
    bx, by = polynomial(p, wx, wy)
    with np.errstate(divide="ignore", invalid="ignore"):
        ax = np.where(wx != 0.0, wx * wx / bx, 0.0)
        ay = np.where(wy != 0.0, wy * wy / by, 0.0)
    bad = ~(np.isfinite(ax) & np.isfinite(ay))
    ax[bad], ay[bad] = wx[bad], wy[bad]
    bx, by = polynomial(p, ax, ay)
    err = np.hypot(bx - wx, by - wy)
    tolerance = TOLERANCE * np.maximum(1.0, np.hypot(wx, wy))
    active = np.flatnonzero(~(err <= tolerance) & np.isfinite(err))
    for _ in range(NEWTON_STEPS):
        if len(active) == 0:
            break
        px, py, tx, ty = ax[active], ay[active], wx[active], wy[active]
        rx, ry = bx[active] - tx, by[active] - ty
        (j00, j01), (j10, j11) = polynomial_jacobian(p, px, py)
        det = j00 * j11 - j01 * j10
        det = np.where(np.abs(det) > 1e-300, det, np.nan)
        sx = (j11 * rx - j01 * ry) / det
        sy = (-j10 * rx + j00 * ry) / det
        old = err[active]
        step = np.ones(len(active))
        new_x, new_y = px - sx, py - sy
        nbx, nby = polynomial(p, new_x, new_y)
        new_err = np.hypot(nbx - tx, nby - ty)
        for _halving in range(12):  # halve the step where it does not reduce the error
            worse = ~(new_err < old) & np.isfinite(sx) & np.isfinite(sy)
            if not worse.any():
                break
            step[worse] *= 0.5
            new_x[worse], new_y[worse] = px[worse] - step[worse] * sx[worse], py[worse] - step[worse] * sy[worse]
            nbx[worse], nby[worse] = polynomial(p, new_x[worse], new_y[worse])
            new_err[worse] = np.hypot(nbx[worse] - tx[worse], nby[worse] - ty[worse])
        better = new_err < old
        moved = active[better]
        ax[moved], ay[moved], bx[moved], by[moved], err[moved] = (new_x[better], new_y[better], nbx[better],
                                                                  nby[better], new_err[better])
        # Converged, or stuck (no step reduces the error): both leave the loop.
        active = moved[~(err[moved] <= tolerance[moved])]
    converged = err <= tolerance
    return ax.reshape(shape), ay.reshape(shape), converged.reshape(shape)


def distort_parts(p, rescaled: bool, x, y):
    """Ideal normalised (x, y) arrays to distorted (x_d, y_d), and where that exists (`ok`); NaN elsewhere."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    Md, _, _, Mi_inv = _frames(p, rescaled)
    wx = Mi_inv[0, 0] * x + Mi_inv[0, 1] * y
    wy = Mi_inv[1, 0] * x + Mi_inv[1, 1] * y
    with np.errstate(invalid="ignore", over="ignore"):
        ax, ay, converged = _invert_polynomial(p, wx, wy)
        ok = converged & _unfolded(p, ax, ay)
    ax, ay = np.where(ok, ax, np.nan), np.where(ok, ay, np.nan)
    return Md[0, 0] * ax + Md[0, 1] * ay, Md[1, 0] * ax + Md[1, 1] * ay, ok


def distort_parts_derivatives(p, rescaled: bool, x, y, wanted=range(len(COEFFICIENTS))):
    """`distort_parts` with its derivatives.

    Args:
        p: the (13,) coefficients (COEFFICIENTS); rescaled: the variant; x, y: ideal normalised arrays.
        wanted: indices into COEFFICIENTS whose derivatives are wanted.
    Returns:
        (x_d, y_d); ((dxd/dx, dxd/dy), (dyd/dx, dyd/dy)); and for each COEFFICIENTS index the pair
        (dxd/dc, dyd/dc), or None where not wanted (the squeeze's pair is the lens's alone: the camera
        adds fx = fy / squeeze, core/lens/camera_model.py). NaN where there is no image.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    M, _, _, Mi_inv = _frames(p, rescaled)  # x_d = M a, a = A^-1(w), w = Mi_inv (x, y)
    wx = Mi_inv[0, 0] * x + Mi_inv[0, 1] * y
    wy = Mi_inv[1, 0] * x + Mi_inv[1, 1] * y
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        ax, ay, converged = _invert_polynomial(p, wx, wy)
        ok = converged & _unfolded(p, ax, ay)
        ax, ay = np.where(ok, ax, np.nan), np.where(ok, ay, np.nan)
        (j00, j01), (j10, j11) = polynomial_jacobian(p, ax, ay)
        det = j00 * j11 - j01 * j10
        # J^-1 = [[j11, -j01], [-j10, j00]] / det
        i00, i01, i10, i11 = j11 / det, -j01 / det, -j10 / det, j00 / det

    def through(vx, vy):
        """M J^-1 v: how x_d moves when A(a) = w must hold with w moved by v (or A by -v)."""
        tx = i00 * vx + i01 * vy
        ty = i10 * vx + i11 * vy
        return M[0, 0] * tx + M[0, 1] * ty, M[1, 0] * tx + M[1, 1] * ty

    xd = M[0, 0] * ax + M[0, 1] * ay
    yd = M[1, 0] * ax + M[1, 1] * ay
    # d x_d / d (x, y) = M J^-1 Mi^-1
    c0 = through(Mi_inv[0, 0], Mi_inv[1, 0])
    c1 = through(Mi_inv[0, 1], Mi_inv[1, 1])
    d_xy = ((c0[0], c1[0]), (c0[1], c1[1]))
    wanted = set(wanted)
    d_coef: list = [None] * len(COEFFICIENTS)
    if wanted & set(range(len(POLYNOMIAL))):
        terms = polynomial_coefficient_terms(ax, ay)
        for k in wanted & set(range(len(POLYNOMIAL))):
            tx, ty = through(*terms[k])
            d_coef[k] = (-tx, -ty)
    cos, sin = _rotation(p)
    sq = squeeze_of(p, rescaled)
    if ROTATION in wanted:
        # R = [[c, s], [-s, c]] with the angle's sign turned: dR/dangle = [[-s, c], [-c, -s]] * d angle.
        k = np.pi / 180.0
        dR = np.array([[-sin, cos], [-cos, -sin]]) * k
        dM = np.diag([sq, 1.0]) @ dR  # d (P R)
        dM_inv = np.diag([1.0 / sq, 1.0]) @ dR.T  # d (P^-1 R^T)
        vx = dM_inv[0, 0] * x + dM_inv[0, 1] * y
        vy = dM_inv[1, 0] * x + dM_inv[1, 1] * y
        tx, ty = through(vx, vy)
        d_coef[ROTATION] = (dM[0, 0] * ax + dM[0, 1] * ay + tx, dM[1, 0] * ax + dM[1, 1] * ay + ty)
    if wanted & {SQUEEZE, RESCALE}:
        R = np.array([[cos, sin], [-sin, cos]])
        dM = np.diag([1.0, 0.0]) @ R  # d (P R) / d s
        dM_inv = np.diag([-1.0 / (sq * sq), 0.0]) @ R.T  # d (P^-1 R^T) / d s
        vx = dM_inv[0, 0] * x + dM_inv[0, 1] * y
        vy = dM_inv[1, 0] * x + dM_inv[1, 1] * y
        tx, ty = through(vx, vy)
        ds = (dM[0, 0] * ax + dM[0, 1] * ay + tx, dM[1, 0] * ax + dM[1, 1] * ay + ty)
        # s = squeeze * rescale (rescale 1 outside the rescaled variant)
        rescale = float(p[RESCALE]) if rescaled else 1.0
        if SQUEEZE in wanted:
            d_coef[SQUEEZE] = (ds[0] * rescale, ds[1] * rescale)
        if RESCALE in wanted and rescaled:
            d_coef[RESCALE] = (ds[0] * float(p[SQUEEZE]), ds[1] * float(p[SQUEEZE]))
    return (xd, yd), d_xy, tuple(d_coef)


def to_dn(p, scale: float) -> np.ndarray:
    """The polynomial's coefficients in 3DE's diagonally normalised coordinates (ours / scale^degree);
    `scale` = focal / r_fb (core/tools/tde.py). The other values are the same in both."""
    out = np.array(p, dtype=float, copy=True)
    for k, name in enumerate(POLYNOMIAL):
        out[k] = p[k] / scale ** DEGREE[name]
    return out


def from_dn(p_dn, scale: float) -> np.ndarray:
    """The inverse of `to_dn`."""
    out = np.array(p_dn, dtype=float, copy=True)
    for k, name in enumerate(POLYNOMIAL):
        out[k] = p_dn[k] * scale ** DEGREE[name]
    return out


#: How far fy / fx may stray from the squeeze in a file before it is refused (rounding in a text file).
SQUEEZE_MATCH = 1e-9


def check_squeeze(K, distortion: dict, where: str) -> None:
    """An InputError unless the squeeze is a positive number and the camera's fy / fx (module docstring)."""
    squeeze = distortion.get("squeeze", IDENTITY["squeeze"])
    if not (isinstance(squeeze, (int, float)) and math.isfinite(squeeze) and squeeze > 0):
        raise InputError(f"{where}: an anamorphic lens's squeeze must be a positive number, not {squeeze!r}")
    rescale = distortion.get("rescale", IDENTITY["rescale"])
    if not (isinstance(rescale, (int, float)) and math.isfinite(rescale) and rescale > 0):
        raise InputError(f"{where}: an anamorphic lens's rescale must be a positive number, not {rescale!r}")
    aspect = float(K[1][1]) / float(K[0][0])
    if abs(aspect / squeeze - 1.0) > SQUEEZE_MATCH:
        raise InputError(f"{where}: the anamorphic squeeze {squeeze:.10g} is not the camera's pixel aspect "
                         f"fy / fx = {aspect:.10g}; they are one number (fx = fy / squeeze)")
