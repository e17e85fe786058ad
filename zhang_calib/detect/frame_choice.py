"""Which frames of a clip to calibrate on: the few that pin the camera down best, not every one.

Neighbouring frames of a clip are nearly the same picture. Calibrating on all of them is slow and
makes the uncertainty look smaller than it is (their errors are not independent), and
motion-blurred frames move corners. So frames are chosen, in this order:

1. **Sharp enough.** A frame whose board edges spread over more than the blur limit is dropped
   (sharpness.py). The limit follows the clip: ``BLUR_FACTOR`` times the spread of its sharpest
   frames (the ``BLUR_REFERENCE`` percentile), and never under ``BLUR_FLOOR_PX``, which is sharp by
   any standard. It also follows the board's size: ``cornerSubPix`` places a corner within a window
   of a sixth of a square, so a frame of small squares is dropped when its spread passes
   ``WINDOW_FRACTION`` of that half window (on the test clip, corners of 15 px squares, a 2 px half
   window, spread over 1.0-1.15 px were up to 1.3 px off the truth, while those of 20-25 px squares
   so spread stayed within 0.3 px).
2. **A first estimate.** A calibration on ``SEED_FRAMES`` sharp frames spread evenly over the clip,
   with the options of the real one, and each sharp frame's pose from it (``cv2.solvePnP``).
3. **Greedy, for information.** Each frame's information about the intrinsics (view_information.py)
   is known at that estimate, and the information of a set is their sum, so the frame that lowers
   the set's predicted corner projection std the most is added, then the next, until ``max_frames``
   are chosen or the best remaining frame lowers it by under ``MIN_GAIN``. The prediction is
   sigma^2 trace(S^-1 Q), with sigma^2 estimated from the set's own pose-fit residuals at the first
   estimate, so that of two frames of equal geometry the more accurate one is taken. Frames at the
   frame's corners and edges and frames at new tilts are what lower it, so this is how coverage and
   tilt variety are preferred. A weak prior (``PRIOR_STD``) makes the first, underdetermined steps
   well posed.
4. **No near duplicates.** Once a frame is chosen, every frame whose points lie within
   ``DUPLICATE_FRACTION`` of the frame's diagonal of it (RMS over their common points) is dropped.

Every frame not chosen gets its reason: blurred, a near duplicate of which frame, or how little it
would still have added.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from ..core.options import CalibrationOptions
from ..core.solve.calibrate import calibrate
from ..core.lens.distortion import FULL_ORDER
from ..core.errors import CalibrationError
from ..core.options import DEFAULT_MAX_FRAMES
from ..core.types import Board, Calibration, Observations, View
from ..core.views import BLURRED, DETECTED, NEAR_DUPLICATE, NOT_CHOSEN
from .view_information import Linearisation, corner_weight, view_information

BLUR_FLOOR_PX = 0.75
BLUR_FACTOR = 2.0
BLUR_REFERENCE = 10
WINDOW_FRACTION = 0.5
SEED_FRAMES = 20
#: stop when the best frame left would lower the corner projection std by less than this fraction.
MIN_GAIN = 0.01
DUPLICATE_FRACTION = 0.02
#: the prior's standard deviation of each global parameter; focal lengths and the principal point
#: as fractions of the image width.
PRIOR_STD = {"fx": 1.0, "fy": 1.0, "skew": 0.01, "cx": 0.25, "cy": 0.25,
             "k1": 1.0, "k2": 1.0, "p1": 0.1, "p2": 0.1, "k3": 1.0, "k4": 1.0}

#: The verdicts, as core/views.py's status ids: a chosen frame is simply a detected view.
CHOSEN, DUPLICATE = DETECTED, NEAR_DUPLICATE


@dataclass
class Candidate:
    """A frame whose board was found.

    Attributes:
        name: its view name; points: (M, 2) pixels; ids: (M,) into the board's points;
        spread: its edge spread in pixels (sharpness.py), None when not measured.
        window: cornerSubPix's half window for its corners, pixels (tracking.half_window), or None.
    """

    name: str
    points: np.ndarray
    ids: np.ndarray
    spread: float | None = None
    window: int | None = None


@dataclass
class FrameChoice:
    """The outcome.

    Attributes:
        chosen: indices into the candidates, in the order they were chosen.
        verdicts: per candidate, (status, reason): CHOSEN, BLURRED, DUPLICATE or NOT_CHOSEN.
        blur_limit_px: the edge spread above which frames were dropped (None: not measured).
        corner_std_px: the chosen set's corner projection std (RMS of the four corners, pixels) as
            the first estimate predicts it; None when there was no first estimate.
        first_estimate: the calibration of the seed frames (None if it failed).
        stopped: why no more frames were chosen, in words.
        warnings: sentences for the user.
    """

    chosen: list[int]
    verdicts: list[tuple[str, str]]
    blur_limit_px: float | None = None
    corner_std_px: float | None = None
    first_estimate: Calibration | None = None
    stopped: str = ""
    warnings: list[str] = field(default_factory=list)


def blur_limit(spreads: list[float | None]) -> float | None:
    """The edge spread above which a frame counts as blurred, pixels; None when nothing was measured."""
    measured = [s for s in spreads if s is not None]
    if not measured:
        return None
    return max(BLUR_FLOOR_PX, BLUR_FACTOR * float(np.percentile(measured, BLUR_REFERENCE)))


def evenly_spaced(count: int, total: int) -> list[int]:
    """``count`` indices spread evenly over range(total), first and last included."""
    if count >= total:
        return list(range(total))
    if count == 1:
        return [total // 2]
    return sorted({int(round(i)) for i in np.linspace(0, total - 1, count)})


def _observations(candidates: list[Candidate], indices: list[int], board: Board, image_size) -> Observations:
    return Observations(image_size, board, [View(candidates[i].name, candidates[i].points, candidates[i].ids)
                                            for i in indices])


def _poses(candidates: list[Candidate], indices: list[int], board: Board, cal: Calibration):
    """Each candidate's pose at the first estimate (planar PnP, then Levenberg-Marquardt) and how well
    it fits: (n, 6) T_cam_board, (n,) the sum of squared residuals (px^2), (n,) its degrees of freedom."""
    dist = np.array([cal.distortion.get(n, 0.0) for n in ("k1", "k2", "p1", "p2", "k3")])
    poses = np.empty((len(indices), 6))
    r2 = np.empty(len(indices))
    dof = np.empty(len(indices))
    for row, i in enumerate(indices):
        c = candidates[i]
        obj = np.column_stack([board.object_points[c.ids], np.zeros(len(c.ids))])
        ok, rvec, tvec = cv2.solvePnP(obj, c.points, cal.K, dist, flags=cv2.SOLVEPNP_IPPE)
        if ok:
            rvec, tvec = cv2.solvePnPRefineLM(obj, c.points, cal.K, dist, rvec, tvec)
        projected, _ = cv2.projectPoints(obj, rvec, tvec, cal.K, dist)
        poses[row] = np.concatenate([rvec.ravel(), tvec.ravel()])
        r2[row] = float(np.sum((projected.reshape(-1, 2) - c.points) ** 2)) if ok else np.inf
        dof[row] = max(2 * len(c.ids) - 6, 1)
    return poses, r2, dof


def _prior(lin: Linearisation, sigma_px: float) -> np.ndarray:
    """(p, p) the weak prior's information, in the units of view_information (unit pixel noise)."""
    width = lin.image_size[0]
    scale = {"fx": width, "fy": width, "skew": width, "cx": width, "cy": width}
    names = ("fx", "fy", "skew", "cx", "cy") + FULL_ORDER
    # A slot no prior names (another family's: the anamorphic one's) is never free here: its column is 0.
    std = np.array([PRIOR_STD.get(n, 1.0) * scale.get(n, 1.0) for n in names])
    prior_g = np.diag(sigma_px ** 2 / std ** 2)
    columns = lin.param.columns
    return columns.T @ prior_g @ columns


