"""Chessboard corners: the classic detector with its fast check, then findChessboardCornersSB, then the
classic detector in full; cornerSubPix at full size, then the point-symmetry fit (corner_symmetry.py)
that also says how precise each corner is."""
from __future__ import annotations

import cv2
import numpy as np

from ..core.patterns import BoardSpec
from .corner_symmetry import refine_grid
from .errors import BoardNotFoundError
from .ordering import canonical_order
from .refine import chessboard_half_window, downscale, refine_corners, square_size_px, to_full_resolution

# SB without CALIB_CB_ACCURACY: its sub-pixel step is replaced by cornerSubPix on the full picture
# anyway (docs/detection.md), and ACCURACY costs about 2.5x the time. NORMALIZE_IMAGE equalises the
# histogram first, which helps dim and low-contrast photos.
SB_FLAGS = cv2.CALIB_CB_NORMALIZE_IMAGE
CLASSIC_FLAGS = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
#: The classic detector is tried first, with its fast check (which gives up at once on a picture with
#: no board in it): on a clear board it takes 1-2 ms where SB takes 65-100 ms at 640 x 480, and the
#: corners it finds are placed again by cornerSubPix and the symmetry fit like SB's, which end within
#: 0.001 px of where they end from SB's (docs/detection.md, "Corner refinement").
FAST_FLAGS = CLASSIC_FLAGS | cv2.CALIB_CB_FAST_CHECK


def find_chessboard(gray: np.ndarray, spec: BoardSpec) -> np.ndarray:
    """The chessboard's inner corners in ``spec.object_points()`` order: (cols * rows, 2) float64 pixels
    (`find_chessboard_corners` without the precision)."""
    return find_chessboard_corners(gray, spec)[0]


