"""A clip (video or image sequence) to the observations of its best frames, fast and in bounded memory.

    report = detect_clip("shot.mp4", BoardSpec("chessboard", 9, 6, "25mm"), every=1, max_frames=60)
    report.observations   # the chosen frames, views named shot.mp4#0120 ...
    report.photos         # one PhotoRecord per frame read: detected (chosen), blurred, near duplicate, ...

How (docs/video.md):
1. The frames are read in order on a thread of their own (clip_source.py), a few frames ahead.
2. The board is found once by full detection, then tracked from frame to frame (tracking.py).
   Full detection runs again where tracking fails, and on every ``KEY_EVERY``-th frame read. While
   the board is lost, it is looked for on the next frame, then after 2, 4 ... up to
   ``MAX_SEARCH_GAP`` frames; for a chessboard most looks are a quick look (OpenCV's classic
   detector with its fast check on a 960 px copy), and only every ``FULL_SEARCH_EVERY``-th a full
   detection, so a stretch without the board costs little.
3. Each frame with a board gets its edge spread (sharpness.py) and is kept as points only: the
   pictures are dropped as soon as they are measured.
4. Frame choice (frame_choice.py) picks the frames to calibrate on and says why the others were
   left out.
5. Chessboards: the chosen frames are read once more and their corners placed by the point-symmetry
   fit, each with its precision, as a photo's are (chessboard.py): a chosen frame gives the corners
   that frame gives as a still, and the solve weighs them alike.
"""
from __future__ import annotations

import os
import re
import time
from dataclasses import dataclass, field

import cv2
import numpy as np

from ..core.options import CalibrationOptions
from ..core.errors import InputError
from ..core.lens import image_circle
from ..core.patterns import BoardSpec
from ..core.types import Board, Observations, View
from ..core.views import NOT_DETECTED, STATUS_LABELS, PhotoRecord
from .clip_source import Clip, ClipInfo, frame_view_name, open_clip
from .errors import BoardNotFoundError, DetectionCancelledError, NoUsablePhotosError
from .frame_choice import CHOSEN, DEFAULT_MAX_FRAMES, Candidate, FrameChoice, choose_frames
from .ordering import ambiguity
from .photo import detect_in_gray, place_chessboard, thumbnail
from .progress import Progress, is_cancelled
from .refine import downscale
from .report import DetectionReport
from .sharpness import edge_spread_px
from .tracking import TrackingCopy, half_window, track_board, trackable

#: full detection on every KEY_EVERY-th frame read, even while tracking holds.
KEY_EVERY = 120
#: while the board is lost, it is looked for at least on every MAX_SEARCH_GAP-th frame ...
MAX_SEARCH_GAP = 8
#: ... and every FULL_SEARCH_EVERY-th look is a full detection, the others a quick look (chessboards).
FULL_SEARCH_EVERY = 4
QUICK_LOOK_FLAGS = cv2.CALIB_CB_FAST_CHECK | cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
QUICK_LOOK_LONG_SIDE = 960
DETECTED_BY_SEARCH, TRACKED = "found by full detection", "tracked"


@dataclass
class FrameRecord:
    """What one frame gave: points (M, 2) pixels and ids (M,), or None with the reason; its edge
    spread and cornerSubPix half window, pixels. ``points`` are where the scan placed them
    (cornerSubPix); ``placed`` and ``std`` (M,) are a chosen chessboard frame's corners placed by
    the point-symmetry fit and their precision (px), the ones its view gets, else None.

    ``how`` is DETECTED_BY_SEARCH or TRACKED for frames with points; ``status`` is set for frames
    that could not be used at all (not detected, unreadable, wrong size).
    """

    number: int
    name: str
    points: np.ndarray | None = None
    ids: np.ndarray | None = None
    how: str = ""
    spread: float | None = None
    window: int | None = None
    status: str = ""
    reason: str = ""
    placed: np.ndarray | None = None
    std: np.ndarray | None = None

    def view(self) -> View:
        """The frame's view: its placed corners and their precision when it has them, else the scan's."""
        if self.placed is not None:
            return View(self.name, self.placed, self.ids, self.std)
        return View(self.name, self.points, self.ids)

    def candidate(self) -> Candidate:
        """The frame as frame choice weighs it (a frame with points)."""
        return Candidate(self.name, self.points, self.ids, self.spread, self.window)


