"""Input checks that turn malformed observations into sentences, before any numpy maths sees them."""
from __future__ import annotations

import numpy as np

from .errors import InputError, NotEnoughDataError
from .types import Observations

#: A homography has 8 degrees of freedom: 4 points is the minimum, and only just.
MIN_POINTS_PER_VIEW = 4


def collinear(points: np.ndarray, tolerance: float = 1e-6) -> bool:
    """True if (N, 2) points lie on one line, relative to their spread."""
    centred = points - points.mean(axis=0)
    # The singular values of the centred points are the square roots of the 2 x 2 scatter's eigenvalues.
    eigenvalues = np.linalg.eigvalsh(centred.T @ centred)
    return eigenvalues[1] <= 0 or np.sqrt(max(eigenvalues[0], 0.0) / eigenvalues[1]) < tolerance


def pixel_size(size, what: str = "image size") -> tuple[int, int]:
    """(W, H) as positive ints, or an InputError naming `what` (e.g. "the clip size")."""
    try:
        width, height = (int(v) for v in size)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be (W, H) in pixels, not {size!r}") from None
    if width < 1 or height < 1:
        raise InputError(f"{what} must be positive, not {width}x{height}")
    return width, height


def check_observations(obs: Observations) -> None:
    """Raise a CalibrationError naming the first problem in `obs`, or return None."""
    width, height = obs.image_size
    if width <= 0 or height <= 0:
        raise InputError(f"image_size must be positive, got {width} x {height}")
    board = obs.board.object_points
    if len(board) < MIN_POINTS_PER_VIEW:
        raise NotEnoughDataError(f"the board has {len(board)} points; at least {MIN_POINTS_PER_VIEW} are needed")
    if not np.all(np.isfinite(board)):
        raise InputError("the board's object_points contain NaN or infinite values")
    if not obs.views:
        raise NotEnoughDataError("there are no views to calibrate from")
    names = [v.name for v in obs.views]
    if len(set(names)) != len(names):
        duplicate = next(n for n in names if names.count(n) > 1)
        raise InputError(f"two views are named {duplicate!r}; every view needs its own name")
    for view in obs.views:
        n = len(view.image_points)
        if len(view.point_ids) != n:
            raise InputError(
                f"view {view.name!r} has {n} image points but {len(view.point_ids)} point ids; "
                "they must match one to one"
            )
        if not np.all(np.isfinite(view.image_points)):
            raise InputError(f"view {view.name!r} has NaN or infinite image points")
        if n and (view.point_ids.min() < 0 or view.point_ids.max() >= len(board)):
            raise InputError(
                f"view {view.name!r} refers to point id {int(view.point_ids.max())}, but the board has "
                f"only {len(board)} points (ids 0 to {len(board) - 1})"
            )
        if len(np.unique(view.point_ids)) != n:
            raise InputError(f"view {view.name!r} lists the same point id twice")
        if n < MIN_POINTS_PER_VIEW:
            raise NotEnoughDataError(
                f"view {view.name!r} has {n} points; at least {MIN_POINTS_PER_VIEW} are needed "
                "(drop the view or detect more of the board)"
            )
        if collinear(board[view.point_ids]):
            raise NotEnoughDataError(
                f"view {view.name!r}: its {n} points lie on one line of the board, which fixes no "
                "homography; drop the view or detect more of the board"
            )
