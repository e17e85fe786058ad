"""Detect and calibrate, without bpy: the work the operators, `batch.py` and `cli/blend.py` share.

`run_detection` may run in a worker thread (it touches no Blender data); it reports each photo through
`progress` and stops between photos when `cancel` is set.
"""
from __future__ import annotations

from typing import Callable

from ..core.errors import NotEnoughDataError
from ..core.patterns import BoardSpec
from ..core.types import Calibration, Observations


def run_detection(paths: list[str], spec: BoardSpec,
                  progress: Callable[[int, int, str], None] | None = None,
                  cancel=None):
    """Detect the pattern in photos (files or folders) with zhang_calib.detect, in this process.

    Args:
        progress: progress(done, total, view name) after each photo.
        cancel: a threading.Event (or callable) checked between photos.
    Returns:
        the DetectionReport; `observations` is None when no photo was usable (`message` says why, each
        record too) or the run was cancelled (`cancelled`).
    Raises:
        InputError: a path that does not exist, or no files at all.
    """
    from ..detect import DetectionCancelledError, NoUsablePhotosError, default_cache_dir, detect_photos

    try:
        # One worker: inside Blender a process pool would have to spawn Blender's own interpreter.
        # The user's detection cache, shared with the command line: after adding photos, Detect
        # only looks at the new ones.
        return detect_photos(paths, spec, progress=progress, cancel=cancel, workers=1,
                             cache_dir=default_cache_dir())
    except (DetectionCancelledError, NoUsablePhotosError) as error:
        return error.report


def run_clip_detection(path: str, spec: BoardSpec, numbers: tuple[int, int], options, max_frames: int,
                       still_folder: str, progress: Callable[[int, int, str], None] | None = None, cancel=None,
                       every: int = 1):
    """Detect the pattern in a clip's frames `numbers` (first, last; detect_clip's numbering; every
    `every`-th), choose the frames to calibrate on for `options`, and write the chosen frames' stills
    into `still_folder`.

    Returns:
        (the ClipDetectionReport, {view name: still path} of the chosen frames); the report's
        `observations` is None when no frame was usable or the run was cancelled (nothing is kept
        of a cancelled run), and then there are no stills.
    """
    from ..detect import DetectionCancelledError, NoUsablePhotosError, detect_clip
    from ..detect.clip_stills import still_paths
    from .active_clip import view_number

    try:
        report = detect_clip(path, spec, every=every, start=numbers[0], end=numbers[1], max_frames=max_frames,
                             options=options, progress=progress, cancel=cancel)
    except NoUsablePhotosError as error:
        return error.report, {}
    except DetectionCancelledError as error:
        # No frames were chosen yet: what was read is not kept (it would be every frame with a board).
        error.report.cancelled, error.report.observations, error.report.message = True, None, str(error)
        return error.report, {}
    names = [v.name for v in report.observations.views]
    by_number = still_paths(path, [view_number(n) for n in names], still_folder)
    return report, {n: by_number[view_number(n)] for n in names}


def run_calibration(obs: Observations | None, options,
                    progress: Callable[[str, float], None] | None = None) -> Calibration:
    """Calibrate with core.solve.calibrate; `options` is a CalibrationOptions."""
    from ..core.solve.calibrate import calibrate

    if obs is None or not obs.views:
        raise NotEnoughDataError("no photo showed the pattern, so there is nothing to calibrate; check the "
                                 "pattern settings (counts are inner corners for a chessboard)")
    return calibrate(obs, options, progress)