@dataclass
class ScanStats:
    """Where the time went. ``key_frame_px`` is, per key frame where tracking and full detection
    both found the board, (frame number, edge spread px, the largest distance between the two, px).
    ``brightest`` is the per-pixel maximum of every frame's thumbnail (core/lens/image_circle.py)."""

    frames: int = 0
    searches: int = 0
    quick_looks: int = 0
    found_by_search: int = 0
    tracked: int = 0
    seconds: float = 0.0
    key_frame_px: list[tuple[int, float | None, float]] = field(default_factory=list)
    brightest: np.ndarray | None = None


@dataclass
class ClipDetectionReport(DetectionReport):
    """``DetectionReport`` for a clip: ``photos`` has one status per frame read, ``observations`` the
    chosen frames in clip order; also the clip, the frame choice and the scan's figures."""

    clip: ClipInfo | None = None
    choice: FrameChoice | None = None
    stats: ScanStats | None = None
    frames: list[FrameRecord] = field(default_factory=list)
    board: Board | None = None

    def observations_of(self, names: list[str]) -> Observations:
        """The observations of any frames with points, by view name (e.g. to compare other choices),
        at the scan's corners: every frame placed alike, as frame choice compared them (the chosen
        frames' placed corners are in ``observations``)."""
        by_name = {r.name: r for r in self.frames if r.points is not None}
        missing = [n for n in names if n not in by_name]
        if missing:
            raise InputError(f"no points for {', '.join(missing[:3])}" + (" ..." if len(missing) > 3 else ""))
        views = [View(n, by_name[n].points, by_name[n].ids) for n in names]
        return Observations(self.clip.image_size, self.board, views)

    def summary(self) -> str:
        if self.message:
            return self.message
        used = len(self.observations.views) if self.observations else 0
        counts = {s: self.count(s) for s in {p.status for p in self.photos}}
        parts = ", ".join(f"{n} {STATUS_LABELS[s]}" for s, n in sorted(counts.items()) if s != CHOSEN)
        text = f"{used} of {len(self.photos)} frames chosen" + (f" ({parts})" if parts else "")
        if self.choice is not None and self.choice.corner_std_px is not None:
            text += f"; corner projection std {self.choice.corner_std_px:.2f} px at the first estimate"
        return text

    def table(self) -> str:
        """Chosen frames one per row; runs of consecutive frames left out for one kind of reason, one row each."""
        rows = [("name", "status", "points", "reason")]
        run: list[PhotoRecord] = []

        def flush() -> None:
            if not run:
                return
            first, last = run[0], run[-1]
            name = first.view_name if len(run) == 1 else f"{first.view_name}-{last.view_name.rsplit('#', 1)[1]}"
            reason = first.reason if len(run) == 1 else f"{len(run)} frames; the first: {first.reason}"
            rows.append((name, first.label, str(first.point_count), reason))
            run.clear()

        for p in self.photos:
            if p.status == CHOSEN or (run and _kind(run[-1]) != _kind(p)):
                flush()
            if p.status == CHOSEN:
                rows.append((p.view_name, p.label, str(p.point_count), p.reason))
            else:
                run.append(p)
        flush()
        widths = [max(len(r[i]) for r in rows) for i in range(3)]
        return "\n".join(f"{r[0]:<{widths[0]}}  {r[1]:<{widths[1]}}  {r[2]:>{widths[2]}}  {r[3]}" for r in rows)


def _count(n: int, thing: str) -> str:
    return f"{n} {thing}{'' if n == 1 else 's'}"


def _kind(status: PhotoRecord) -> tuple[str, str]:
    """What a frame's row says, without its figures: consecutive frames of one kind share a table row."""
    verdict = status.reason.rsplit("; ", 1)[-1]
    return status.status, re.sub(r"[0-9.]+", "", verdict)[:24]


def _search(gray: np.ndarray, spec: BoardSpec):
    """Full detection: (points, ids, "") or (None, None, why). Its corners are placed by cornerSubPix
    alone, as tracking places the frames between (tracking.py): frames placed by two refiners would
    not be alike to frame choice, whose noise estimate comes from each frame's own residuals (mixed
    refiners halved the frames chosen on the test clip), and the symmetry fit costs about three times
    the scan's time per frame. Only the chosen frames are placed by it (`place_chosen`)."""
    try:
        points, ids = detect_in_gray(gray, spec, symmetry=False)
        return points, ids, ""
    except BoardNotFoundError as error:
        return None, None, str(error)
    except Exception as error:  # noqa: BLE001  (as detect_photo: one odd frame must not end the run)
        lines = str(error).strip().splitlines() or [type(error).__name__]
        return None, None, f"detection failed: {lines[-1]}"