def _dense_points(candidates: list[Candidate], indices: list[int], n_points: int) -> np.ndarray:
    """(n, N, 2) float32 points by id, NaN where a candidate did not see a point."""
    dense = np.full((len(indices), n_points, 2), np.nan, np.float32)
    for row, i in enumerate(indices):
        dense[row, candidates[i].ids] = candidates[i].points
    return dense


def _apart_px(dense: np.ndarray, row: int) -> np.ndarray:
    """(n,) RMS distance, pixels, between candidate ``row``'s points and every candidate's common points."""
    diff = dense - dense[row][None]
    d2 = np.einsum("npk,npk->np", diff, diff)
    seen = np.isfinite(d2)
    with np.errstate(invalid="ignore"):
        mean = np.where(seen, d2, 0.0).sum(axis=1) / np.maximum(seen.sum(axis=1), 1)
    return np.where(seen.sum(axis=1) >= 4, np.sqrt(mean), np.inf)


def _ordinal(n: int) -> str:
    return f"{n}{'th' if 10 <= n % 100 <= 20 else {1: 'st', 2: 'nd', 3: 'rd'}.get(n % 10, 'th')}"


def _sharp(candidates: list[Candidate], verdicts: list) -> tuple[list[int], float | None]:
    """The candidates under the blur limit (marking the others BLURRED), and the limit."""
    limit = blur_limit([c.spread for c in candidates])
    sharp = []
    for i, c in enumerate(candidates):
        if limit is None or c.spread is None:
            sharp.append(i)
        elif c.window is not None and c.spread > WINDOW_FRACTION * c.window < limit:
            verdicts[i] = (BLURRED, f"blurred: its edges spread over {c.spread:.2f} px, more than "
                                    f"{WINDOW_FRACTION * c.window:.2f} px for its small squares "
                                    f"({WINDOW_FRACTION:.0%} of its {c.window} px corner window)")
        elif c.spread > limit:
            verdicts[i] = (BLURRED, f"blurred: its edges spread over {c.spread:.2f} px (the clip's limit is "
                                    f"{limit:.2f} px)")
        else:
            sharp.append(i)
    return sharp, limit


