"""Follow a detected board from one frame to the next instead of searching for it again.

Full detection (detect/chessboard.py) costs about 30 ms of processor time on a 1080p frame that shows
a clear board and 600 ms on one that does not (docs/video.md); tracking costs a few. Each point is carried to the next frame by pyramidal Lucas-Kanade and placed again by
``cornerSubPix`` with the window full detection uses, so a tracked point is where full detection
would put it. A tracked board is kept only when it passes every check below; otherwise the caller
runs full detection:

1. Lucas-Kanade found every point, and tracking each one back lands within ``ROUND_TRIP_PX`` of
   where it started;
2. every point stays ``cornerSubPix``'s window away from the frame's edges;
3. ``cornerSubPix`` moved no point further than half its window from where Lucas-Kanade put it (a
   point that slid off its corner would be pulled to another);
4. the board keeps its shape: the homography from the last frame's points to these has no residual
   over ``SHAPE_LIMIT`` of a square (a point on the wrong corner is a whole square off, while lens
   distortion bends the board by far less between neighbouring frames);
5. chessboards: still the whole board (no squares past its edges) with its first square still dark,
   the checks full detection makes, so a grid that slipped by a square is not kept.

Lucas-Kanade runs on a copy whose long side is at most ``TRACK_LONG_SIDE``: ``cornerSubPix`` at full
resolution corrects the rest, and its pyramids, built twice a frame, cost a ninth of a 1080p frame's.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..core.patterns import BoardSpec
from .chessboard import board_continues
from .ordering import canonical_order
from .refine import chessboard_half_window, downscale, refine_corners, square_size_px, to_full_resolution

TRACK_LONG_SIDE = 640
LK_WINDOW = (21, 21)
LK_LEVELS = 3
LK_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 30, 0.01)
#: forward-backward Lucas-Kanade disagreement, pixels of the tracking copy.
ROUND_TRIP_PX = 0.5
#: the largest homography residual, as a fraction of a square.
SHAPE_LIMIT = 0.25


def trackable(spec: BoardSpec) -> bool:
    """Chessboards and ChArUco boards are tracked; circle centres have no corner for cornerSubPix to
    find, so circle grids are detected in every frame."""
    return spec.type in ("chessboard", "charuco")


def half_window(spec: BoardSpec, points: np.ndarray, ids: np.ndarray) -> int:
    """cornerSubPix's half window for these points: the rule full detection uses (refine.py)."""
    square_px = square_size_px(spec.object_points()[ids], points, spec.square)
    if spec.type == "charuco":
        return chessboard_half_window(square_px, (spec.square - spec.marker) / (2 * spec.square))
    return chessboard_half_window(square_px)


@dataclass
class TrackingCopy:
    """A frame prepared for tracking: the small copy Lucas-Kanade reads, its scale, and the full frame."""

    small: np.ndarray
    factors: tuple[float, float]
    gray: np.ndarray

    @classmethod
    def of(cls, gray: np.ndarray) -> "TrackingCopy":
        small, factors = downscale(gray, TRACK_LONG_SIDE)
        return cls(small, factors, gray)

    def to_small(self, points: np.ndarray) -> np.ndarray:
        return ((np.asarray(points, float) + 0.5) / np.asarray(self.factors) - 0.5).astype(np.float32)


def track_board(previous: TrackingCopy, current: TrackingCopy, points: np.ndarray, ids: np.ndarray,
                spec: BoardSpec) -> tuple[np.ndarray | None, str]:
    """Carry the board's points from ``previous`` to ``current``.

    Args:
        points: (M, 2) pixels in the previous frame; ids: (M,) their ids.
    Returns:
        ((M, 2) float64 pixels in the current frame, "") when every check passes, else (None, why).
    """
    start = previous.to_small(points).reshape(-1, 1, 2)
    moved, found, _ = cv2.calcOpticalFlowPyrLK(previous.small, current.small, start, None, winSize=LK_WINDOW,
                                               maxLevel=LK_LEVELS, criteria=LK_CRITERIA)
    if moved is None or not found.all():
        return None, "Lucas-Kanade lost some points"
    back, found_back, _ = cv2.calcOpticalFlowPyrLK(current.small, previous.small, moved, None, winSize=LK_WINDOW,
                                                   maxLevel=LK_LEVELS, criteria=LK_CRITERIA)
    if back is None or not found_back.all() or np.abs(back - start).max() > ROUND_TRIP_PX:
        return None, "points tracked back did not return to where they started"
    tracked = to_full_resolution(moved.reshape(-1, 2), current.factors)
    half = half_window(spec, tracked, ids)
    height, width = current.gray.shape
    margin = half + 2
    if (tracked.min() < margin or tracked[:, 0].max() > width - 1 - margin
            or tracked[:, 1].max() > height - 1 - margin):
        return None, "the board reached the frame's edge"
    refined = refine_corners(current.gray, tracked, half)
    if np.linalg.norm(refined - tracked, axis=1).max() > max(1.0, half / 2):
        return None, "a point slid off its corner"
    problem = shape_problem(np.asarray(points, float), refined, spec, ids)
    if problem:
        return None, problem
    if spec.type == "chessboard":
        if board_continues(current.gray, refined, spec.cols, spec.rows) is not None:
            return None, "the tracked corners are no longer the whole board"
        # The colour rule reads the board's rectangle only: a full-frame mask costs more than the tracking.
        x0, y0 = np.maximum(np.floor(refined.min(axis=0)).astype(int) - 2, 0)
        x1, y1 = np.ceil(refined.max(axis=0)).astype(int) + 3
        local = refined - [x0, y0]
        if not np.array_equal(canonical_order(local, "chessboard", spec.cols, spec.rows, current.gray[y0:y1, x0:x1]),
                              local):
            return None, "the tracked board turned over or slipped by a square"
    return refined, ""


def shape_problem(before: np.ndarray, after: np.ndarray, spec: BoardSpec, ids: np.ndarray) -> str:
    """Why ``after`` (M, 2) is not ``before`` (M, 2) moved as one board, or "" when it is."""
    H, _ = cv2.findHomography(before, after, 0)
    if H is None:
        return "the tracked points no longer form a board"
    predicted = cv2.perspectiveTransform(before.reshape(-1, 1, 2), H).reshape(-1, 2)
    square_px = square_size_px(spec.object_points()[ids], after, spec.square)
    worst = float(np.linalg.norm(predicted - after, axis=1).max())
    if not np.isfinite(worst) or worst > SHAPE_LIMIT * square_px:
        return f"the tracked board lost its shape (a point {worst:.1f} px off)"
    return ""