def _quick_look(gray: np.ndarray, spec: BoardSpec) -> bool:
    """Is there a chessboard? OpenCV's classic detector with its fast check, on a copy of at most
    QUICK_LOOK_LONG_SIDE: 6 ms when it finds one, 55 ms when not, on a 1080p frame, against 190 and
    320 ms for full detection."""
    small, _ = downscale(gray, QUICK_LOOK_LONG_SIDE)
    found, _ = cv2.findChessboardCorners(small, spec.pattern_size, flags=QUICK_LOOK_FLAGS)
    return bool(found)


class _Scanner:
    """Tracks or detects the board frame after frame, deciding when full detection runs."""

    def __init__(self, clip: ClipInfo, spec: BoardSpec, key_every: int):
        self.clip, self.spec, self.key_every = clip, spec, key_every
        self.track = trackable(spec)
        self.previous: tuple[TrackingCopy, np.ndarray, np.ndarray] | None = None
        self.since_search = 0
        self.wait = 0  # frames left before the next look while the board is lost
        self.gap = 1
        self.looks = 0  # looks for the board since it was lost
        self.lost_at = ""
        self.stats = ScanStats()

    def frame(self, number: int, gray: np.ndarray) -> FrameRecord:
        name = frame_view_name(self.clip.name, number, self.clip.digits)
        copy = TrackingCopy.of(gray) if self.track else None
        if self.previous is None or copy is None:
            return self._look(number, name, gray, copy, "")
        last_copy, last_points, last_ids = self.previous
        points, why = track_board(last_copy, copy, last_points, last_ids, self.spec)
        if points is None:
            self.lost_at, self.looks, self.gap, self.wait = name, 0, 1, 0
            return self._look(number, name, gray, copy, why)
        if self.since_search + 1 < self.key_every:
            self.since_search += 1
            self.stats.tracked += 1
            return self._record(number, name, gray, copy, points, last_ids, TRACKED)
        found, found_ids, _ = self._search(gray)  # a key frame
        if found is None:  # tracked where full detection fails (tilted, blurred): keep it, look again later
            self.since_search = 0
            self.stats.tracked += 1
            return self._record(number, name, gray, copy, points, last_ids, TRACKED)
        if np.array_equal(found_ids, last_ids):
            self.stats.key_frame_px.append((number, edge_spread_px(gray, found, found_ids, self.spec),
                                            float(np.linalg.norm(found - points, axis=1).max())))
        return self._record(number, name, gray, copy, found, found_ids, DETECTED_BY_SEARCH)

    def _search(self, gray: np.ndarray):
        self.stats.searches += 1
        found, ids, why = _search(gray, self.spec)
        if found is not None:
            self.stats.found_by_search += 1
            self.since_search = 0
        return found, ids, why

    def _look(self, number: int, name: str, gray: np.ndarray, copy: TrackingCopy | None, why: str) -> FrameRecord:
        """The board is lost: look for it now, or wait. Looks come after 1, 2, 4 ... up to
        MAX_SEARCH_GAP frames; for a chessboard each is a quick look and every FULL_SEARCH_EVERY-th
        a full detection (a quick look that sees a board is followed by one at once); other patterns
        get a full detection every time."""
        self.previous = None
        if self.wait > 0:
            self.wait -= 1
            since = f"no board since {self.lost_at}" if self.lost_at else "no board seen yet"
            return FrameRecord(number, name, status=NOT_DETECTED,
                               reason=f"not searched: {since}; the next look is {self.wait + 1} frame(s) on")
        full = self.looks % FULL_SEARCH_EVERY == FULL_SEARCH_EVERY - 1 or self.spec.type != "chessboard"
        self.looks += 1
        if not full:
            self.stats.quick_looks += 1
            if not _quick_look(gray, self.spec):
                return self._missed(number, name, f"no chessboard in a quick look; a full detection runs on every "
                                                  f"{FULL_SEARCH_EVERY}th look")
        found, ids, search_why = self._search(gray)
        if found is None:
            return self._missed(number, name, search_why + (f" (tracking: {why})" if why else ""))
        self.gap, self.looks = 1, 0
        return self._record(number, name, gray, copy, found, ids, DETECTED_BY_SEARCH)

    def _missed(self, number: int, name: str, reason: str) -> FrameRecord:
        self.wait = self.gap - 1
        self.gap = min(2 * self.gap, MAX_SEARCH_GAP)
        return FrameRecord(number, name, status=NOT_DETECTED, reason=reason)

    def _record(self, number, name, gray, copy, points, ids, how) -> FrameRecord:
        self.previous = (copy, points, ids) if copy is not None else None
        ids = np.asarray(ids, int)
        window = half_window(self.spec, points, ids) if self.track else None
        return FrameRecord(number, name, points, ids, how, edge_spread_px(gray, points, ids, self.spec), window)


