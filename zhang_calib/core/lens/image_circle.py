"""The image circle: the part of the frame the lens lights, estimated from the photos themselves.

A circular fisheye (and many full-frame ones, at the corners) draws a disc of picture in a black
frame. Outside that disc there is nothing to calibrate, to trust, to cover with the board, or to
undistort. Detection keeps a small grey thumbnail of every photo (`THUMBNAIL_SIDE` px on its long
side, area-averaged); `estimate` takes their per-pixel maximum over all photos, so anything any photo
lit counts as lit, and finds the disc's edge:

1. dark and bright: the 2nd and 90th percentiles of that maximum; a frame without a dark part, or
   with less than MIN_CONTRAST grey levels between the two, has no image circle (None).
2. lit: above a quarter of the way from dark to bright (the rim of a fisheye is dim), holes filled,
   the largest connected part kept.
3. its edge: the lit thumbnail pixels next to an unlit one, away from the frame's border (where the
   frame, not the lens, cuts the picture off); a circle is fitted to them by least squares (Kasa's
   algebraic fit), refitted once without the points beyond 3 median deviations.
4. accepted only if it is an edge, not a shading: the maximum just inside the circle is at least
   EDGE_CONTRAST of the contrast above the maximum just outside it (vignetting falls off over
   hundreds of pixels, an image circle within one thumbnail pixel), and the frame has pixels outside.

The fitted edge runs through the centres of the last lit thumbnail pixels, so it lies about half a
thumbnail pixel inside the true rim: never outside it. Pixels are OpenCV's integer centres.
"""
from __future__ import annotations

import numpy as np

#: The thumbnails' long side, pixels: on a 1200 px frame one thumbnail pixel is about 9 px.
THUMBNAIL_SIDE = 128
#: Fewer grey levels than this between the dark and the bright part: no image circle to find.
MIN_CONTRAST = 40.0
#: Where "lit" begins, as a share of the way from the dark level to the bright one.
LIT_LEVEL = 0.25
#: The maximum just inside the edge must exceed the maximum just outside by this share of the contrast.
EDGE_CONTRAST = 0.4
#: Fewer edge points than this fit no circle.
MIN_EDGE_POINTS = 16


def thumbnail_size(image_size: tuple[int, int]) -> tuple[int, int]:
    """(w, h) of a photo's thumbnail: THUMBNAIL_SIDE on the long side, at least 1 px on the short one."""
    w, h = (int(s) for s in image_size)
    scale = THUMBNAIL_SIDE / max(w, h)
    return max(1, int(round(w * scale))), max(1, int(round(h * scale)))


def _frame_from_thumbnail(points: np.ndarray, image_size, thumb_shape) -> np.ndarray:
    """(N, 2) thumbnail pixel centres to frame pixels (both OpenCV's integer centres)."""
    w, h = image_size
    th, tw = thumb_shape
    return np.column_stack([(points[:, 0] + 0.5) * w / tw - 0.5, (points[:, 1] + 0.5) * h / th - 0.5])


def _fit_circle(points: np.ndarray) -> tuple[float, float, float] | None:
    """(cx, cy, r) of the least-squares circle x^2 + y^2 + D x + E y + F = 0 through (N, 2) points."""
    A = np.column_stack([points, np.ones(len(points))])
    b = -(points ** 2).sum(axis=1)
    try:
        (D, E, F), *_ = np.linalg.lstsq(A, b, rcond=None)
    except np.linalg.LinAlgError:
        return None
    cx, cy = -D / 2, -E / 2
    r2 = cx * cx + cy * cy - F
    if not np.isfinite(r2) or r2 <= 0:
        return None
    return float(cx), float(cy), float(np.sqrt(r2))


