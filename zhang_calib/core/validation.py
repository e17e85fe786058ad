"""Checks that turn malformed input into sentences, before any numpy maths sees it, and the sanity
check every calibration passes, whether we just solved it or read it from a file.

- `check_observations`: what detection (or a hand-written file) hands to calibration.
- `check_solution`: a solve that converged to something meaningless (a far outlier can drag the
  refinement to fx < 0 with an RMS of thousands of pixels) is an error naming the probable cause.
- `check_calibration`: every reader of a calibration file (ours, OpenCV's, another tool's, the .blend's
  stored result) checks it once, here, so a camera that cannot exist never reaches a map or a scene.
"""
from __future__ import annotations

import math

import numpy as np

from .errors import PARALLEL_BOARDS, ConvergenceError, DegenerateGeometryError, InputError, NotEnoughDataError
from .types import Calibration, Observations

#: A homography has 8 degrees of freedom: 4 points is the minimum, and only just.
MIN_POINTS_PER_VIEW = 4
#: The largest image side we take, pixels (a 600-megapixel photo; beyond it a size is a typo).
MAX_IMAGE_SIDE = 30000
#: How far outside the image an image point may lie, pixels (a sub-pixel refinement at the border).
IMAGE_MARGIN_PX = 2.0
#: The principal point may lie this far outside the frame, as a share of its size (strong shift lenses).
PRINCIPAL_POINT_MARGIN = 0.5
#: Focal lengths outside this range, in multiples of the image's long side, describe no camera: a
#: 200-degree fisheye has about 0.3, a 2000 mm lens on a phone sensor about 100.
FOCAL_RANGE = (0.02, 1000.0)
#: Sensor (filmback) widths we accept, mm: Blender clamps its camera's sensor_width to 1 mm and more,
#: and no film or digital sensor is wider than a metre.
SENSOR_MM_RANGE = (1.0, 1000.0)
#: With a free principal point, the boards' normals must spread over more than this, degrees: below it
#: every view says the same (Zhang's degenerate case of parallel planes) whatever the lens model. The
#: closed form catches it for pinhole models; a fisheye's own start does not, and would fit any focal
#: length with a distortion to match.
MIN_NORMAL_SPREAD_DEG = 1.0
#: A solved RMS beyond this share of the image's long side means the solve found nothing real.
ABSURD_RMS_SHARE = 0.02


def collinear(points: np.ndarray, tolerance: float = 1e-6) -> bool:
    """True if (N, 2) points lie on one line, relative to their spread."""
    centred = points - points.mean(axis=0)
    # The singular values of the centred points are the square roots of the 2 x 2 scatter's eigenvalues.
    eigenvalues = np.linalg.eigvalsh(centred.T @ centred)
    return eigenvalues[1] <= 0 or np.sqrt(max(eigenvalues[0], 0.0) / eigenvalues[1]) < tolerance


def collinear_each(point_sets: list[np.ndarray], tolerance: float = 1e-6) -> np.ndarray:
    """`collinear` of each (N_i, 2) array of a list, all at once (400 views: one pass, not 400)."""
    counts = np.array([len(p) for p in point_sets])
    flags = np.ones(len(point_sets), bool)  # an empty set is on any line
    filled = np.flatnonzero(counts > 0)
    if len(filled) == 0:
        return flags
    points = np.concatenate([point_sets[i] for i in filled]).astype(float)
    starts = np.concatenate([[0], np.cumsum(counts[filled])[:-1]])
    with np.errstate(all="ignore"):  # absurd points (1e300 px) are refused by name elsewhere
        centred = points - np.repeat(np.add.reduceat(points, starts) / counts[filled, None], counts[filled], axis=0)
        a, b, c = (np.add.reduceat(q, starts) for q in (centred[:, 0] ** 2, centred[:, 0] * centred[:, 1],
                                                         centred[:, 1] ** 2))
        # The 2 x 2 scatter's eigenvalues, in closed form (as eigvalsh finds them).
        mean, half_gap = (a + c) / 2, np.hypot((a - c) / 2, b)
        small, large = mean - half_gap, mean + half_gap
        flags[filled] = (large <= 0) | (np.sqrt(np.maximum(small, 0.0) / large) < tolerance)
    return flags


