"""Sub-pixel circle centres: ellipses fitted to sub-pixel edge points, then the projected centre.

A calibration needs the image of each circle's *centre*: the point the camera model projects the
board point to. Under perspective that is not the centre of the circle's image, an ellipse: the
nearer half of a tilted circle looks larger, so the ellipse's centre lies off the projected centre,
towards the nearer side, by up to a few tenths of a pixel for large circles seen at a steep angle
(Heikkila, "Geometric camera calibration using circular control points", PAMI 2000). OpenCV's blob
detector reports about the ellipse's centre.

Per circle (docs/detection.md, "Circle grids"):

1. **Edge points.** RAYS rays are cast from the circle's centre *on the board* out to half the
   distance to the nearest other circle, and carried into the image by the board-to-image homography
   of the detector's centres; a homography maps lines to lines, so each ray is a straight image line
   through the approximate centre, however steep the view. Along each ray the picture is sampled
   every quarter pixel (bilinear). The edge is where the ray first rises halfway from the circle's
   dark core to the ray's own light surround (so light falling off across the sheet does no harm);
   the points at the other LEVELS are the crossings of those levels nearest to it.
2. **Ellipses.** At each level a conic is fitted to the edge points (normalised algebraic least
   squares), once more without the points farther than 3 robust deviations from it.
3. **Projected centre.** The centre of a circle is the pole of the line at infinity with respect to
   the circle; a homography keeps poles and polars, so the projected centre is the pole of the
   board's vanishing line, l = H^-T (0, 0, 1), with respect to the image ellipse C: x = C^-1 l. With
   no perspective this is the ellipse's centre. The levels' poles are averaged. An error in H (from
   the detector's centres, or lens distortion, which no homography holds) moves l, and so x, only by
   a small fraction of the correction itself.

A symmetric blur moves the edge points of opposite sides of an ellipse inwards alike and leaves its
centre; blur that differs across one circle (depth of field at a steep angle, close up) does not,
and no edge or threshold method undoes that. A circle whose rays do not cross an edge, whose fit is
poor at any level, or whose centre would move implausibly far keeps the centre it came with. Pixel
coordinates follow docs/conventions.md (pixel centres at integers).
"""
from __future__ import annotations

import cv2
import numpy as np

#: rays per circle: enough edge points for a conic fit to average pixel noise, few enough to be cheap.
RAYS = 128
#: samples per pixel of image length along each ray.
SAMPLES_PER_PX = 4
#: where between a ray's dark and light levels its edge points are taken. One ellipse is fitted at each
#: level and their centres averaged, as OpenCV's blob detector averages over thresholds. On the
#: 640 x 512 test renders these five levels, against the halfway level alone, took the mean error
#: from 0.0150 to 0.0133 px and the largest from 0.089 to 0.059 px; levels 0.4-0.6 gained a quarter as much.
LEVELS = (0.25, 0.375, 0.5, 0.625, 0.75)
#: rays that must cross an edge for the circle to be refined.
MIN_RAY_FRACTION = 0.75
#: the largest RMS distance of the edge points from the fitted ellipse for the fit to count: 0.25 px
#: plus 1 % of the radius. Printed edges are rough: on phone photos of a printed sheet, circles of
#: 60-95 px radius fit to 0.3-0.7 px RMS; rendered circles to under 0.1 px.
MAX_FIT_RMS_PX = 0.25
MAX_FIT_RMS_FRACTION = 0.01
#: a refined centre may move at most this fraction of the circle's image radius, plus MAX_SHIFT_PX.
MAX_SHIFT_FRACTION = 0.25
MAX_SHIFT_PX = 1.0


def _nearest_board_distance(board: np.ndarray) -> np.ndarray:
    """(N,) distance from each board point to its nearest neighbour."""
    d = np.linalg.norm(board[:, None, :] - board[None, :, :], axis=2)
    np.fill_diagonal(d, np.inf)
    return d.min(axis=1)


def _apply_h(H: np.ndarray, points: np.ndarray) -> np.ndarray:
    flat = points.reshape(-1, 2)
    p = flat @ H[:2, :2].T + H[:2, 2]
    w = flat @ H[2, :2] + H[2, 2]
    return (p / w[:, None]).reshape(points.shape)


