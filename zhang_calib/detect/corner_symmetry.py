"""Chessboard corners placed by point symmetry, with each corner's precision.

Around a chessboard corner the picture is point-symmetric: seen from the corner, the picture at +d
is the picture at -d (the two dark squares face each other, and so do the light ones). This holds
under any local affine view of the board, and it is kept by everything that spreads light
symmetrically: lens blur and defocus, the bloom of over-exposed paper into the dark squares, the
camera's pixel filter. A fisheye's compression, which shrinks the squares towards the edge of the
frame, changes the picture only to second order across the small window used. So each corner is
the point c that minimises, over a Gaussian-weighted disc of offsets d,

    r(d) = I(c + d) - I(c - d) - (g . d) (I(c + d) + I(c - d)) - 2 h . d

where g and h absorb a light gradient across the corner (a multiplicative and an additive one:
either alone would break the symmetry and pull c). It is solved by Gauss-Newton on a copy blurred by
PRE_BLUR_SIGMA (which makes bicubic interpolation between pixels exact enough for 0.01 px), from the
corner cornerSubPix found.

The fit also says how well it placed the corner: its covariance is the usual least-squares
sigma_r^2 (J^T W J)^-1 J^T W^2 J (J^T W J)^-1, with sigma_r^2 from the fit's own residuals, scaled
by the number of pixels one noise sample is spread over by the pre-blur (neighbouring samples of a
blurred picture are not independent). Blur, low contrast, noise and an imperfect symmetry (a corner
on a bent or strongly distorted board) all raise it. docs/detection.md shows both measured.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import cv2
import numpy as np

#: Gaussian blur (px) of the picture the fit reads: bicubic interpolation of a picture this smooth is
#: accurate to far below the corners' precision, so sharp edges do not lock corners to pixel centres.
PRE_BLUR_SIGMA = 1.0
#: The window's radius as a share of the local square side: far enough out to use the four edges,
#: well inside the neighbouring corners (docs/detection.md, "Refinement", measured 0.3-0.7).
WINDOW_SHARE = 0.5
#: Smallest and largest window radius, px.
MIN_RADIUS, MAX_RADIUS = 3.0, 30.0
ITERATIONS = 12
#: A step under this (px) ends the iterations. Gauss-Newton converges fast here, each step under a
#: hundredth of the one before (about 0.05, 5e-4, then 2e-6 px from cornerSubPix's corner), so the
#: step that would follow one under 1e-3 px is of a few 1e-6 px: ending there saves an evaluation in
#: three, and moved corners by at most 6e-6 px (bench/auto_speed.py's photos) and 4e-5 px (the sample
#: photos) from a 1e-4 px stop.
STEP_TOLERANCE = 1e-3
#: A fit that moves the corner further than this share of the window radius from where cornerSubPix
#: put it has found something else (a neighbouring corner, a marker): the corner keeps the start.
MAX_MOVE_SHARE = 0.3
#: Rounds of refitting failed corners from their placed neighbours (`refine_grid`).
NEIGHBOUR_ROUNDS = 3


@dataclass
class SymmetryFit:
    """Attributes:
        points: (N, 2) corners, px: the symmetric centre where the fit succeeded, else the start.
        std_px: (N,) one standard deviation of each corner, per coordinate, px (NaN where it failed).
        fitted: (N,) True where the fit succeeded.
        rms: (N,) RMS of the fit's residual, grey levels of the pre-blurred picture.
    """

    points: np.ndarray
    std_px: np.ndarray
    fitted: np.ndarray
    rms: np.ndarray


@functools.lru_cache(maxsize=64)
def _offsets(radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Half of a disc of integer offsets (d and -d give the same equation), and their Gaussian weights
    (cached: every photo asks for the same few radii; the arrays are read, never written)."""
    r = int(np.ceil(radius))
    dy, dx = np.mgrid[-r:r + 1, -r:r + 1]
    d = np.column_stack([dx.ravel(), dy.ravel()]).astype(np.float64)
    half = (d[:, 1] > 0) | ((d[:, 1] == 0) & (d[:, 0] > 0))
    d = d[half & (np.hypot(d[:, 0], d[:, 1]) <= radius)]
    weights = np.exp(-0.5 * (np.hypot(d[:, 0], d[:, 1]) / (0.5 * radius)) ** 2)
    d.setflags(write=False)
    weights.setflags(write=False)
    return d, weights