@dataclass
class _Pool:
    """The sharp candidates at the first estimate: row k is candidate ``index[k]``.

    info (n, p, p) per-view information (unit noise); r2 (n,) squared residuals of each view's own pose
    fit (px^2) and dof (n,) its degrees of freedom, so that a set's pixel noise is estimated as
    sum r2 / sum dof; dense (n, N, 2) points by id, for near duplicates.
    """

    index: list[int]
    info: np.ndarray
    r2: np.ndarray
    dof: np.ndarray
    dense: np.ndarray

    def corner_variance(self, S: np.ndarray, Q: np.ndarray, r2: float, dof: float, rows: np.ndarray) -> np.ndarray:
        """(len(rows),) the four corners' summed projection variance, px^2, of the set plus each row:
        sigma^2 trace((S + S_row)^-1 Q), sigma^2 estimated from the set's residuals with the row's."""
        trace = np.trace(np.linalg.solve(S[None] + self.info[rows], np.broadcast_to(Q, (len(rows),) + Q.shape)),
                         axis1=1, axis2=2)
        return (r2 + self.r2[rows]) / (dof + self.dof[rows]) * trace


def choose_frames(candidates: list[Candidate], board: Board, image_size: tuple[int, int],
                  options: CalibrationOptions | None = None, max_frames: int = DEFAULT_MAX_FRAMES) -> FrameChoice:
    """Choose the frames to calibrate on (see the module docstring).

    Args:
        candidates: the frames whose board was found, in clip order.
        board: the board (its object_points in metres).
        image_size: (W, H) pixels.
        options: the calibration's options (model, fixed parameters): information depends on them.
        max_frames: at most this many frames are chosen.
    """
    options = options or CalibrationOptions()
    verdicts: list[tuple[str, str] | None] = [None] * len(candidates)
    sharp, limit = _sharp(candidates, verdicts)
    choice = FrameChoice([], verdicts, limit)
    if not sharp:
        return choice
    try:
        seed = [sharp[k] for k in evenly_spaced(min(SEED_FRAMES, len(sharp)), len(sharp))]
        first = calibrate(_observations(candidates, seed, board, image_size), options)
    except CalibrationError as error:
        return _evenly_spaced_choice(choice, candidates, sharp, max_frames,
                                     f"frames were spread evenly instead of chosen: the first estimate failed ({error})")
    choice.first_estimate = first
    lin = Linearisation.of_calibration(first)
    poses, r2, dof = _poses(candidates, sharp, board, first)
    pool = _Pool(sharp, view_information(lin, [board.object_points[candidates[i].ids] for i in sharp], poses),
                 r2, dof, _dense_points(candidates, sharp, len(board.object_points)))
    _greedy(choice, candidates, pool, corner_weight(lin), _prior(lin, max(first.rms_px, 1e-3)), max_frames,
            DUPLICATE_FRACTION * float(np.hypot(*image_size)))
    return choice


