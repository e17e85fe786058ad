"""A chessboard with OpenCV's three marker dots, seen in part: a lens grid larger than the frame.

``findChessboardCornersSB`` with ``CALIB_CB_LARGER`` returns whatever grid of the board it sees, bigger
than the size asked for, and with ``CALIB_CB_MARKER`` only one that holds the markers; its ``meta`` output
says, per corner, whether the square to its lower right (in the grid's own order) holds a white dot (3)
or a black one (4). The markers (core/patterns.py: ``BoardSpec.marker_cells``: a white dot on a black
square with black dots on the white squares above it and to its right) then fix which board corner each
found corner is: of the eight ways the found grid's rows and columns can run over the board, the ones
that put the three dots on theirs, and of those the one that keeps the board's handedness in the image
(a board is seen from its printed side: its x and y turn the way the image's do).
"""
from __future__ import annotations

import cv2
import numpy as np

from ..core.patterns import BoardSpec
from .errors import BoardNotFoundError
from .refine import chessboard_half_window, downscale, refine_corners, square_size_px, to_full_resolution

FLAGS = cv2.CALIB_CB_LARGER | cv2.CALIB_CB_MARKER | cv2.CALIB_CB_NORMALIZE_IMAGE
#: The least grid SB must find around the markers (inner corners each way).
LEAST_GRID = 4
#: The grid sizes SB is asked for in turn, until it finds a grid of more than 4 LEAST_GRID^2 corners
#: (find_marked_chessboard says why).
ASKED_GRIDS = (LEAST_GRID, 10, 16)
_WHITE_DOT, _BLACK_DOT = 3, 4
#: The eight ways a found grid's (row, column) can run over the board's (column, row), as 2 x 2 matrices.
_ORIENTATIONS = [np.array(m) for m in ([[1, 0], [0, 1]], [[0, 1], [1, 0]], [[-1, 0], [0, 1]], [[0, -1], [1, 0]],
                                       [[1, 0], [0, -1]], [[0, 1], [-1, 0]], [[-1, 0], [0, -1]], [[0, -1], [-1, 0]])]


def find_marked_chessboard(gray: np.ndarray, spec: BoardSpec) -> tuple[np.ndarray, np.ndarray]:
    """The corners of a marked chessboard that the picture shows, and their ids.

    Args:
        gray: (H, W) uint8, the full picture.
    Returns:
        points (M, 2) float64 pixels and ids (M,) into ``spec.object_points()``.
    Raises:
        BoardNotFoundError: no grid holding the three markers, or markers that fit no part of the board.
    """
    best = None
    # SB sometimes stops growing the grid at the size asked for: the other sizes and the other scale are
    # tried then, and the larger grid kept. On a picture that is all grid (a chart filling the frame, 30
    # squares across) SB finds no grid of the least size, or a stray 4 x 4 whose dots are not there, but
    # does find the whole grid when asked for a larger one.
    for picture, factors in _scales(gray):
        for size in _sizes(spec):
            found, corners, meta = cv2.findChessboardCornersSBWithMeta(picture, size, flags=FLAGS)
            if found and corners is not None and meta is not None and (best is None or meta.size > best[1].size):
                best = (to_full_resolution(corners.reshape(-1, 2), factors), meta)
            if best is not None and best[1].size > 4 * LEAST_GRID * LEAST_GRID:
                break
        if best is not None and best[1].size > 4 * LEAST_GRID * LEAST_GRID:
            break
    if best is None:
        raise BoardNotFoundError("no chessboard with its three marker dots found; the dots in the board's middle "
                                 "must be in the picture")
    points, meta = best
    grid = points.reshape(meta.shape[0], meta.shape[1], 2)
    _check_dots(gray, grid, meta)
    board = _board_coordinates(meta, grid, spec)
    inside = (board[..., 0] >= 0) & (board[..., 0] < spec.cols) & (board[..., 1] >= 0) & (board[..., 1] < spec.rows)
    if not inside.all():
        raise BoardNotFoundError(f"the grid found runs past the {spec.cols} x {spec.rows} board its markers place it "
                                 "on: --cols/--rows must count every inner corner of the printed board")
    ids = (board[..., 1] * spec.cols + board[..., 0]).reshape(-1)
    points = grid.reshape(-1, 2)
    order = np.argsort(ids)
    ids, points = ids[order], points[order]
    half = chessboard_half_window(square_size_px(spec.object_points()[ids], points, spec.square))
    # A chart past the frame puts corners at its very edge: one whose refinement window does not fit in
    # the picture is left out (cornerSubPix refuses it, and half its window would be no picture).
    h, w = gray.shape
    fits = ((points[:, 0] >= half + 1) & (points[:, 0] <= w - half - 2) & (points[:, 1] >= half + 1)
            & (points[:, 1] <= h - half - 2))
    if not fits.any():
        raise BoardNotFoundError("every corner of the chessboard found lies at the frame's edge")
    return refine_corners(gray, points[fits], half), ids[fits]