def check_sensor_mm(value: float, what: str = "the sensor width") -> float:
    """A finite sensor width in SENSOR_MM_RANGE, mm, or an InputError naming `what` (e.g. a flag)."""
    low, high = SENSOR_MM_RANGE
    if not (math.isfinite(value) and low <= value <= high):
        raise InputError(f"{what} must lie between {low:g} and {high:g} mm, not {value:g}")
    return float(value)


def check_camera_without_skew(K, image_size, sensor_mm: float, target: str) -> tuple[int, int]:
    """The (W, H) of a K that `target` (e.g. "a Nuke camera") can show: finite, positive focal
    lengths, no skew, and a sensor width in SENSOR_MM_RANGE; else an InputError saying which."""
    from .lens.projection import has_skew  # projection imports the camera model, which needs no checks

    K = np.asarray(K, dtype=float)
    size = pixel_size(image_size)
    if K.shape != (3, 3) or not np.all(np.isfinite(K)):
        raise InputError("K must be a finite 3x3 matrix")
    fx, fy = K[0, 0], K[1, 1]
    if not (fx > 0 and fy > 0):
        raise InputError(f"focal lengths must be positive, not fx={fx:g}, fy={fy:g} px")
    if has_skew(K):
        raise InputError(f"K has skew {K[0, 1]:g} px, which {target} cannot show; calibrate with skew fixed to 0")
    check_sensor_mm(sensor_mm)
    return size


def pixel_size(size, what: str = "image size") -> tuple[int, int]:
    """(W, H) as positive ints, or an InputError naming `what` (e.g. "the clip size")."""
    try:
        width, height = (int(v) for v in size)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be (W, H) in pixels, not {size!r}") from None
    if width < 1 or height < 1:
        raise InputError(f"{what} must be positive, not {width}x{height}")
    return width, height


def check_image_size(size, what: str = "image_size") -> tuple[int, int]:
    """(W, H) as whole positive pixels no larger than MAX_IMAGE_SIDE, or an InputError naming `what`."""
    try:
        width, height = size
    except (TypeError, ValueError):
        raise InputError(f"{what} must be [W, H] in pixels, not {size!r}") from None
    for value in (width, height):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise InputError(f"{what} must be whole pixels, not {size!r}")
    if width < 1 or height < 1:
        raise InputError(f"{what} must be positive, not {width} x {height}")
    if max(width, height) > MAX_IMAGE_SIDE:
        raise InputError(f"{what} {width} x {height} is larger than any photo ({MAX_IMAGE_SIDE} px a side at most)")
    return int(width), int(height)


def check_observations(obs: Observations) -> None:
    """Raise a CalibrationError naming the first problem in `obs`, or return None."""
    width, height = check_image_size(obs.image_size)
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
    ids_ok = all(len(v.point_ids) == len(v.image_points) and (not len(v.point_ids) or (
        v.point_ids.min() >= 0 and v.point_ids.max() < len(board))) for v in obs.views)
    # Both collinearity tests of every view at once, when every view's ids can index the board.
    flat_board = collinear_each([board[v.point_ids] for v in obs.views]) if ids_ok else None
    flat_image = collinear_each([v.image_points for v in obs.views]) if ids_ok else None
    if ids_ok and _every_view_fine(obs, width, height, flat_board, flat_image):
        return
    for i, view in enumerate(obs.views):  # the first view with a problem, and its first problem, named
        n = len(view.image_points)
        if len(view.point_ids) != n:
            raise InputError(
                f"view {view.name!r} has {n} image points but {len(view.point_ids)} point ids; "
                "they must match one to one"
            )
        if not np.all(np.isfinite(view.image_points)):
            raise InputError(f"view {view.name!r} has NaN or infinite image points")
        if n and (view.point_ids.min() < 0 or view.point_ids.max() >= len(board)):
            bad = int(view.point_ids.min() if view.point_ids.min() < 0 else view.point_ids.max())
            raise InputError(
                f"view {view.name!r} refers to point id {bad}, but the board has "
                f"only {len(board)} points (ids 0 to {len(board) - 1})"
            )
        outside = ~((view.image_points[:, 0] >= -0.5 - IMAGE_MARGIN_PX) & (view.image_points[:, 0] <= width - 0.5 + IMAGE_MARGIN_PX)
                    & (view.image_points[:, 1] >= -0.5 - IMAGE_MARGIN_PX) & (view.image_points[:, 1] <= height - 0.5 + IMAGE_MARGIN_PX))
        if outside.any():
            k = int(np.flatnonzero(outside)[0])
            u, v = view.image_points[k]
            raise InputError(
                f"view {view.name!r}: point {int(view.point_ids[k])} at ({u:.6g}, {v:.6g}) px lies outside the "
                f"{width} x {height} image ({int(outside.sum())} point(s) do); the points or the image size are wrong"
            )
        if len(np.unique(view.point_ids)) != n:
            raise InputError(f"view {view.name!r} lists the same point id twice")
        if n < MIN_POINTS_PER_VIEW:
            raise NotEnoughDataError(
                f"view {view.name!r} has {n} points; at least {MIN_POINTS_PER_VIEW} are needed "
                "(drop the view or detect more of the board)"
            )
        if flat_board[i] if flat_board is not None else collinear(board[view.point_ids]):
            raise NotEnoughDataError(
                f"view {view.name!r}: its {n} points lie on one line of the board, which fixes no "
                "homography; drop the view or detect more of the board"
            )
        if flat_image[i] if flat_image is not None else collinear(view.image_points):
            raise InputError(
                f"view {view.name!r}: its {n} image points lie on one line (or on one spot) although the board's "
                "do not: the detections are wrong; drop the view or detect again"
            )