def _window_weights(d: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """(N, M) each corner's Gaussian weight of every offset of `_offsets(radii.max())`: `_offsets`'s
    weight within the corner's own radius, zero past it (so one set of offsets serves every radius)."""
    distance = np.hypot(d[:, 0], d[:, 1])[None, :]
    each, which = np.unique(np.asarray(radii, float), return_inverse=True)  # a few radii among many corners
    each = each[:, None]
    return np.where(distance <= each, np.exp(-0.5 * (distance / (0.5 * each)) ** 2), 0.0)[which.ravel()]


def _noise_spread(sigma: float) -> float:
    """How many pixels one pixel's noise reaches after the pre-blur: 1 / sum(kernel^2) in 2-D."""
    kernel = cv2.getGaussianKernel(2 * int(np.ceil(4 * sigma)) + 1, sigma).ravel()
    return float(1.0 / np.sum(kernel ** 2) ** 2)


#: Keys' cubic convolution (a = -0.5): the interpolation between pixels, exact for quadratics.
_KEYS_A = -0.5


def _keys_weights(f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N, 4) weights of the pixels at -1, 0, 1, 2 from floor(x) for x = floor(x) + f (0 <= f < 1), and
    of the interpolant's derivative. The pixels are 1 + f, f, 1 - f and 2 - f away: the outer two on
    the kernel's outer piece, the inner two on its inner piece."""
    a = _KEYS_A
    outer = np.stack([1 + f, 2 - f], axis=1)
    inner = np.stack([f, 1 - f], axis=1)
    far = ((a * outer - 5 * a) * outer + 8 * a) * outer - 4 * a
    near = ((a + 2) * inner - (a + 3)) * inner * inner + 1
    d_far = (3 * a * outer - 10 * a) * outer + 8 * a
    d_near = (3 * (a + 2) * inner - 2 * (a + 3)) * inner
    weights = np.stack([far[:, 0], near[:, 0], near[:, 1], far[:, 1]], axis=1)
    derivative = np.stack([d_far[:, 0], d_near[:, 0], -d_near[:, 1], -d_far[:, 1]], axis=1)
    return weights, derivative


def _interpolated(picture: np.ndarray, c: np.ndarray, r: int) -> np.ndarray:
    """(N, 3, S, S) float32, S = 2r + 1: the picture, its x and its y derivative by cubic interpolation
    at c + j for every integer offset |j| <= r, each indexed [r + j_y, r + j_x]. Every sample of one
    corner shares the fraction of c, so each corner needs one set of weights (and c - d sits on the
    same lattice): the 4 taps along x, then along y, each a multiply-add over whole arrays in place
    (no BLAS: its sums would depend on its thread count, and a pool's worker must place a corner
    exactly as this process does)."""
    base = np.floor(c).astype(int)
    f = c - base
    n, size, line = len(c), 2 * r + 1, 2 * r + 4
    windows = np.lib.stride_tricks.sliding_window_view(picture, (line, line))
    patch = windows[base[:, 1] - r - 1, base[:, 0] - r - 1]  # (N, L, L) float32
    weights, derivative = (v.astype(np.float32)[:, :, None, None] for v in _keys_weights(f.T.ravel()))
    (wx, wy), (dwx, dwy) = np.split(weights, 2), np.split(derivative, 2)
    x_value, x_slope, term = (np.empty((n, line, size), np.float32) for _ in range(3))
    np.multiply(patch[:, :, :size], wx[:, 0], out=x_value)
    np.multiply(patch[:, :, :size], dwx[:, 0], out=x_slope)
    for b in range(1, 4):
        x_value += np.multiply(patch[:, :, b:b + size], wx[:, b], out=term)
        x_slope += np.multiply(patch[:, :, b:b + size], dwx[:, b], out=term)
    out = np.empty((n, 3, size, size), np.float32)
    term = term[:, :size]
    for k, (block, weights) in enumerate(((x_value, wy), (x_slope, wy), (x_value, dwy))):
        np.multiply(block[:, :size], weights[:, 0], out=out[:, k])
        for a in range(1, 4):
            out[:, k] += np.multiply(block[:, a:a + size], weights[:, a], out=term)
    return out


@functools.lru_cache(maxsize=64)
def _sample_index(r: int) -> np.ndarray:
    """(6, M) flat indices into one corner's (3, S, S) samples of `_interpolated` (S = 2r + 1) for the
    offsets d of `_offsets(r)`: the value at c + d, at c - d, the x slope at c + d, at c - d, the y
    slope at c + d, at c - d (cached, read only)."""
    d, _ = _offsets(r)
    size = 2 * r + 1
    plus = (r + d[:, 1]).astype(int) * size + (r + d[:, 0]).astype(int)
    minus = (r - d[:, 1]).astype(int) * size + (r - d[:, 0]).astype(int)
    index = np.array([plus, minus, size * size + plus, size * size + minus,
                      2 * size * size + plus, 2 * size * size + minus])
    index.setflags(write=False)
    return index


#: A set of arrays costs about as much as this many more samples per corner (numpy's calls):
#: `_window_sizes` joins radii into one set where that is cheaper.
ARRAYS_COST = 5000


def _window_sizes(radii: np.ndarray) -> np.ndarray:
    """(N,) the radius each corner's samples are computed over: its own or a larger one shared with
    other radii, so that corners of a small radius do not pay for the largest one's window, nor every
    radius for a set of arrays of its own (fewest samples plus ARRAYS_COST a set, by dynamic
    programming over the sorted radii)."""
    each, which, count = np.unique(radii, return_inverse=True, return_counts=True)
    best = [0.0] + [np.inf] * len(each)  # best[j]: the cost of the radii below each[j]
    cut = [0] * (len(each) + 1)
    for j in range(1, len(each) + 1):
        for i in range(j):  # each[i:j] computed over each[j - 1]
            cost = best[i] + count[i:j].sum() * (2 * each[j - 1] + 4) ** 2 + ARRAYS_COST
            if cost < best[j]:
                best[j], cut[j] = cost, i
    size = np.empty(len(each))
    j = len(each)
    while j:
        size[cut[j]:j] = each[j - 1]
        j = cut[j]
    return size[which.ravel()]


def _fit_group(picture, start: np.ndarray, radii: np.ndarray):
    """Gauss-Newton for corners with whole-pixel window radii ``radii`` (N,), a few sets of arrays for
    them all (`_window_sizes`; offsets past a corner's radius weigh nothing): (points, covariance
    (N, 2, 2), ok, rms). The corners of one radius iterate until all their steps are small, as if
    fitted on their own."""
    radii = np.asarray(radii, float)
    r_int = int(np.ceil(radii.max()))
    n = len(start)
    c = start.astype(np.float64).copy()
    photometric = np.zeros((n, 4))  # (g_x, g_y, h_x, h_y)
    ok = np.ones(n, bool)
    # The sets of arrays: the corners computed over one window radius, its offsets and their weights.
    sizes = _window_sizes(radii)
    sets = []
    for size in np.unique(sizes):
        members = np.flatnonzero(sizes == size)
        d, _ = _offsets(int(size))
        sets.append((int(size), members, d, _window_weights(d, radii[members]), _sample_index(int(size))))
    which_set, row = np.empty(n, int), np.empty(n, int)
    for k, (_, members, _, _, _) in enumerate(sets):
        which_set[members], row[members] = k, np.arange(len(members))
    height, width = picture.shape
    # The samples of a corner at c reach floor(c) - r - 1 .. floor(c) + r + 2 (its window and cubic
    # interpolation's support), so c must lie in [limit, size - limit - 1) on both axes. The picture
    # is padded so the largest window can be read around every corner; what lies past a corner's own
    # window (the padding among it) weighs nothing.
    limit = np.ceil(radii) + 3
    pad = r_int + 3
    padded = cv2.copyMakeBorder(picture, pad, pad, pad, pad, cv2.BORDER_REPLICATE)
    holds = np.minimum(width, height) >= 2 * limit + 2  # some position in this picture holds the window
    # A corner that is, or steps, out of there is refused (the caller keeps its start); until the end
    # it is evaluated at the nearest position that holds the window, and never moved.
    low = np.minimum(limit, np.floor((min(width, height) - 2) / 2))[:, None]
    parked = np.clip(np.nan_to_num(start, nan=0.0), low,
                     np.maximum(np.stack([width - limit - 2, height - limit - 2], axis=1), low))
    ok &= holds
    groups = np.unique(radii, return_inverse=True)[1]
    active = np.ones(n, bool)  # corners whose radius's group still iterates

    def equations(idx, r, d, index):
        """(len(idx), 7, m): the Jacobian's 6 rows, then the residuals, of the corners idx over the
        offsets d of window radius r, each row over the window contiguous (so one product gives
        J^T W J, J^T W r and r^T W r)."""
        ci, lim = c[idx], limit[idx, None]
        inside = np.all((ci >= lim) & (ci < [width, height] - lim - 1), axis=1)
        ci[~inside] = parked[idx][~inside]
        c[idx] = ci
        ok[idx[~inside]] = False
        samples = np.take(_interpolated(padded, ci + pad, r).reshape(len(idx), -1), index, axis=1)
        Ip, Im, sxp, sxm, syp, sym = (samples[:, k] for k in range(6))
        dx, dy = d[:, 0][None], d[:, 1][None]
        p = photometric[idx]
        gd = p[:, :1] * dx + p[:, 1:2] * dy
        hd = p[:, 2:3] * dx + p[:, 3:4] * dy
        total = Ip + Im
        J = np.empty((len(idx), 7, len(d)))
        # Each row formed in its place (the same arithmetic as writing out the formulas, without their
        # temporaries): J0 = sxp (1 - gd) - sxm (1 + gd), J2 = -dx total, J6 = Ip - Im - gd total - 2 hd.
        below, above = 1 - gd, 1 + gd
        for k, (plus, minus) in enumerate(((sxp, sxm), (syp, sym))):
            np.multiply(plus, below, out=J[:, k])
            J[:, k] -= minus * above
        np.multiply(-dx, total, out=J[:, 2])
        np.multiply(-dy, total, out=J[:, 3])
        J[:, 4] = -2 * dx
        J[:, 5] = -2 * dy
        np.subtract(Ip - Im, gd * total, out=J[:, 6])  # the residuals
        J[:, 6] -= 2 * hd
        return J

    # Each corner's normal equations where it was last evaluated: its covariance is taken there, less
    # than STEP_TOLERANCE from where it ends once it has converged. (J^T W J | J^T W r | r^T W r) in
    # one product; J^T W^2 J once a corner's evaluations are over.
    normal_last, spread_last = np.empty((n, 7, 7)), np.empty((n, 6, 6))
    for iteration in range(ITERATIONS):
        # Only the corners whose radius's group still iterates are evaluated and moved.
        evaluated = []
        for r, members, d, w, index in sets:
            idx = members[active[members]]
            if len(idx):
                J = equations(idx, r, d, index)
                Jw = J * w[row[idx], None, :]
                normal_last[idx] = Jw @ J.transpose(0, 2, 1)
                evaluated.append((idx, J, Jw, w))
        idx = np.concatenate([e[0] for e in evaluated])
        normal = normal_last[idx]
        A, b = normal[:, :6, :6], normal[:, :6, 6]
        scale = np.sqrt(np.maximum(np.diagonal(A, axis1=1, axis2=2), 1e-30))
        An = A / (scale[:, :, None] * scale[:, None, :]) + 1e-9 * np.eye(6)
        step = -np.linalg.solve(An, (b / scale)[..., None])[..., 0] / scale
        step[~ok[idx]] = 0.0
        c[idx] += step[:, :2]
        photometric[idx] += step[:, 2:]
        small = np.ones(n, bool)
        small[idx] = np.hypot(step[:, 0], step[:, 1]) < STEP_TOLERANCE
        unfinished = np.bincount(groups, weights=~small) > 0
        active &= unfinished[groups]
        for idx, J, Jw, w in evaluated:
            last = ~active[idx] if iteration < ITERATIONS - 1 else np.ones(len(idx), bool)
            if last.all():  # as a rule every corner of the set: no copies of its arrays
                spread_last[idx] = (Jw[:, :6] * w[row[idx], None, :]) @ J[:, :6].transpose(0, 2, 1)
            elif last.any():
                spread_last[idx[last]] = (Jw[last, :6] * w[row[idx[last]], None, :]) @ J[last, :6].transpose(0, 2, 1)
        if not active.any():
            break
    inside = np.all((c >= limit[:, None]) & (c < [width, height] - limit[:, None] - 1), axis=1)
    ok &= inside  # a last step out of the picture
    A, B, wrr = normal_last[:, :6, :6], spread_last, normal_last[:, 6, 6]
    w_sum, w2_sum = np.empty(n), np.empty(n)
    for _, members, _, w, _ in sets:
        w_sum[members], w2_sum[members] = w.sum(axis=1), np.sum(w ** 2, axis=1)
    n_eff = w_sum ** 2 / w2_sum
    s2 = wrr / (w_sum * np.maximum(1.0 - 6.0 / n_eff, 0.1))
    with np.errstate(all="ignore"):
        A_inv = np.linalg.pinv(A)
        cov = (A_inv @ B @ A_inv)[:, :2, :2] * (s2 * _noise_spread(PRE_BLUR_SIGMA))[:, None, None]
    rms = np.where(holds, np.sqrt(np.maximum(wrr, 0.0) / w_sum), np.nan)
    moved = np.hypot(*(c - start).T)
    ok &= np.all(np.isfinite(c), axis=1) & (moved <= MAX_MOVE_SHARE * radii) & np.all(np.isfinite(cov), axis=(1, 2))
    return c, cov, ok, rms


def window_radii(points: np.ndarray, square_px: np.ndarray) -> np.ndarray:
    """(N,) window radius per corner, px, from its local square side (px)."""
    return np.clip(WINDOW_SHARE * np.asarray(square_px, float), MIN_RADIUS, MAX_RADIUS)


def local_square_px(grid: np.ndarray) -> np.ndarray:
    """(rows * cols,) each corner's shortest distance to a grid neighbour, px: its local square side,
    which shrinks towards a fisheye's edge and on the far side of a tilted board. grid: (rows, cols, 2)."""
    rows, cols = grid.shape[:2]
    best = np.full((rows, cols), np.inf)
    for axis in (0, 1):
        step = np.linalg.norm(np.diff(grid, axis=axis), axis=2)
        if axis == 0:
            best[1:] = np.minimum(best[1:], step)
            best[:-1] = np.minimum(best[:-1], step)
        else:
            best[:, 1:] = np.minimum(best[:, 1:], step)
            best[:, :-1] = np.minimum(best[:, :-1], step)
    return best.reshape(-1)


def refine_symmetric(gray: np.ndarray, points: np.ndarray, radii: np.ndarray) -> SymmetryFit:
    """Place every corner at its picture's centre of point symmetry.

    Args:
        gray: (H, W) uint8, the full picture.
        points: (N, 2) starting corners, px (cornerSubPix's).
        radii: (N,) window radius per corner, px (`window_radii`).
    Returns:
        a SymmetryFit; a corner whose fit fails keeps its start, with std NaN.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    height, width = gray.shape[:2]
    # A corner near the picture's edge gets the largest window the picture holds around it (the
    # window and interpolation reach r + 3 px from the corner, _fit_group); one closer than
    # MIN_RADIUS + 4 px is refused by _fit_group and keeps its start.
    edge = np.minimum(pts.min(axis=1), np.min([width - 1 - pts[:, 0], height - 1 - pts[:, 1]], axis=0))
    radii = np.minimum(np.asarray(radii, dtype=float).reshape(-1), np.floor(np.nan_to_num(edge, nan=0.0)) - 4)
    pad = int(np.ceil(max(radii.max(), MIN_RADIUS))) + 6
    x0, y0 = (max(int(np.floor(v)) - pad, 0) for v in pts.min(axis=0))
    x1 = min(int(np.ceil(pts[:, 0].max())) + pad + 1, width)
    y1 = min(int(np.ceil(pts[:, 1].max())) + pad + 1, height)
    picture = cv2.GaussianBlur(gray[y0:y1, x0:x1].astype(np.float32), (0, 0), PRE_BLUR_SIGMA)
    local = pts - [x0, y0]
    out = pts.copy()
    std = np.full(len(pts), np.nan)
    fitted = np.zeros(len(pts), bool)
    # Each corner's window has a whole-pixel radius; all are fitted in one set of arrays.
    rounded = np.maximum(np.round(radii), MIN_RADIUS)
    c, cov, ok, rms = _fit_group(picture, local, rounded)
    out[ok] = c[ok] + [x0, y0]
    std[ok] = np.sqrt(np.maximum(np.trace(cov[ok], axis1=1, axis2=2), 0.0) / 2)
    fitted[ok] = True
    return SymmetryFit(out, std, fitted, rms)


def predicted_from_neighbours(grid: np.ndarray, good: np.ndarray) -> np.ndarray:
    """(rows, cols, 2) where each corner should be by its well-placed grid neighbours: the mean of the
    midpoints of opposite neighbour pairs and of the lines through two neighbours on one side (NaN where
    no pair is there). grid: (rows, cols, 2) px; good: (rows, cols) bool."""
    rows, cols = grid.shape[:2]
    g = np.where(good[..., None], grid, np.nan)
    padded = np.full((rows + 4, cols + 4, 2), np.nan)
    padded[2:-2, 2:-2] = g

    def at(di, dj):
        return padded[2 + di:2 + di + rows, 2 + dj:2 + dj + cols]

    guesses = []
    for di, dj in ((0, 1), (1, 0)):
        guesses.append((at(-di, -dj) + at(di, dj)) / 2)
        guesses.append(2 * at(di, dj) - at(2 * di, 2 * dj))
        guesses.append(2 * at(-di, -dj) - at(-2 * di, -2 * dj))
    stack = np.stack(guesses)
    seen = np.isfinite(stack[..., 0])
    with np.errstate(all="ignore"):
        return np.where(seen.any(axis=0)[..., None], np.nansum(np.where(seen[..., None], stack, 0), axis=0)
                        / seen.sum(axis=0)[..., None], np.nan)


def refine_grid(gray: np.ndarray, points: np.ndarray, rows: int, cols: int) -> SymmetryFit:
    """`refine_symmetric` for a whole chessboard grid (points in row-major order): corners the fit
    could not place from their start (a detector's corner several pixels off, on a blurred photo) are
    fitted once more from where their placed neighbours say they are."""
    points = np.asarray(points, float).reshape(-1, 2)
    radii = window_radii(points, local_square_px(points.reshape(rows, cols, 2)))
    fit = refine_symmetric(gray, points, radii)
    for _ in range(NEIGHBOUR_ROUNDS):  # a corner placed this round can place its neighbour the next
        failed = np.flatnonzero(~fit.fitted)
        if not len(failed) or fit.fitted.sum() < 4:
            break
        guess = predicted_from_neighbours(fit.points.reshape(rows, cols, 2), fit.fitted.reshape(rows, cols))
        guess = guess.reshape(-1, 2)[failed]
        usable = np.all(np.isfinite(guess), axis=1)
        if not usable.any():
            break
        again = refine_symmetric(gray, guess[usable], radii[failed[usable]])
        take = failed[usable][again.fitted]
        if not len(take):
            break
        fit.points[take] = again.points[again.fitted]
        fit.std_px[take] = again.std_px[again.fitted]
        fit.fitted[take] = True
        fit.rms[take] = again.rms[again.fitted]
    return fit
