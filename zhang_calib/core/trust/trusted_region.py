"""The trusted region: where the calibrated lens may be used, stored once as a grid of booleans.

A point of the std maps' grid (core/trust/quality.py: `grid`) is trusted when every one of these holds:

1. **known**: its rotation-aligned projection std (`projection_std_aligned_px`) is at most the
   threshold (`--trust-px`, 1 px by default);
2. **no model doubt**: the largest aligned projection difference to a model the cross-validation
   cannot tell apart from the chosen one (`model_doubt_px`, core/trust/model_doubt.py) is at most the
   threshold too. The std is conditional on the model being right; this is the doubt about the model
   itself. Where no other model was compared (a model given with --model) it is not measured;
3. **the lens reaches it**: the model does not fold back before it (a folded model has no ray there);
4. **data nearby**: an observed corner lies within DATA_REACH_SQUARES of the board's own squares, as
   the image shows them at that corner. Past that, whatever the covariance says, the lens is only
   extrapolated from a formula;
5. **inside the image circle**, where the photos show one (core/lens/image_circle.py).

The grid is `quality["trusted"]["mask"]`, rows along y on the std maps' grid, and every consumer (the
ST maps, the report, the panel, the fidelity table, the advice) reads it through `grid_mask` or,
per pixel, `pixel_mask`: bilinear between the grid's points, at or above one half, and inside the
image circle. The share of the frame and the radius the summary prints are taken from that same
per-pixel mask, so the words say where the trusted pixels end.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..lens import image_circle
from ..lens.observed_hull import observed_pixels
from ..types import Calibration

#: An observed corner vouches for the lens this many of its board squares around it (as the image
#: shows the squares at that corner): a square and a half reaches halfway across the next square
#: past the board's outermost corner row, where the corners' own positions still pin the lens.
DATA_REACH_SQUARES = 1.5
#: The per-pixel mask is judged on at most about this many pixels when only its share is wanted.
SHARE_PIXELS = 1 << 20
#: A corner's image pitch is the median over this many of its nearest board neighbours in its view.
NEIGHBOURS = 4
#: `near_data`'s cells are the longest reach over this across ...
CELL_FRACTION = 4
#: ... and at most about this many over the corners' extent (bounding its memory).
MAX_CELLS = 1 << 20
#: `near_data` judges this many points at a time (bounding its memory).
_ROWS = 1024
#: Why a grid point is not trusted, in the order the summary names the reasons.
REASONS = ("outside_circle", "fold", "no_data", "std", "model_doubt")


def grid_values(layout: dict) -> np.ndarray:
    """A stored grid (rows along y, None where unknown) as a float array with NaN for None."""
    return np.array([[np.nan if v is None else v for v in row] for row in layout["values"]], dtype=float)


def grid_points(layout: dict) -> np.ndarray:
    """(ny, nx, 2) the pixels of a stored grid's points."""
    values = layout["values"]
    step, (x0, y0) = layout["step_px"], layout["origin"]
    xs = x0 + step * np.arange(len(values[0]) if values else 0)
    ys = y0 + step * np.arange(len(values))
    X, Y = np.meshgrid(xs, ys)
    return np.stack([X, Y], axis=-1)


def bool_layout(mask: np.ndarray, like: dict) -> dict:
    """A boolean grid stored like the std maps: the same step and origin, true / false per point."""
    return {"step_px": like["step_px"], "origin": list(like["origin"]), "values": mask.astype(bool).tolist()}


def _pitch_ratio(pixels: np.ndarray, board: np.ndarray, others: np.ndarray) -> np.ndarray:
    """(..., P) image distance per board distance at each of P corners: the median over its neighbours
    `others` (P, k) of the distances between their (..., P, 2) pixels over those on the (P, 2) board."""
    image = lengths(*(pixels[..., k][..., others] - pixels[..., k, None] for k in (0, 1)))
    on_board = lengths(*(board[others, k] - board[:, k, None] for k in (0, 1)))
    return _median_last(image / np.maximum(on_board, 1e-300))