def _runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(rows, starts, ends) of every horizontal run of True pixels of a 2-D mask, in raster order
    (a run covers columns start .. end - 1)."""
    h, w = mask.shape
    padded = np.zeros((h, w + 2), np.int8)
    padded[:, 1:-1] = mask
    change = np.diff(padded, axis=1)
    rows, starts = np.nonzero(change == 1)
    return rows, starts, np.nonzero(change == -1)[1]


def _components(mask: np.ndarray):
    """The 4-connected parts of a 2-D mask as runs (`_runs`), with each run's part: (rows, starts,
    ends, part of each run, how many parts), the parts numbered in the raster order of their first
    pixels (as scipy.ndimage.label numbers them). Union-find over the runs of neighbouring rows: a
    thumbnail has a few hundred runs."""
    rows, starts, ends = _runs(mask)
    parent = list(range(len(rows)))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    bounds = np.searchsorted(rows, np.arange(mask.shape[0] + 1)).tolist()
    s, e = starts.tolist(), ends.tolist()
    for y in range(1, mask.shape[0]):
        i, i_end, j, j_end = bounds[y - 1], bounds[y], bounds[y], bounds[y + 1]
        while i < i_end and j < j_end:
            if s[i] < e[j] and s[j] < e[i]:  # the runs share a column: one part
                a, b = root(i), root(j)
                if a != b:
                    parent[max(a, b)] = min(a, b)  # a part's root is its first run
            if e[i] < e[j]:
                i += 1
            else:
                j += 1
    roots = np.array([root(i) for i in range(len(rows))], int)
    first, part = np.unique(roots, return_inverse=True)
    return rows, starts, ends, part.reshape(-1), len(first)


def _paint(shape: tuple[int, int], rows: np.ndarray, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """A mask of the given runs."""
    marks = np.zeros((shape[0], shape[1] + 1), np.int32)
    np.add.at(marks, (rows, starts), 1)
    np.add.at(marks, (rows, ends), -1)
    return np.cumsum(marks, axis=1)[:, :-1] > 0


def _fill_holes(mask: np.ndarray) -> np.ndarray:
    """The mask with every unlit part that does not reach the border filled (4-connected, as
    scipy.ndimage.binary_fill_holes fills)."""
    h, w = mask.shape
    rows, starts, ends, part, count = _components(~mask)
    border = np.zeros(count, bool)
    border[part[(rows == 0) | (rows == h - 1) | (starts == 0) | (ends == w)]] = True
    hole = ~border[part]
    return mask | _paint(mask.shape, rows[hole], starts[hole], ends[hole])


def _lit_region(brightest: np.ndarray, level: float) -> np.ndarray:
    """The lit part: above level, holes filled, the largest 4-connected part (the first of equals)."""
    lit = _fill_holes(brightest > level)
    rows, starts, ends, part, count = _components(lit)
    if count > 1:
        keep = part == int(np.argmax(np.bincount(part, weights=ends - starts, minlength=count)))
        lit = _paint(lit.shape, rows[keep], starts[keep], ends[keep])
    return lit


def estimate(thumbnails: list[np.ndarray], image_size: tuple[int, int]) -> dict | None:
    """The image circle of a set of photos (module docstring), or None where the frame is lit edge to edge.

    Args:
        thumbnails: (h, w) grey thumbnails of the photos (`thumbnail_size`), any number; others are ignored.
        image_size: (W, H) of the photos, pixels.
    Returns:
        {"centre_px": [cx, cy], "radius_px": r, "from": "photos", "views": how many thumbnails} in
        frame pixels, or None.
    """
    shape = thumbnail_size(image_size)[::-1]
    usable = [np.asarray(t, float) for t in thumbnails if t is not None and np.shape(t) == shape]
    if not usable:
        return None
    brightest = np.max(usable, axis=0)
    dark, bright = np.percentile(brightest, [2, 90])
    contrast = bright - dark
    if contrast < MIN_CONTRAST:
        return None
    lit = _lit_region(brightest, dark + LIT_LEVEL * contrast)
    if lit.mean() > 0.995 or not lit.any():
        return None
    inner = lit.copy()
    inner[1:, :] &= lit[:-1, :]
    inner[:-1, :] &= lit[1:, :]
    inner[:, 1:] &= lit[:, :-1]
    inner[:, :-1] &= lit[:, 1:]
    edge = lit & ~inner
    edge[0, :] = edge[-1, :] = False  # the frame's border cuts the picture, not the lens
    edge[:, 0] = edge[:, -1] = False
    ys, xs = np.nonzero(edge)
    if len(xs) < MIN_EDGE_POINTS:
        return None
    points = _frame_from_thumbnail(np.column_stack([xs, ys]).astype(float), image_size, shape)
    circle = _fit_circle(points)
    if circle is None:
        return None
    cx, cy, r = circle
    off = np.abs(np.hypot(points[:, 0] - cx, points[:, 1] - cy) - r)
    keep = off <= 3 * 1.4826 * np.median(off) + 1e-9
    if keep.sum() >= MIN_EDGE_POINTS and not keep.all():
        circle = _fit_circle(points[keep]) or circle
        cx, cy, r = circle
    if not _is_an_edge(brightest, (cx, cy, r), image_size, contrast):
        return None
    w, h = image_size
    corners = np.array([[0, 0], [w - 1, 0], [0, h - 1], [w - 1, h - 1]], float)
    if np.all(np.hypot(corners[:, 0] - cx, corners[:, 1] - cy) <= r):
        return None  # the whole frame is inside: nothing is cut off
    return {"centre_px": [round(cx, 2), round(cy, 2)], "radius_px": round(r, 2), "from": "photos",
            "views": len(usable)}


def _is_an_edge(brightest: np.ndarray, circle, image_size, contrast: float) -> bool:
    """True when the thumbnails' maximum drops by EDGE_CONTRAST of the contrast across the circle."""
    cx, cy, r = circle
    th, tw = brightest.shape
    w, h = image_size
    step = 2.0 * max(w / tw, h / th)  # two thumbnail pixels, in frame pixels
    angle = np.linspace(0, 2 * np.pi, 720, endpoint=False)

    def sample(radius):
        u = cx + radius * np.cos(angle)
        v = cy + radius * np.sin(angle)
        x = np.rint((u + 0.5) * tw / w - 0.5).astype(int)
        y = np.rint((v + 0.5) * th / h - 0.5).astype(int)
        inside = (x >= 0) & (x < tw) & (y >= 0) & (y < th)
        return inside, np.where(inside, brightest[np.clip(y, 0, th - 1), np.clip(x, 0, tw - 1)], np.nan)

    ok_in, inner = sample(r - step)
    ok_out, outer = sample(r + step)
    both = ok_in & ok_out
    if both.sum() < MIN_EDGE_POINTS:
        return False
    return float(np.median(inner[both] - outer[both])) >= EDGE_CONTRAST * contrast


def inside(circle: dict | None, pixels: np.ndarray) -> np.ndarray:
    """(...) bool: whether each (..., 2) pixel lies inside the image circle (everything does without one)."""
    pixels = np.asarray(pixels, dtype=float)
    if not circle:
        return np.ones(pixels.shape[:-1], bool)
    cx, cy = circle["centre_px"]
    return np.hypot(pixels[..., 0] - cx, pixels[..., 1] - cy) <= float(circle["radius_px"])


def check(circle, where: str = "image_circle") -> dict | None:
    """A stored image circle checked for shape (ValueError naming the field), or None."""
    if circle is None:
        return None
    try:
        cx, cy = (float(v) for v in circle["centre_px"])
        r = float(circle["radius_px"])
    except (TypeError, KeyError, ValueError):
        raise ValueError(f"{where} must be {{'centre_px': [x, y], 'radius_px': r}}") from None
    if not (np.isfinite([cx, cy, r]).all() and r > 0):
        raise ValueError(f"{where} must hold a finite centre and a positive radius")
    return {**circle, "centre_px": [cx, cy], "radius_px": r}