#: A marker dot must differ from its square by this share of the picture's contrast over the grid.
DOT_CONTRAST = 0.3


def _check_dots(gray: np.ndarray, grid: np.ndarray, meta: np.ndarray) -> None:
    """The dots SB reports must be in the picture: a white dot on a dark square, a black one on a light
    square, each square whole inside the grid. SB has been seen to report three at the grid's edge that
    are not there (a view without the board's middle), and ids from them would all be wrong."""
    rows, cols = meta.shape
    h, w = gray.shape

    def sample(points):
        x = np.clip(np.rint(points[:, 0]).astype(int), 1, w - 2)
        y = np.clip(np.rint(points[:, 1]).astype(int), 1, h - 2)
        return np.mean([gray[y + dy, x + dx].astype(float) for dy in (-1, 0, 1) for dx in (-1, 0, 1)], axis=0)

    span = np.ptp(gray[int(max(grid[..., 1].min(), 0)):int(min(grid[..., 1].max(), h - 1)) + 1,
                       int(max(grid[..., 0].min(), 0)):int(min(grid[..., 0].max(), w - 1)) + 1]) or 1.0
    for (r, c) in np.argwhere((meta == _WHITE_DOT) | (meta == _BLACK_DOT)):
        if r + 1 >= rows or c + 1 >= cols:
            raise BoardNotFoundError("the chessboard's marker dots were not all seen (one lies on the edge of the "
                                     "grid found); the dots in the board's middle must be in the picture")
        corners = grid[[r, r + 1, r, r + 1], [c, c, c + 1, c + 1]]
        centre = corners.mean(axis=0)
        dot = sample(centre[None])[0]
        square = sample(centre + 0.6 * (corners - centre)).mean()
        white = meta[r, c] == _WHITE_DOT
        if (dot - square if white else square - dot) < DOT_CONTRAST * span:
            raise BoardNotFoundError("the chessboard's marker dots were not all seen (what was taken for one is not "
                                     "there); the dots in the board's middle must be in the picture")


def _sizes(spec: BoardSpec):
    """The grid sizes (inner corners each way) SB is asked for, least first (ASKED_GRIDS), each within the board."""
    sizes = []
    for n in ASKED_GRIDS:
        size = (min(spec.cols, n), min(spec.rows, n))
        if size not in sizes:
            sizes.append(size)
    return sizes


def _scales(gray: np.ndarray):
    """The picture at detection's working size, then at full size when that is another."""
    small, factors = downscale(gray)
    yield small, factors
    if small.shape != gray.shape:
        yield gray, (1.0, 1.0)


def _board_coordinates(meta: np.ndarray, grid: np.ndarray, spec: BoardSpec) -> np.ndarray:
    """(rows, cols, 2) int board (column, row) of each found corner (module docstring)."""
    white = np.argwhere(meta == _WHITE_DOT)
    black = np.argwhere(meta == _BLACK_DOT)
    if len(white) != 1 or len(black) != 2:
        raise BoardNotFoundError(f"the chessboard's markers were not all seen ({len(white)} white and {len(black)} "
                                 "black dots, of 1 and 2)")
    cells = spec.marker_cells()
    w_board = np.array(cells["white dot"])
    b_board = {tuple(b) for b in np.array(cells["black dots"])}
    w_found, b_found = white[0] + 0.5, black + 0.5  # a square's centre in the found grid's (row, column)
    index = np.stack(np.meshgrid(np.arange(meta.shape[0]), np.arange(meta.shape[1]), indexing="ij"), -1)
    for M in _ORIENTATIONS:
        offset = w_board - M @ w_found
        if {tuple(M @ b + offset) for b in b_found} != b_board:
            continue
        board = np.rint(index @ M.T + offset).astype(int)
        if _keeps_handedness(board, grid):
            return board
    raise BoardNotFoundError("the chessboard's markers fit no orientation of the board: a mirrored picture, or a "
                             "board printed with other markers")


def _keeps_handedness(board: np.ndarray, grid: np.ndarray) -> bool:
    """True when the board's +x and +y turn in the image as the image's own x and y do."""
    flat_board, flat_grid = board.reshape(-1, 2), grid.reshape(-1, 2)
    A = np.column_stack([flat_board, np.ones(len(flat_board))])
    affine = np.linalg.lstsq(A, flat_grid, rcond=None)[0]  # pixel ~ board x dx + board y dy + c
    dx, dy = affine[0], affine[1]
    return dx[0] * dy[1] - dx[1] * dy[0] > 0