def _every_view_fine(obs: Observations, width: int, height: int, flat_board, flat_image) -> bool:
    """check_observations' per-view tests on all the views at once (ids known to index the board): True
    when none fails; False sends the views through them one by one, for the first failure's words."""
    counts = np.array([len(v.image_points) for v in obs.views])
    if counts.min() < MIN_POINTS_PER_VIEW or np.any(flat_board) or np.any(flat_image):
        return False
    points = np.concatenate([v.image_points for v in obs.views])
    x, y = points[:, 0], points[:, 1]
    inside = (np.isfinite(points).all(axis=1) & (x >= -0.5 - IMAGE_MARGIN_PX) & (x <= width - 0.5 + IMAGE_MARGIN_PX)
              & (y >= -0.5 - IMAGE_MARGIN_PX) & (y <= height - 0.5 + IMAGE_MARGIN_PX))
    if not inside.all():
        return False
    # (view, id) pairs, each once: no view lists a point twice
    key = np.sort(np.repeat(np.arange(len(counts)), counts) * len(obs.board.object_points)
                  + np.concatenate([v.point_ids for v in obs.views]))
    return not np.any(key[1:] == key[:-1])


def check_solution(K: np.ndarray, image_size: tuple[int, int], rms_px: float) -> None:
    """Raise a ConvergenceError when a solve converged to a camera that cannot be (module docstring)."""
    width, height = image_size
    side = max(width, height)
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    problems = []
    if not np.all(np.isfinite(K)) or not math.isfinite(rms_px):
        problems.append("its numbers are not finite")
    else:
        if not (fx > 0 and fy > 0):
            problems.append(f"fx = {fx:.4g} px and fy = {fy:.4g} px must be positive")
        elif not (FOCAL_RANGE[0] * side <= min(fx, fy) and max(fx, fy) <= FOCAL_RANGE[1] * side):
            problems.append(f"fx = {fx:.4g} px and fy = {fy:.4g} px are no lens for a {width} x {height} image")
        if not (-PRINCIPAL_POINT_MARGIN * width <= cx <= (1 + PRINCIPAL_POINT_MARGIN) * width
                and -PRINCIPAL_POINT_MARGIN * height <= cy <= (1 + PRINCIPAL_POINT_MARGIN) * height):
            problems.append(f"the principal point ({cx:.4g}, {cy:.4g}) px lies far outside the image")
        if rms_px > ABSURD_RMS_SHARE * side:
            problems.append(f"the RMS is {rms_px:.4g} px")
    if problems:
        raise ConvergenceError(
            f"the calibration came out meaningless ({'; '.join(problems)}): probably an outlier among the points "
            "(a corner of another object, a misordered board); try --robust, and look at the views with --debug-dir"
        )