def lengths(dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
    """sqrt(dx^2 + dy^2): np.linalg.norm's figures over the last axis of (..., 2) steps (the same sum in
    the same order), from the coordinates apart, without gathering (..., 2) pairs."""
    return np.sqrt(dx * dx + dy * dy)


def _median_last(values: np.ndarray) -> np.ndarray:
    """np.median over the last axis, from one sort (of a few values: faster than its partition), for
    finite or infinite values (no NaN): the middle one, or the mean of the middle two."""
    k = values.shape[-1]
    ordered = np.sort(values, axis=-1)
    if k % 2:
        return ordered[..., k // 2]
    return (ordered[..., k // 2 - 1] + ordered[..., k // 2]) / 2


#: Distances to a corner's neighbours are compared in units of this share of the board's pitch.
TIE_UNIT = 1e-9
#: The neighbour search compares about this many (point, candidate) pairs at a time (bounding its memory).
_PAIRS = 1 << 20


class _Cells(NamedTuple):
    """Points binned into square cells: each point's (x, y) cell `index`, the grid's `nx` x `ny` cells,
    each point's flat `cell`, the points' positions sorted by cell (`by_cell`), and each cell's `counts`
    and `firsts` (where its points start in `by_cell`)."""

    index: np.ndarray
    nx: int
    ny: int
    cell: np.ndarray
    by_cell: np.ndarray
    counts: np.ndarray
    firsts: np.ndarray


def _bounds(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(the lowest x and y, the extent from it) of (N, 2) points, one column at a time (the same minima
    and maxima as a reduction over axis 0, which strides across the rows)."""
    low = np.array([points[:, 0].min(), points[:, 1].min()])
    return low, np.array([points[:, 0].max(), points[:, 1].max()]) - low


def _cells(points: np.ndarray, low: np.ndarray, size: float) -> _Cells:
    """The (N, 2) `points` in cells of side `size` from the corner `low`."""
    index = np.floor((points - low) / size).astype(np.int64)
    nx, ny = int(index[:, 0].max()) + 1, int(index[:, 1].max()) + 1
    cell = index[:, 0] * ny + index[:, 1]
    by_cell = np.argsort(cell, kind="stable")
    counts = np.bincount(cell, minlength=nx * ny)
    return _Cells(index, nx, ny, cell, by_cell, counts, np.cumsum(counts) - counts)


def _candidates(points: np.ndarray):
    """Yields (rows, others, distance) for every point of the (P, 2) `points`, some rows at a time:
    `others` (R, M) positions in `points` of candidate neighbours of points[rows] (padded with 0) and
    `distance` (R, M) the distance to each (inf for padding and for the point itself). Every point
    nearer than the row's `reach` is among its candidates, where a fourth value (R,) says how far that
    is (inf: every point is a candidate).

    The points go into square cells about their typical spacing across; a point's candidates are those
    of the 5 x 5 cells around its own, so every point within two cells' side of it is one."""
    n = len(points)
    low, extent = _bounds(points)
    size = max(float(np.sqrt(extent[0] * extent[1] / n)), float(extent.max()) / n, 1e-300)
    cells = _cells(points, low, size)
    index, nx, ny = cells.index, cells.nx, cells.ny
    by_cell, counts, firsts = cells.by_cell, cells.counts, cells.firsts
    if n * n <= _PAIRS or nx * ny > 16 * n:  # small, or too sparse for cells to pay: every pair
        rows = max(1, _PAIRS // n)
        for begin in range(0, n, rows):
            r = np.arange(begin, min(n, begin + rows))
            d = np.hypot(points[r, None, 0] - points[None, :, 0], points[r, None, 1] - points[None, :, 1])
            d[np.arange(len(r)), r] = np.inf
            yield r, np.broadcast_to(np.arange(n), d.shape), d, np.full(len(r), np.inf)
        return
    steps = np.arange(-2, 3)
    dx, dy = [a.reshape(-1) for a in np.meshgrid(steps, steps, indexing="ij")]
    cx, cy = index[:, 0, None] + dx, index[:, 1, None] + dy  # (P, 25)
    real = (cx >= 0) & (cx < nx) & (cy >= 0) & (cy < ny)
    around = np.where(real, cx * ny + cy, 0)
    found = np.where(real, counts[around], 0)  # (P, 25) points in each cell around
    width = int(found.sum(axis=1).max())
    rows = max(1, _PAIRS // max(width, 1))
    for begin in range(0, n, rows):
        r = np.arange(begin, min(n, begin + rows))
        c, f = around[r].reshape(-1), found[r].reshape(-1)
        positions, owner = _spans(firsts[c], f)
        row = np.repeat(np.repeat(np.arange(len(r)), 25), f)
        per_row = np.bincount(row, minlength=len(r))
        column = np.arange(len(row)) - np.repeat(np.cumsum(per_row) - per_row, per_row)
        others = np.zeros((len(r), width), np.int64)
        others[row, column] = by_cell[positions]
        d = np.full((len(r), width), np.inf)
        k = others[row, column]
        d[row, column] = np.hypot(points[r[row], 0] - points[k, 0], points[r[row], 1] - points[k, 1])
        d[row[k == r[row]], column[k == r[row]]] = np.inf
        yield r, others, d, np.full(len(r), 2.0 * size)


def _nearest(points: np.ndarray, ids: np.ndarray, k: int, unit: float) -> np.ndarray:
    """(P, k) positions in `points` (P, 2) of each point's k nearest others, itself left out.

    Deterministic on regular grids, where many neighbours are equally near: distances are compared
    rounded to whole multiples of `unit` (TIE_UNIT of the pitch), so equal ones, within that, go to the
    lower board index `ids` (P,)."""
    n = len(points)
    if k <= 0 or n < 2:
        return np.zeros((n, 0), int)
    rank = np.empty(n, np.int64)  # of each point's board index among the points'
    rank[np.argsort(ids, kind="stable")] = np.arange(n)
    limit = float((1 << 62) // n)  # every key distinct, (rounded distance) * n + rank, below 2 ** 63
    out = np.empty((n, k), int)
    missed = []
    for rows, others, d, reach in _candidates(points):
        if others.shape[1] < k:
            missed.append(rows)
            continue
        key = np.minimum(np.rint(d / unit), limit).astype(np.int64) * n + rank[others]
        pick = np.argpartition(key, k - 1, axis=1)[:, :k]
        kth = np.take_along_axis(d, pick, axis=1).max(axis=1)
        out[rows] = np.take_along_axis(others, pick, axis=1)
        missed.append(rows[~(kth <= reach - 2 * unit)])  # a farther point outside the cells might tie
    missed = np.concatenate(missed)
    for begin in range(0, len(missed), max(1, _PAIRS // n)):  # those: against every point
        r = missed[begin:begin + max(1, _PAIRS // n)]
        d = np.hypot(points[r, None, 0] - points[None, :, 0], points[r, None, 1] - points[None, :, 1])
        d[np.arange(len(r)), r] = np.inf
        key = np.minimum(np.rint(d / unit), limit).astype(np.int64) * n + rank
        out[r] = np.argpartition(key, k - 1, axis=1)[:, :k]
    return out


def _pitch(board: np.ndarray) -> float:
    """The median over the (P, 2) board's points of the distance to the nearest other one (0 for one point)."""
    n = len(board)
    if n < 2:
        return 0.0
    nearest = np.empty(n)
    missed = []
    for rows, _, d, reach in _candidates(board):
        nearest[rows] = d.min(axis=1)
        missed.append(rows[~(nearest[rows] <= reach)])
    for r in np.concatenate(missed):
        nearest[r] = np.partition(np.hypot(*(board - board[r]).T), 1)[1]
    return float(np.median(nearest))


def corner_reach(cal: Calibration, observed: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(N, 2) every observed inlier corner and (N,) how far it vouches for the lens, pixels:
    DATA_REACH_SQUARES times the board's pitch as the image shows it there (the median, over the
    corner's NEIGHBOURS nearest board neighbours seen in the same view, of image distance per board
    distance). Views of the whole board share one neighbour table and are measured all at once.

    The pitch is the median over the board's points of the distance to the nearest other one. Where
    neighbours are equally near (a regular grid's edges and corners have ties for the fourth), the
    nearest come first and equal distances, within TIE_UNIT of the pitch, go to the lower board index.

    `observed`: `observed_pixels(cal, inliers_only=False)` if the caller has it already."""
    views = [v for v in cal.views if len(v.point_ids)]
    if not views:
        return np.zeros((0, 2)), np.zeros(0)
    board = np.asarray(cal.board.object_points, float).reshape(-1, 2)
    observed = observed_pixels(cal, inliers_only=False) if observed is None else observed
    ids = [np.asarray(v.point_ids, int) for v in views]
    starts = np.cumsum([0] + [len(i) for i in ids])
    reach = np.zeros(len(observed))
    pitch = _pitch(board)
    if len(board) > 1 and pitch > 0:
        unit = TIE_UNIT * pitch
        whole = np.arange(len(board))
        sized = np.flatnonzero(np.diff(starts) == len(board))
        stacked = np.stack([ids[i] for i in sized]) if len(sized) else np.zeros((0, len(board)), int)
        every = (np.sort(stacked, axis=1) == whole).all(axis=1)  # each a view of the whole board
        full, stacked = sized[every].tolist(), stacked[every]
        if full:
            others = _nearest(board, whole, min(NEIGHBOURS, len(board) - 1), unit)
            rows = np.arange(len(full))[:, None]
            slots = starts[full][:, None] + whole  # (F, P) each view's slots in the stacked corners
            in_order = np.empty((len(full), len(board), 2))  # each view's pixels in board order
            in_order[rows, stacked] = observed[slots]
            reach[slots] = _pitch_ratio(in_order, board, others)[rows, stacked]
        for i in sorted(set(range(len(views))) - set(full)):
            if len(ids[i]) < 2:
                continue
            seen = board[ids[i]]
            others = _nearest(seen, ids[i], min(NEIGHBOURS, len(seen) - 1), unit)
            reach[starts[i]:starts[i + 1]] = _pitch_ratio(observed[starts[i]:starts[i + 1]], seen, others)
        reach *= DATA_REACH_SQUARES * pitch
    inlier = np.concatenate([np.asarray(v.inlier, bool) for v in views])
    return observed[inlier], reach[inlier]


def _spans(starts: np.ndarray, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every position starts[i] .. starts[i] + counts[i] - 1, all i in turn, and the i of each."""
    owner = np.repeat(np.arange(len(counts)), counts)
    offsets = np.arange(int(counts.sum())) - np.repeat(np.cumsum(counts) - counts, counts)
    return np.repeat(starts, counts) + offsets, owner


def near_data(points: np.ndarray, corners: np.ndarray, reach: np.ndarray) -> np.ndarray:
    """(...) bool: whether each (..., 2) point lies within `reach` (N,) of one of the (N, 2) corners.

    A calibration has tens of thousands of corners, most of them vouching for pixels others vouch for
    too, so they are judged by cells first: the corners go into square cells of a quarter of the longest
    reach, and each cell keeps the most any corner of it reaches past its centre (reach minus distance
    to the centre) and the most it could (reach plus distance). A point within the first of some cell's
    centre is near data; a point past the second of every cell is not; only the few points in between
    are compared with the corners of the cells that leave them in doubt.
    """
    flat = np.asarray(points, float).reshape(-1, 2)
    corners = np.asarray(corners, float).reshape(-1, 2)
    reach = np.asarray(reach, float).reshape(-1)
    out = np.zeros(len(flat), bool)
    if not (len(corners) and len(flat)):
        return out.reshape(np.shape(points)[:-1])
    longest = float(reach.max())
    low, extent = _bounds(corners)
    size = max(longest / CELL_FRACTION, float(np.sqrt(extent[0] * extent[1] / MAX_CELLS)),
               float(extent.max()) / MAX_CELLS, 1e-9)
    cells = _cells(corners, low, size)
    index, nx, ny, cell = cells.index, cells.nx, cells.ny, cells.cell
    by_cell, counts, firsts = cells.by_cell, cells.counts, cells.firsts
    away = corners - (low + (index + 0.5) * size)
    off_centre = lengths(away[:, 0], away[:, 1])
    sure, could = np.full(nx * ny, -np.inf), np.full(nx * ny, -np.inf)
    np.maximum.at(sure, cell, reach - off_centre)
    np.maximum.at(could, cell, reach + off_centre)
    margin = 1e-9 * max(longest, 1.0)  # rounding in the bounds never decides: the corners do
    half = int(np.floor(longest / size)) + 1  # a corner reaches at most this many cells away
    steps = np.arange(-half, half + 1)
    reach2 = reach * reach
    for begin in range(0, len(flat), _ROWS):
        p = flat[begin:begin + _ROWS]
        at = np.floor((p - low) / size).astype(np.int64)
        # The cells around a point are every column of `steps` with every row of them (the column
        # slowest): each column's and each row's figures are formed once, (P, S), and spread over the
        # (P, S * S) cells around by broadcasting.
        cx, cy = at[:, 0, None] + steps, at[:, 1, None] + steps
        real = (((cx >= 0) & (cx < nx))[:, :, None] & ((cy >= 0) & (cy < ny))[:, None, :]).reshape(len(p), -1)
        c = np.where(real, ((cx * ny)[:, :, None] + cy[:, None, :]).reshape(len(p), -1), 0)
        # (sqrt of the squares, not hypot: a last-bit difference in a bound decides nothing, `margin`)
        ex, ey = p[:, 0, None] - (low[0] + (cx + 0.5) * size), p[:, 1, None] - (low[1] + (cy + 0.5) * size)
        to_centre = np.sqrt((ex * ex)[:, :, None] + (ey * ey)[:, None, :]).reshape(len(p), -1)
        near = (real & (to_centre <= sure[c] - margin)).any(axis=1)
        row, column = np.nonzero(real & (to_centre <= could[c] + margin) & ~near[:, None])
        if len(row):
            cells = c[row, column]
            positions, owner = _spans(firsts[cells], counts[cells])
            k, which = by_cell[positions], row[owner]
            d = p[which] - corners[k]
            near[which[np.einsum("ij,ij->i", d, d) <= reach2[k]]] = True
        out[begin:begin + _ROWS] = near
    return out.reshape(np.shape(points)[:-1])


def region(cal: Calibration, quality: dict, threshold_px: float, data: Calibration | None = None,
           observed: np.ndarray | None = None) -> dict:
    """The quality object's "trusted" block for `cal`, from the maps already in `quality` (its aligned
    std map, its model doubt map if any, its image circle if any): the rules of the module docstring.
    `data` is the calibration whose views saw the board (default `cal`; a lens interpolated between
    stations has no views of its own); `observed`: `observed_pixels(data, inliers_only=False)` if the
    caller has it already.

    Returns:
        {"threshold_px", "fraction" (of the frame's pixels), "radius_px" (the farthest trusted pixel from
        the principal point), "mask" (the grid), "supported" (the grid of points with data nearby and
        inside the image circle, whatever the threshold), "reach_squares", "untrusted_by" ({reason:
        share of the grid's points failing it}, REASONS), "model_doubt_measured"}.
    """
    layout = quality["projection_std_aligned_px"]
    points = grid_points(layout)
    aligned = grid_values(layout)
    fixed = grid_values(quality["projection_std_px"]) if "projection_std_px" in quality else aligned
    circle = quality.get("image_circle")
    corners, reach = corner_reach(cal if data is None else data, observed)
    inside = image_circle.inside(circle, points)
    supported = near_data(points, corners, reach) & inside
    doubt = grid_values(quality["model_doubt_px"]) if "model_doubt_px" in quality else None
    mask = _judge(aligned, doubt, supported, threshold_px)
    with np.errstate(invalid="ignore"):
        failing = {
            "outside_circle": ~inside,
            "fold": inside & ~np.isfinite(fixed),
            "no_data": inside & ~supported,
            "std": inside & ~(aligned <= threshold_px),
            "model_doubt": inside & (doubt > threshold_px) if doubt is not None else np.zeros(mask.shape, bool),
        }
    block = {
        "threshold_px": float(threshold_px),
        "mask": bool_layout(mask, layout),
        "supported": bool_layout(supported, layout),
        "reach_squares": DATA_REACH_SQUARES,
        "model_doubt_measured": doubt is not None,
        "untrusted_by": {name: float(failing[name].mean()) if failing[name].size else 0.0 for name in REASONS},
    }
    share, radius = _share_and_radius(cal, block, circle)
    block["fraction"], block["radius_px"] = share, radius
    return block


def _judge(aligned: np.ndarray, doubt: np.ndarray | None, supported: np.ndarray, threshold: float) -> np.ndarray:
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(aligned) & (aligned <= threshold) & supported
        if doubt is not None:
            ok &= ~(doubt > threshold)  # unknown (no rival reaches there) is no doubt
    return ok


def grid_mask(cal: Calibration, threshold_px: float | None = None) -> np.ndarray | None:
    """(ny, nx) bool on the std maps' grid: the trusted points; None without a quality object.

    At the calibration's own threshold this is the stored mask. Another threshold judges the stored
    maps again with the same data and image-circle rules. A file written before the mask existed is
    judged the way it was then: the aligned std, and within its stored radius of the principal point.
    """
    quality = getattr(cal, "quality", None)
    if not quality or "projection_std_aligned_px" not in quality or "trusted" not in quality:
        return None
    trusted = quality["trusted"]
    layout = quality["projection_std_aligned_px"]
    own = threshold_px is None or float(threshold_px) == float(trusted["threshold_px"])
    if own and "mask" in trusted:
        return np.array(trusted["mask"]["values"], dtype=bool).reshape(grid_values(layout).shape)
    threshold = trusted["threshold_px"] if threshold_px is None else float(threshold_px)
    aligned = grid_values(layout)
    if "supported" in trusted:
        supported = np.array(trusted["supported"]["values"], dtype=bool).reshape(aligned.shape)
        doubt = grid_values(quality["model_doubt_px"]) if "model_doubt_px" in quality else None
        return _judge(aligned, doubt, supported, threshold)
    distance = np.linalg.norm(grid_points(layout) - [cal.cx, cal.cy], axis=-1)
    return _judge(aligned, None, distance <= trusted["radius_px"], threshold)


def _interpolated(grid: np.ndarray, layout: dict, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """(len(ys), len(xs)) the boolean grid bilinearly interpolated at those pixel columns and rows."""
    step, (x0, y0) = layout["step_px"], layout["origin"]
    values = grid.astype(np.float32)

    def weights(coords, origin, count):
        t = np.clip((coords - origin) / step, 0, count - 1)
        low = np.minimum(np.floor(t).astype(int), max(count - 2, 0))
        high = np.minimum(low + 1, count - 1)
        return low, high, (t - low).astype(np.float32)

    ix0, ix1, wx = weights(xs, x0, values.shape[1])
    iy0, iy1, wy = weights(ys, y0, values.shape[0])
    rows = values[:, ix0] * (1 - wx) + values[:, ix1] * wx
    return rows[iy0] * (1 - wy)[:, None] + rows[iy1] * wy[:, None]


def pixel_mask(cal: Calibration, size: tuple[int, int] | None = None, threshold_px: float | None = None,
               stride: int = 1) -> np.ndarray | None:
    """(H, W) bool: the trusted pixels (module docstring); None without a quality object.

    Args:
        size: (W, H), the calibration's image size by default.
        threshold_px: judge at this std instead of the calibration's own threshold.
        stride: judge every stride-th pixel only (for shares), giving (ceil(H/stride), ceil(W/stride)).
    """
    grid = grid_mask(cal, threshold_px)
    if grid is None:
        return None
    w, h = size or cal.image_size
    xs = np.arange(0, w, stride, dtype=float)
    ys = np.arange(0, h, stride, dtype=float)
    mask = _interpolated(grid, cal.quality["projection_std_aligned_px"], xs, ys) >= 0.5
    circle = cal.quality.get("image_circle")
    if circle:
        X, Y = np.meshgrid(xs, ys)
        mask &= image_circle.inside(circle, np.stack([X, Y], axis=-1))
    return mask


def _share_and_radius(cal: Calibration, block: dict, circle) -> tuple[float, float]:
    """The share of the frame's pixels the mask trusts, and the farthest trusted pixel from the
    principal point (0 when none is), judged on every stride-th pixel."""
    w, h = cal.image_size
    stride = max(1, int(np.ceil(np.sqrt(w * h / SHARE_PIXELS))))
    layout = {"step_px": block["mask"]["step_px"], "origin": block["mask"]["origin"]}
    grid = np.array(block["mask"]["values"], dtype=bool)
    xs = np.arange(0, w, stride, dtype=float)
    ys = np.arange(0, h, stride, dtype=float)
    if grid.size == 0:
        return 0.0, 0.0
    mask = _interpolated(grid, layout, xs, ys) >= 0.5
    if circle:
        X, Y = np.meshgrid(xs, ys)
        mask &= image_circle.inside(circle, np.stack([X, Y], axis=-1))
    rows = np.flatnonzero(mask.any(axis=1))
    if not len(rows):
        return 0.0, 0.0
    # A row's farthest trusted pixel from the principal point is its first or its last one.
    first = np.argmax(mask[rows], axis=1)
    last = mask.shape[1] - 1 - np.argmax(mask[rows, ::-1], axis=1)
    dy = ys[rows] - cal.cy
    radius = float(max(np.hypot(xs[first] - cal.cx, dy).max(), np.hypot(xs[last] - cal.cx, dy).max()))
    return np.count_nonzero(mask) / mask.size, radius