def _greedy(choice: FrameChoice, candidates: list[Candidate], pool: _Pool, Q: np.ndarray, S: np.ndarray,
            max_frames: int, duplicate_px: float) -> None:
    """Add the frame that lowers the predicted corner projection std most, until done; fills ``choice``."""
    verdicts = choice.verdicts
    open_ = np.isfinite(pool.r2)
    r2 = dof = 0.0
    variance = np.inf
    choice.stopped = "no frames were left to choose from"
    while open_.any():
        if len(choice.chosen) >= max_frames:
            choice.stopped = f"--max-frames {max_frames} were chosen"
            break
        rows = np.flatnonzero(open_)
        trial = pool.corner_variance(S, Q, r2, dof, rows)
        best = int(rows[np.argmin(trial)])
        if choice.chosen and 1.0 - np.sqrt(trial.min() / variance) < MIN_GAIN:
            choice.stopped = f"no frame left would lower the corner projection std by {MIN_GAIN:.0%}"
            break
        S, r2, dof, variance = S + pool.info[best], r2 + pool.r2[best], dof + pool.dof[best], float(trial.min())
        open_[best] = False
        index = pool.index[best]
        choice.chosen.append(index)
        verdicts[index] = (CHOSEN, f"chosen {_ordinal(len(choice.chosen))}: the corner projection std falls to "
                                   f"{np.sqrt(variance / 4):.2f} px")
        apart = _apart_px(pool.dense, best)
        for row in np.flatnonzero(open_ & (apart < duplicate_px)):
            open_[row] = False
            verdicts[pool.index[row]] = (DUPLICATE, f"near duplicate of {candidates[index].name} (its points are "
                                                    f"{apart[row]:.1f} px from that frame's; under {duplicate_px:.0f} px)")
    choice.corner_std_px = float(np.sqrt(variance / 4)) if choice.chosen else None
    rest = np.flatnonzero(open_)
    if len(rest):
        with_each = pool.corner_variance(S, Q, r2, dof, rest)
        for row, v in zip(rest, with_each):
            verdicts[pool.index[row]] = (NOT_CHOSEN, _not_chosen(100 * (1.0 - np.sqrt(v / variance))))
    for row in np.flatnonzero(~np.isfinite(pool.r2)):
        verdicts[pool.index[row]] = (NOT_CHOSEN, "not chosen: its pose could not be fitted at the first estimate")


def _not_chosen(gain_percent: float) -> str:
    """Why a frame left over was not chosen. The predicted std also scales with the residuals, so a frame
    whose corners fit worse than the chosen ones' can raise it."""
    if gain_percent >= 0:
        return f"not chosen: it would lower the corner projection std by only {gain_percent:.2f} %"
    return f"not chosen: it would raise the corner projection std by {-gain_percent:.2f} %"


def _evenly_spaced_choice(choice: FrameChoice, candidates, sharp, max_frames, warning) -> FrameChoice:
    verdicts = choice.verdicts
    picked = [sharp[k] for k in evenly_spaced(min(max_frames, len(sharp)), len(sharp))]
    for rank, i in enumerate(picked, 1):
        verdicts[i] = (CHOSEN, f"chosen {_ordinal(rank)} of {len(picked)} spread evenly over the clip")
    for i in sharp:
        if verdicts[i] is None:
            verdicts[i] = (NOT_CHOSEN, "not chosen: between the evenly spread frames")
    choice.chosen = picked
    choice.stopped = "frames were spread evenly"
    choice.warnings.append(warning)
    return choice
