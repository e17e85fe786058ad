"""A rig's clips, one per camera, detected together so that the frames each camera calibrates on are
instants the others saw too.

A single clip's frames are chosen for what they tell about its lens (frame_choice.py). Chosen camera by
camera, two cameras of a rig would keep different frames, and a rig is tied together only by the instants
two cameras share (core/rig/pairing.py pairs a clip's frames by number). So, per camera:

1. every frame read is scanned, as for one clip (video.scan_clip);
2. the frames that camera chooses from are those another camera found the board in too (all of its own
   frames where fewer than three are shared: the lens still needs its views);
3. a frame any camera chose is then used by every camera that found the board in it sharply: its own
   choice, plus the instants the others chose. A camera thus keeps up to `max_frames` of its own choice
   and the frames the others add.
"""
from __future__ import annotations

import os

from ..core.options import CalibrationOptions
from ..core.patterns import BoardSpec
from ..core.views import BLURRED, NEAR_DUPLICATE, NOT_CHOSEN
from .clip_source import open_clip
from .errors import NoUsablePhotosError
from .frame_choice import CHOSEN, DEFAULT_MAX_FRAMES, FrameChoice, choose_frames
from .progress import Progress
from .video import KEY_EVERY, ClipDetectionReport, _report, board_not_found, place_chosen, scan_clip

#: Fewer shared frames than this, and a camera chooses from all of its own (its lens needs views).
MIN_SHARED = 3
#: The verdicts a frame chosen by another camera does not override: this camera's view of it is unusable.
UNUSABLE = (BLURRED, NEAR_DUPLICATE)


def detect_rig_clips(paths: list[str | os.PathLike], spec: BoardSpec, *, every: int = 1, start: int | None = None,
                     end: int | None = None, max_frames: int = DEFAULT_MAX_FRAMES,
                     options: list[CalibrationOptions | None] | None = None, names: list[str] | None = None,
                     progress: Progress | None = None, cancel=None) -> list[ClipDetectionReport]:
    """Detect the pattern through each camera's clip and choose the frames jointly (module docstring).

    Args:
        paths: one clip per camera (a video file, a sequence pattern or a folder of numbered frames).
        spec, every, start, end, max_frames, progress, cancel: as for video.detect_clip, for every clip.
        options: each camera's calibration options (its frames are chosen for them).
        names: the cameras' names, for the reasons given to frames another camera chose.
    Returns:
        one ClipDetectionReport per clip, in order.
    Raises:
        as video.detect_clip, for the first clip whose board is found nowhere.
    """
    options = options or [None] * len(paths)
    names = names or [os.path.basename(os.fspath(p)) for p in paths]
    clips = [open_clip(path) for path in paths]
    scans = [scan_clip(clip, clip.frame_numbers(start, end, every), spec, progress, cancel, KEY_EVERY)
             for clip in clips]
    in_order = [[r.number for r in records if r.points is not None] for records, _ in scans]
    found = [set(numbers) for numbers in in_order]
    for clip, (records, stats), numbers in zip(clips, scans, found):
        if not numbers:
            raise board_not_found(clip, records, spec, stats)
    own_choices, choices = [], []
    for k, (clip, (records, _)) in enumerate(zip(clips, scans)):
        shared = set().union(*(found[j] for j in range(len(clips)) if j != k)) & found[k]
        pool = shared if len(shared) >= MIN_SHARED else found[k]
        usable = [r for r in records if r.number in pool]
        candidates = [r.candidate() for r in usable]
        choice = choose_frames(candidates, spec.board(), clip.info.image_size, options[k], int(max_frames))
        own_choices.append({r.number: verdict for r, verdict in zip(usable, choice.verdicts)})
        choices.append(choice)
    reports = []
    for clip, (records, stats), verdicts, base in zip(clips, scans, joint_verdicts(own_choices, in_order, names),
                                                      choices):
        joint = FrameChoice([i for i, (status, _) in enumerate(verdicts) if status == CHOSEN], verdicts,
                            base.blur_limit_px, base.corner_std_px, base.first_estimate, base.stopped, base.warnings)
        place_chosen(clip, records, joint, spec, cancel)
        report = _report(clip, records, joint, spec, stats)
        if report.observations is None:
            raise NoUsablePhotosError(f"every frame of {clip.info.name} that shows the board is too blurred to use",
                                      report)
        reports.append(report)
    return reports


def joint_verdicts(own: list[dict], found: list[list[int]], names: list[str]) -> list[list[tuple[str, str]]]:
    """Each camera's verdicts on the frames it found the board in (in `found` order): its own choice, and
    CHOSEN for a frame another camera chose, unless this camera's view of it is unusable.

    Args:
        own: per camera, {frame number: (status, reason)} of its own choice (the frames it chose from).
        found: per camera, the numbers of the frames it found the board in, in clip order.
        names: the cameras' names.
    """
    chosen_by = {}
    for name, verdicts in zip(names, own):
        for number, (status, _) in verdicts.items():
            if status == CHOSEN:
                chosen_by.setdefault(number, name)
    joint = []
    for mine, numbers in zip(own, found):
        out = []
        for number in numbers:
            verdict = mine.get(number)
            if verdict is not None and (verdict[0] == CHOSEN or verdict[0] in UNUSABLE):
                out.append(verdict)
            elif number in chosen_by:
                out.append((CHOSEN, f"chosen with camera {chosen_by[number]}: an instant both saw"))
            elif verdict is not None:
                out.append(verdict)
            else:
                out.append((NOT_CHOSEN, "not chosen: no other camera saw the board at this frame"))
        joint.append(out)
    return joint