def scan_clip(clip: Clip, numbers: list[int], spec: BoardSpec, progress: Progress | None = None, cancel=None,
              key_every: int = KEY_EVERY) -> tuple[list[FrameRecord], ScanStats]:
    """Read the frames ``numbers`` of a clip and find the board in each (see the module docstring).

    Returns one FrameRecord per frame read, in clip order, and the scan's figures.
    Raises:
        DetectionCancelledError: ``cancel`` was set (its ``report`` holds the frames so far).
        InputError: the video is truncated or damaged.
    """
    scanner = _Scanner(clip.info, spec, key_every)
    records: list[FrameRecord] = []
    started = time.perf_counter()
    frames = clip.frames(numbers)
    try:
        for frame in frames:
            if is_cancelled(cancel):
                report = _report(clip, records, None, spec)
                raise DetectionCancelledError(f"detection cancelled after {len(records)} of {len(numbers)} frames",
                                              report)
            if frame.gray is None:
                scanner.previous = None
                name = frame_view_name(clip.info.name, frame.number, clip.info.digits)
                records.append(FrameRecord(frame.number, name, status=frame.status, reason=frame.problem))
            else:
                records.append(scanner.frame(frame.number, frame.gray))
                small = thumbnail(frame.gray)
                stats = scanner.stats
                stats.brightest = small if stats.brightest is None else np.maximum(stats.brightest, small)
            if progress is not None:
                progress(len(records), len(numbers), records[-1].name)
    finally:
        frames.close()  # stops the reading thread at once, also on cancel or error
    scanner.stats.frames = len(records)
    scanner.stats.seconds = time.perf_counter() - started
    return records, scanner.stats


def detect_clip(path: str | os.PathLike, spec: BoardSpec, *, every: int = 1, start: int | None = None,
                end: int | None = None, max_frames: int = DEFAULT_MAX_FRAMES,
                options: CalibrationOptions | None = None, progress: Progress | None = None, cancel=None,
                key_every: int = KEY_EVERY) -> ClipDetectionReport:
    """Detect the pattern through a clip and choose the frames to calibrate on.

    Args:
        path: a video file, a sequence pattern (``frames/####.png``) or a folder of numbered frames.
        spec: the pattern.
        every, start, end: read frames start..end (inclusive; video frames count from 0, sequence
            frames are the numbers in their names), every ``every``-th of them.
        max_frames: choose at most this many frames.
        options: the calibration's options; frame choice weighs frames by what they tell about the
            parameters these leave free.
        progress: called as progress(done, total, view name) after each frame read.
        cancel: a threading.Event (or a callable returning True) that stops the run.
        key_every: full detection on every key_every-th frame read, even while tracking holds.
    Returns:
        ClipDetectionReport: the chosen frames' observations and one status per frame read.
    Raises:
        InputError: an unreadable, truncated or unsupported clip, a frame range outside it, or
            ``every`` or ``max_frames`` under 1.
        NoUsablePhotosError: the board is in no frame (``error.report`` has the table).
        DetectionCancelledError: ``cancel`` was set.
    """
    if isinstance(max_frames, bool) or not isinstance(max_frames, (int, np.integer)) or max_frames < 1:
        raise InputError(f"--max-frames must be a whole number of frames, 1 or more, not {max_frames}")
    clip = open_clip(path)
    numbers = clip.frame_numbers(start, end, every)
    records, stats = scan_clip(clip, numbers, spec, progress, cancel, key_every)
    usable = [r for r in records if r.points is not None]
    if not usable:
        raise board_not_found(clip, records, spec, stats)
    candidates = [r.candidate() for r in usable]
    choice = choose_frames(candidates, spec.board(), clip.info.image_size, options, int(max_frames))
    place_chosen(clip, records, choice, spec, cancel)
    report = _report(clip, records, choice, spec, stats)
    if report.observations is None:
        raise NoUsablePhotosError(f"every frame of {clip.info.name} that shows the board is too blurred to use "
                                  f"(edges spread over more than {choice.blur_limit_px:.2f} px)", report)
    return report


