"""How sharp the board is in a frame: the spread of its edges, in pixels, in the worse direction.

Motion blur smears edges across the direction of motion and leaves edges along it sharp, so one
number for the whole picture (a Laplacian variance, say) mixes the two and changes with the board's
size and contrast. Here the board's own edges are measured, where the points say they are:

- every pair of neighbouring corners of a chessboard or ChArUco board has a black-white edge
  between them; the grey profile across it is sampled at the edge's middle, along its normal
  (``PROFILE_STEP_PX`` apart, out to ``PROFILE_REACH`` of a square, and within a ChArUco marker's
  margin);
- the profile's derivative is the edge's spread function; its standard deviation is the edge's
  spread in pixels: a Gaussian blur of sigma gives sigma, a smear of L pixels across the edge gives
  L / sqrt(12), a sharp edge 0.5-0.7 px (the pixel, the lens, the codec);
- the edges of the two grid directions give one median each; the larger one is the frame's spread.

Circle grids have no straight edges between their points: ``edge_spread_px`` returns None for them.
"""
from __future__ import annotations

import cv2
import numpy as np

from ..core.patterns import BoardSpec

#: sample spacing along a profile, pixels.
PROFILE_STEP_PX = 0.25
#: how far a profile reaches into the squares on either side of an edge, as a fraction of the square.
PROFILE_REACH = 0.4
#: derivative samples under this many times the median slope far from the edge are noise, not edge;
NOISE_FLOOR = 3.0
#: and so are those under this fraction of the peak (the grey levels' rounding in clean pictures).
#: A Gaussian blur then reads 4-6 % low, a smear 1-3 % low (tests/test_video_tracking.py).
PEAK_FLOOR = 0.02


def _grid_shape(spec: BoardSpec) -> tuple[int, int] | None:
    """(columns, rows) of the point grid whose neighbours share an edge, or None (circle grids)."""
    if spec.type == "chessboard":
        return spec.cols, spec.rows
    if spec.type == "charuco":
        return spec.cols - 1, spec.rows - 1
    return None


def _edges(points: np.ndarray, ids: np.ndarray, cols: int, rows: int):
    """The edges between neighbouring points: middles (E, 2), unit normals (E, 2), grid direction (E,)
    (0 between neighbours in a row, 1 in a column), and the median distance of neighbours, pixels."""
    grid = np.full((rows * cols, 2), np.nan)
    grid[ids] = points
    grid = grid.reshape(rows, cols, 2)
    middles, normals, direction, lengths = [], [], [], []
    for axis, (a, b) in enumerate(((grid[:, :-1], grid[:, 1:]), (grid[:-1, :], grid[1:, :]))):
        a, b = a.reshape(-1, 2), b.reshape(-1, 2)
        keep = np.isfinite(a).all(axis=1) & np.isfinite(b).all(axis=1)
        a, b = a[keep], b[keep]
        along = b - a
        length = np.linalg.norm(along, axis=1)
        middles.append((a + b) / 2)
        normals.append(np.column_stack([-along[:, 1], along[:, 0]]) / np.maximum(length, 1e-9)[:, None])
        direction.append(np.full(len(a), axis))
        lengths.append(length)
    lengths = np.concatenate(lengths)
    square_px = float(np.median(lengths)) if len(lengths) else np.nan
    return np.concatenate(middles), np.concatenate(normals), np.concatenate(direction), square_px


def edge_spread_px(gray: np.ndarray, points: np.ndarray, ids: np.ndarray, spec: BoardSpec) -> float | None:
    """The board's edge spread in this frame, pixels (larger = blurrier); None for circle grids or
    boards with too few neighbouring points.

    Args:
        gray: (H, W) uint8 frame; points: (M, 2) pixels; ids: (M,) indices into spec.object_points().
    """
    shape = _grid_shape(spec)
    if shape is None:
        return None
    middles, normals, direction, square_px = _edges(np.asarray(points, float), np.asarray(ids, int), *shape)
    if len(middles) < 4 or not np.isfinite(square_px):
        return None
    reach = PROFILE_REACH
    if spec.type == "charuco":
        reach = min(reach, 0.8 * (spec.square - spec.marker) / (2 * spec.square))
    half = max(2.0, reach * square_px)
    s = np.arange(-half, half + 1e-9, PROFILE_STEP_PX)
    samples = middles[:, None, :] + s[None, :, None] * normals[:, None, :]  # (E, S, 2)
    # Only the board's rectangle is converted to float (remap on uint8 would round the profiles).
    height, width = gray.shape[:2]
    x0, y0 = (max(int(np.floor(v)) - 1, 0) for v in samples.reshape(-1, 2).min(axis=0))
    x1 = min(int(np.ceil(samples[..., 0].max())) + 2, width)
    y1 = min(int(np.ceil(samples[..., 1].max())) + 2, height)
    if x1 <= x0 or y1 <= y0:
        return None
    crop = gray[y0:y1, x0:x1].astype(np.float32)
    profile = cv2.remap(crop, (samples[..., 0] - x0).astype(np.float32), (samples[..., 1] - y0).astype(np.float32),
                        cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    slope = np.diff(profile, axis=1)
    slope *= np.sign(profile[:, -1:] - profile[:, :1])  # dark-to-light along the normal, whichever side is dark
    # Noise is what the slope does far from the edge: the outer quarter of the profile on each side.
    quarter = max(1, slope.shape[1] // 4)
    tails = np.abs(np.concatenate([slope[:, :quarter], slope[:, -quarter:]], axis=1))
    floor = np.maximum(NOISE_FLOOR * np.median(tails, axis=1, keepdims=True), PEAK_FLOOR * slope.max(axis=1, keepdims=True))
    slope = np.maximum(slope - floor, 0.0)
    weight = slope.sum(axis=1)
    usable = weight > 0
    if usable.sum() < 4:
        return None
    x = (s[:-1] + s[1:]) / 2
    mean = (slope @ x)[usable] / weight[usable]
    spread = np.sqrt(np.maximum((slope @ x ** 2)[usable] / weight[usable] - mean ** 2, 0.0))
    direction = direction[usable]
    medians = [float(np.median(spread[direction == d])) for d in (0, 1) if np.any(direction == d)]
    return max(medians)