def find_chessboard_corners(gray: np.ndarray, spec: BoardSpec, symmetry: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """The chessboard's inner corners in ``spec.object_points()`` order, and each one's precision.

    Found by `find_whole_board`, placed by cornerSubPix, then by the point-symmetry fit
    where it succeeds (docs/detection.md, "Refinement": measured better on every render group).
    Args:
        gray: (H, W) uint8, the full picture.
        symmetry: False stops at cornerSubPix (a clip's frames, which tracking places by cornerSubPix
            too: one clip, one refiner), every precision NaN.
    Returns:
        (cols * rows, 2) float64 pixels, and (cols * rows,) one standard deviation per coordinate of
        each corner, px (NaN where the symmetry fit failed and cornerSubPix's corner is kept).
    Raises:
        BoardNotFoundError: neither detector found the whole board.
    """
    points = find_whole_board(gray, spec)
    points = canonical_order(points, "chessboard", spec.cols, spec.rows, gray)
    half = chessboard_half_window(square_size_px(spec.object_points(), points, spec.square))
    points = refine_corners(gray, points, half)
    if not symmetry:
        return points, np.full(len(points), np.nan)
    fit = refine_grid(gray, points, spec.rows, spec.cols)
    return fit.points, fit.std_px


#: The detectors in the order they are tried: (name, flags). The classic one with its fast check, SB,
#: then the classic one in full (its fast check can refuse a board that SB misses too).
DETECTORS = (("classic, fast check", FAST_FLAGS), ("SB", SB_FLAGS), ("classic", CLASSIC_FLAGS))


def _detect(small: np.ndarray, size: tuple[int, int], name: str, flags: int):
    if name == "SB":
        return cv2.findChessboardCornersSB(small, size, flags=flags)
    return cv2.findChessboardCorners(small, size, flags=flags)


def find_whole_board(gray: np.ndarray, spec: BoardSpec, detectors=DETECTORS) -> np.ndarray:
    """The first whole board any of ``detectors`` finds (searched on `downscale`'s copy): (N, 2) pixels
    on the full picture, in the detector's order.

    A detector's grid that is not the whole board (`board_continues`) is passed over for the next
    detector's. When none is whole, the reason given is SB's if SB found a grid, else the classic
    detector's (what it was when SB was tried first).
    Raises:
        BoardNotFoundError: no detector found the whole board.
    """
    small, factors = downscale(gray)
    size = spec.pattern_size
    problems: dict[str, str] = {}
    for name, flags in detectors:
        if name == "classic" and "classic, fast check" in problems:
            continue  # the fast check passed and the grid was not the board: the full search finds it again
        found, corners = _detect(small, size, name, flags)
        if not found or corners is None or len(corners) != spec.point_count:
            continue
        points = to_full_resolution(corners.reshape(-1, 2), factors)
        problem = board_continues(gray, points, spec.cols, spec.rows)
        if not problem:
            return points
        problems[name] = problem
    problem = problems.get("SB") or next(iter(problems.values()), None)
    if problem is NOT_ALTERNATING:
        raise BoardNotFoundError(
            f"the corners found do not form a {spec.cols} x {spec.rows} chessboard (its squares are not "
            "alternately dark and light); check --cols/--rows, which count inner corners"
        )
    if problem:
        raise BoardNotFoundError(
            f"only a {spec.cols} x {spec.rows} part of a larger chessboard was found (its squares go on past "
            f"the {problem}); --cols/--rows must count all the inner corners of the board"
        )
    raise BoardNotFoundError(
        f"no {spec.cols} x {spec.rows} chessboard found; the whole board must be in the photo, and "
        "--cols/--rows count inner corners (squares minus one)"
    )


def _patch_means(gray: np.ndarray, centres: np.ndarray, radius: float) -> np.ndarray:
    """Mean grey in a small box around each (N, 2) pixel position; NaN where the box leaves the image
    (or the position is not finite). Box sums from the picture's integral image, exact."""
    height, width = gray.shape
    r = max(1, int(radius))
    centres = np.asarray(centres, float).reshape(-1, 2)
    out = np.full(len(centres), np.nan)
    finite = np.all(np.isfinite(centres), axis=1)
    x = np.zeros(len(centres), int)
    y = np.zeros(len(centres), int)
    x[finite], y[finite] = (np.round(centres[finite]).astype(int)).T
    keep = finite & (x >= r) & (x < width - r) & (y >= r) & (y < height - r)
    if keep.any():
        x, y = x[keep], y[keep]
        # The integral image of only the rectangle the boxes cover (a 24 MP photo's would be 200 MB).
        x0, y0 = x.min() - r, y.min() - r
        table = cv2.integral(np.ascontiguousarray(gray[y0:y.max() + r + 1, x0:x.max() + r + 1]), sdepth=cv2.CV_64F)
        x, y = x - x0, y - y0
        total = (table[y + r + 1, x + r + 1] - table[y - r, x + r + 1] - table[y + r + 1, x - r]
                 + table[y - r, x - r])
        out[keep] = total / (2 * r + 1) ** 2
    return out


#: Lagrange weights of a parabola through a row's first three corners (t = 0, 1, 2), evaluated at
#: t = -1.25: a quarter of a square into the cell two squares out. Not its centre, because many
#: boards (OpenCV's sample among them) print their border squares only half a square wide.
_OUT_WEIGHTS = (3.65625, -4.0625, 1.40625)


def _outer_cells(grid: np.ndarray) -> np.ndarray:
    """Pixel positions in the cells two squares out past the grid's first column, one per pair of rows.

    grid: (rows, cols, 2) pixels. Extrapolated along each row by a parabola, so lens distortion
    (which bends the rows) is followed. Returns (rows - 1, 2) pixels.
    """
    w0, w1, w2 = _OUT_WEIGHTS
    out = w0 * grid[:, 0] + w1 * grid[:, 1] + w2 * grid[:, 2]
    return (out[:-1] + out[1:]) / 2


def _square_centres(grid: np.ndarray) -> np.ndarray:
    """(rows-1, cols-1, 2) the centre of every inner square of a (rows, cols, 2) grid of corners."""
    return (grid[:-1, :-1] + grid[1:, 1:] + grid[:-1, 1:] + grid[1:, :-1]) / 4


def _square_tones(gray: np.ndarray, grid: np.ndarray, radius: float, values: np.ndarray | None = None):
    """The grey of every inner square and the board's dark/light middle and contrast.

    values: the squares' grey, (rows-1, cols-1), if measured already (`_patch_means` at
    `_square_centres`). Returns (values, middle, contrast), or None when the squares are not
    alternately dark and light (then the corners found are not this chessboard: SB can return a grid
    of every other corner for wrong counts).
    """
    rows, cols = grid.shape[:2]
    if values is None:
        values = _patch_means(gray, _square_centres(grid).reshape(-1, 2), radius).reshape(rows - 1, cols - 1)
    parity = np.add.outer(np.arange(rows - 1), np.arange(cols - 1)) % 2
    with np.errstate(all="ignore"):
        a, b = np.nanmedian(values[parity == 0]), np.nanmedian(values[parity == 1])
    contrast, middle = abs(a - b), (a + b) / 2
    if not np.isfinite(contrast) or contrast < 10:
        return None
    dark_expected = (parity == 0) if a < b else (parity == 1)
    offset = values - middle
    right = np.where(dark_expected, offset < -0.25 * contrast, offset > 0.25 * contrast)
    if right[np.isfinite(values)].mean() < 0.8:
        return None
    return values, middle, contrast


#: What `board_continues` returns when the corners' squares are not alternately dark and light.
NOT_ALTERNATING = "not alternating"


def board_continues(gray: np.ndarray, points: np.ndarray, cols: int, rows: int) -> str | None:
    """Why these corners are not the whole board, or None when they are.

    Both detectors can report a piece of a larger board (the classic one a 7 x 6 piece of a 9 x 6
    board) or, for wrong counts, a grid of every other corner (SB). Returns NOT_ALTERNATING for the
    latter, or the grid side ("first column", "last row" ...) past which the board
    goes on: past a real board's last corners there is a border square, then paper; past a piece there
    are more squares, each as dark or light as the board's own square in that row (a chessboard
    repeats every two squares). A side is flagged when at least 3 such cells are visible and every one
    is clearly dark or light as predicted.
    """
    grid = np.asarray(points, np.float64).reshape(rows, cols, 2)
    if cols < 3 or rows < 3:
        return None
    step = float(np.median(np.linalg.norm(np.diff(grid, axis=1), axis=2)))
    radius = 0.1 * step
    grids = {"first column": grid, "last column": grid[:, ::-1], "first row": grid.transpose(1, 0, 2),
             "last row": grid[::-1].transpose(1, 0, 2)}
    # Every box (the squares', then each side's cells past it) measured at once, on one integral image:
    # its sums are exact, so each mean is what measuring it alone gives.
    centres = [_square_centres(grid).reshape(-1, 2)] + [_outer_cells(g) for g in grids.values()]
    means = np.split(_patch_means(gray, np.concatenate(centres), radius), np.cumsum([len(c) for c in centres])[:-1])
    tones = _square_tones(gray, grid, radius, means[0].reshape(rows - 1, cols - 1))
    if tones is None:
        return NOT_ALTERNATING
    values, middle, contrast = tones
    first = {"first column": values[:, 0], "last column": values[:, -1], "first row": values[0, :],
             "last row": values[-1, :]}
    for (side, first_cells), ring in zip(first.items(), means[1:]):
        seen = np.isfinite(ring) & np.isfinite(first_cells)
        if seen.sum() < 3:
            continue
        offset = ring[seen] - middle
        predicted_dark = first_cells[seen] < middle
        matches = np.where(predicted_dark, offset < -0.15 * contrast, offset > 0.15 * contrast)
        if matches.all():
            return side
    return None