def _fit_conic(points: np.ndarray) -> np.ndarray | None:
    """(3, 3) symmetric conic matrix of the least-squares ellipse through (M, 2) points, or None."""
    centre = points.mean(axis=0)
    scale = np.sqrt(2.0) / max(np.linalg.norm(points - centre, axis=1).mean(), 1e-12)
    x, y = ((points - centre) * scale).T
    design = np.column_stack([x * x, x * y, y * y, x, y, np.ones_like(x)])
    _, _, vt = np.linalg.svd(design, full_matrices=False)
    a, b, c, d, e, f = vt[-1]
    if b * b - 4 * a * c >= 0:
        return None  # not an ellipse
    conic = np.array([[a, b / 2, d / 2], [b / 2, c, e / 2], [d / 2, e / 2, f]])
    # Back to pixels: x_n = T x, so x^T (T^T C_n T) x = 0.
    T = np.array([[scale, 0, -scale * centre[0]], [0, scale, -scale * centre[1]], [0, 0, 1.0]])
    return T.T @ conic @ T


def _conic_distances(conic: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Sampson's first-order distance of each point from the conic, pixels."""
    p = np.column_stack([points, np.ones(len(points))])
    value = np.einsum("ni,ij,nj->n", p, conic, p)
    gradient = 2 * p @ conic[:, :2]
    return np.abs(value) / np.maximum(np.linalg.norm(gradient, axis=1), 1e-12)


def _profiles(gray: np.ndarray, H: np.ndarray, centre_board: np.ndarray, reach: float):
    """The picture along RAYS rays from one circle's centre: (samples (R, S, 2) pixels, values (R, S),
    inside (R,) bool: the whole ray lies in the picture)."""
    angles = np.arange(RAYS) * (2 * np.pi / RAYS)
    directions = np.column_stack([np.cos(angles), np.sin(angles)])
    ends = _apply_h(H, centre_board + reach * directions)
    origin = _apply_h(H, centre_board[None])[0]
    length_px = float(np.linalg.norm(ends - origin, axis=1).max())
    count = int(np.clip(np.ceil(length_px * SAMPLES_PER_PX), 8, 4000))
    t = np.linspace(0.0, 1.0, count)
    board_samples = centre_board + reach * t[None, :, None] * directions[:, None, :]
    samples = _apply_h(H, board_samples).astype(np.float32)
    height, width = gray.shape
    inside = ((samples[..., 0] >= 0) & (samples[..., 0] <= width - 1)
              & (samples[..., 1] >= 0) & (samples[..., 1] <= height - 1)).all(axis=1)
    values = cv2.remap(gray, samples[..., 0], samples[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return samples, values, inside


def _crossings(samples: np.ndarray, values: np.ndarray, inside: np.ndarray) -> list[np.ndarray]:
    """Per level in LEVELS, where each ray crosses that fraction of the way from the circle's dark
    core to the ray's own light surround, at the circle's edge: (M, 2) pixels, M <= RAYS (rays
    without contrast give none).

    The edge is where a ray first rises halfway; the other levels are the crossings nearest to it
    (the last one before it below half, the first one after it above), so a speck in the ink or on
    the paper away from the edge is never taken for the edge.
    """
    count = values.shape[1]
    dark = float(np.median(values[:, : max(2, count // 7)]))
    # Each ray's light level, from its outer end, smoothed over its neighbours against noise.
    outer = np.median(values[:, -max(2, count // 7):], axis=1)
    light = np.median(np.stack([np.roll(outer, k) for k in (-2, -1, 0, 1, 2)]), axis=0)
    rays = np.arange(len(values))
    half = values >= (0.5 * (dark + light))[:, None]
    edge = np.argmax(half, axis=1)
    usable = inside & (light - dark >= 10) & (edge > 0) & half[rays, edge]
    index = np.arange(count)[None, :]
    out = []
    for fraction in LEVELS:
        level = dark + fraction * (light - dark)
        if fraction <= 0.5:
            below = (values < level[:, None]) & (index < edge[:, None])
            after = count - np.argmax(below[:, ::-1], axis=1)  # the sample after the last one below
            valid = usable & below.any(axis=1)
        else:
            above = (values >= level[:, None]) & (index >= edge[:, None])
            after = np.argmax(above, axis=1)
            valid = usable & above.any(axis=1)
        r, j = rays[valid], after[valid]
        v0, v1 = values[r, j - 1], values[r, j]
        step = ((level[r] - v0) / np.maximum(v1 - v0, 1e-6))[:, None]
        out.append(samples[r, j - 1] + step * (samples[r, j] - samples[r, j - 1]))
    return out


def _ellipse(points: np.ndarray) -> np.ndarray | None:
    """The conic fitted to edge points, refitted without the points more than 3 robust deviations
    off; None when too few points or a poor fit."""
    if len(points) < MIN_RAY_FRACTION * RAYS:
        return None
    conic = _fit_conic(points)
    if conic is None:
        return None
    distances = _conic_distances(conic, points)
    keep = distances <= 3 * 1.4826 * np.median(distances) + 1e-3
    if not keep.all():
        if keep.sum() < 0.8 * MIN_RAY_FRACTION * RAYS:
            return None
        points = points[keep]
        conic = _fit_conic(points)
        if conic is None:
            return None
        distances = _conic_distances(conic, points)
    radius = float(np.sqrt(np.mean(np.sum((points - points.mean(axis=0)) ** 2, axis=1))))
    if np.sqrt(np.mean(distances ** 2)) > MAX_FIT_RMS_PX + MAX_FIT_RMS_FRACTION * radius:
        return None
    return conic


def _pole(conic: np.ndarray, line: np.ndarray) -> np.ndarray | None:
    x = np.linalg.solve(conic, line)
    if abs(x[2]) < 1e-12 or not np.all(np.isfinite(x)):
        return None
    return x[:2] / x[2]


def circle_centre(picture: np.ndarray, H: np.ndarray, centre_board: np.ndarray, reach: float,
                  line: np.ndarray) -> tuple[np.ndarray, float] | None:
    """One circle's centre: the mean over LEVELS of the pole of `line` with respect to the ellipse
    fitted at that level, and the circle's image radius (pixels); None when any level fails."""
    centres, radius = [], 0.0
    for points in _crossings(*_profiles(picture, H, centre_board, reach)):
        conic = _ellipse(points)
        centre = None if conic is None else _pole(conic, line)
        if centre is None:
            return None
        centres.append(centre)
        radius = max(radius, float(np.sqrt(np.mean(np.sum((points - points.mean(axis=0)) ** 2, axis=1)))))
    return np.mean(centres, axis=0), radius


def refine_circle_centres(gray: np.ndarray, centres: np.ndarray, board: np.ndarray,
                          projected: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Sub-pixel centres of a detected circle grid (module docstring).

    Args:
        gray: (H, W) uint8 or float picture, full resolution, dark circles on a light sheet.
        centres: (N, 2) pixels, the detector's centres, point k at board point ``board[k]``.
        board: (N, 2) board coordinates (any unit) of the circle centres.
        projected: report the projected circle centres (True) or the ellipses' centres (False).
    Returns:
        centres (N, 2) float64 pixels, and refined (N,) bool: False where a centre was kept as it came.
    """
    centres = np.asarray(centres, dtype=np.float64).reshape(-1, 2)
    board = np.asarray(board, dtype=np.float64).reshape(-1, 2)
    out, refined = centres.copy(), np.zeros(len(centres), bool)
    H, _ = cv2.findHomography(board, centres, 0)
    if H is None:
        return out, refined
    picture = gray.astype(np.float32)
    reach = 0.5 * _nearest_board_distance(board)
    line = np.linalg.inv(H).T @ np.array([0.0, 0.0, 1.0]) if projected else np.array([0.0, 0.0, 1.0])
    for k in range(len(centres)):
        # The rays start where H puts the board centre: the blob centre, up to the homography's fit.
        result = circle_centre(picture, H, board[k], reach[k], line)
        if result is None:
            continue
        centre, radius = result
        if np.linalg.norm(centre - centres[k]) > MAX_SHIFT_FRACTION * radius + MAX_SHIFT_PX:
            continue
        out[k], refined[k] = centre, True
    return out, refined