def check_board_normals(rvecs: np.ndarray) -> None:
    """Raise a DegenerateGeometryError when every board normal lies within MIN_NORMAL_SPREAD_DEG of
    their mean: the views are one view repeated (or the camera only translated).

    Args:
        rvecs: (n, 3) Rodrigues vectors of the solved board poses, n >= 2.
    """
    from .rotation import rodrigues_batch

    normals = rodrigues_batch(np.asarray(rvecs, dtype=float))[0][:, :, 2]
    mean = normals.mean(axis=0)
    mean /= np.linalg.norm(mean)
    spread = np.degrees(np.arccos(np.clip(normals @ mean, -1.0, 1.0))).max()
    if spread < MIN_NORMAL_SPREAD_DEG:
        raise DegenerateGeometryError(PARALLEL_BOARDS)


def check_calibration(cal: Calibration, where: str = "the calibration") -> None:
    """Raise an InputError when a calibration read from somewhere describes no camera (module docstring)."""
    width, height = check_image_size(tuple(cal.image_size), f"{where}: image_size")
    K = np.asarray(cal.K, dtype=float)
    if K.shape != (3, 3) or not np.all(np.isfinite(K)):
        raise InputError(f"{where}: K must be a finite 3x3 matrix")
    if K[1, 0] != 0 or K[2, 0] != 0 or K[2, 1] != 0 or K[2, 2] != 1:
        raise InputError(f"{where}: K must be [[fx, skew, cx], [0, fy, cy], [0, 0, 1]], not {K.tolist()}")
    side = max(width, height)
    fx, fy = K[0, 0], K[1, 1]
    if not (fx > 0 and fy > 0):
        raise InputError(f"{where}: the focal lengths must be positive, not fx = {fx:g}, fy = {fy:g} px")
    if not (FOCAL_RANGE[0] * side <= min(fx, fy) and max(fx, fy) <= FOCAL_RANGE[1] * side):
        raise InputError(f"{where}: fx = {fx:g}, fy = {fy:g} px is no lens for a {width} x {height} image "
                         f"({FOCAL_RANGE[0]:g} to {FOCAL_RANGE[1]:g} times its long side)")
    cx, cy = K[0, 2], K[1, 2]
    if not (-PRINCIPAL_POINT_MARGIN * width <= cx <= (1 + PRINCIPAL_POINT_MARGIN) * width
            and -PRINCIPAL_POINT_MARGIN * height <= cy <= (1 + PRINCIPAL_POINT_MARGIN) * height):
        raise InputError(f"{where}: the principal point ({cx:g}, {cy:g}) px lies far outside the {width} x {height} image")
    for name, value in cal.distortion.items():
        if not math.isfinite(value):
            raise InputError(f"{where}: the distortion coefficient {name} must be a finite number, not {value}")
    from .lens.distortion import ANAMORPHIC, FAMILIES  # the lens models need no checks of their own

    if FAMILIES.get(cal.model) == ANAMORPHIC:
        from .lens.anamorphic import check_squeeze

        check_squeeze(K, cal.distortion, where)
    for view in cal.views:
        pose = np.concatenate([np.asarray(view.rvec, float).reshape(-1), np.asarray(view.tvec, float).reshape(-1)])
        if pose.shape != (6,) or not np.all(np.isfinite(pose)):
            raise InputError(f"{where}: view {view.name!r} needs a finite rvec and tvec of 3 numbers each")
        angle = math.hypot(*pose[:3])  # no overflow: 1e200 is 1e+200 rad, not inf
        if angle > 4 * math.pi:
            raise InputError(f"{where}: view {view.name!r} has a rotation of {angle:.3g} rad; "
                             "a Rodrigues vector's length is an angle, at most pi")
        if len(cal.board.object_points):
            from .rotation import rodrigues_to_matrix

            from .lens.distortion import FISHEYE, family

            board = np.column_stack([cal.board.object_points, np.zeros(len(cal.board.object_points))])
            camera = board @ rodrigues_to_matrix(pose[:3]).T + pose[3:]
            # A fisheye sees past 90 degrees from its axis (a board beside it is seen); only straight
            # behind it is nowhere. Every other model sees in front of the camera only.
            behind = (np.hypot(camera[:, 0], camera[:, 1]) <= 0) & (camera[:, 2] <= 0) if family(cal.model) == FISHEYE \
                else camera[:, 2] <= 0
            if behind.any():
                raise InputError(f"{where}: in view {view.name!r} the board is behind the camera "
                                 f"({int(behind.sum())} of its points)")