def board_not_found(clip: Clip, records: list[FrameRecord], spec: BoardSpec, stats: ScanStats) -> NoUsablePhotosError:
    """The error for a clip in none of whose frames read the board was found, with its report."""
    looks = f"{_count(stats.searches, 'full detection')} and {_count(stats.quick_looks, 'quick look')}"
    return NoUsablePhotosError(f"the {spec.describe()} was not found in {clip.info.name} ({looks} in the "
                               f"{len(records)} frames read); check the pattern options (or --board)",
                               _report(clip, records, None, spec, stats))


def place_chosen(clip: Clip, records: list[FrameRecord], choice: FrameChoice, spec: BoardSpec, cancel=None) -> None:
    """Read the chosen frames of a chessboard once more (in one pass, in order) and place their corners
    by the point-symmetry fit, as `detect_points` places a photo's: sets each one's ``placed`` and
    ``std``. The fit starts from the scan's cornerSubPix corners; from a still's, it ends on the same
    corners (tests/test_video_detect.py). Other patterns keep the scan's points (their detectors have
    no other refiner), and so does a frame that cannot be read again.

    Raises:
        DetectionCancelledError: ``cancel`` was set (its ``report`` has every frame as detected).
    """
    if spec.type != "chessboard" or spec.markers:
        return
    usable = [r for r in records if r.points is not None]
    chosen = {r.number: r for r, (status, _) in zip(usable, choice.verdicts)
              if status == CHOSEN and len(r.ids) == spec.point_count}
    if not chosen:
        return
    frames = clip.frames(sorted(chosen))
    try:
        for frame in frames:
            if is_cancelled(cancel):
                raise DetectionCancelledError(f"detection cancelled while placing the {len(chosen)} chosen frames' "
                                              f"corners", _report(clip, records, None, spec))
            record = chosen[frame.number]
            if frame.gray is not None:
                record.placed, record.std = place_chessboard(frame.gray, record.points, spec)
    finally:
        frames.close()


def _report(clip: Clip, records: list[FrameRecord], choice: FrameChoice | None, spec: BoardSpec,
            stats: ScanStats | None = None) -> ClipDetectionReport:
    """The one place frame records become PhotoRecords and Views.

    A status's path is the video, or a sequence frame's own file. Without a choice (a cancelled
    run), every frame with points is reported as detected.
    """
    info = clip.info
    # choose_frames gave one verdict per frame with points, in clip order.
    verdicts = iter(choice.verdicts) if choice is not None else None
    statuses, chosen = [], []
    for r in records:
        path = clip.frame_path(r.number)
        if r.points is None:
            statuses.append(PhotoRecord(r.name, path, r.status, r.reason, info.image_size))
            continue
        found = f"{len(r.ids)} of {spec.point_count} points, {r.how}"
        status, reason = next(verdicts) if verdicts is not None else (CHOSEN, "")
        used = status == CHOSEN
        # The points stay in `frames`; a record carries them only for a view it gives.
        view = r.view()
        statuses.append(PhotoRecord(r.name, path, status, f"{found}; {reason}" if reason else found, info.image_size,
                                    view.image_points if used else np.zeros((0, 2)), r.ids if used else (),
                                    std_px=view.point_std_px if used else None))
        if used:
            chosen.append(view)
    circle = None
    if chosen and stats is not None and stats.brightest is not None:
        circle = image_circle.estimate([stats.brightest], info.image_size)
    observations = Observations(info.image_size, spec.board(), chosen, image_circle=circle) if chosen else None
    report = ClipDetectionReport(observations, statuses, clip=info, choice=choice, stats=stats, frames=records,
                                 board=spec.board())
    note = ambiguity(spec.type, spec.cols, spec.rows)
    if note:
        report.warnings.append(note)
    if choice is not None:
        report.warnings.extend(choice.warnings)
    return report
