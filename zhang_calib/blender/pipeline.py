"""Detect and calibrate, without bpy: the work the operators, `batch.py` and `cli/blend.py` share.

`run_detection` may run in a worker thread (it touches no Blender data); it reports each photo through
`progress` and stops between photos when `cancel` is set.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Callable

from ..core.errors import NotEnoughDataError
from ..core.patterns import BoardSpec
from ..core.types import Calibration, Observations


@dataclass
class PhotoOutcome:
    """One photo's detection: `point_count` > 0 when found, else `reason` says why not."""

    path: str
    name: str
    point_count: int = 0
    reason: str = ""


@dataclass
class DetectionRun:
    """Detections of a list of photos: the observations (usable photos only) and every outcome."""

    observations: Observations | None
    outcomes: list[PhotoOutcome] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    cancelled: bool = False
    #: detection's own sentence when no photo was usable
    nothing_found: str = ""

    @property
    def failures(self) -> dict[str, str]:
        return {o.name: o.reason for o in self.outcomes if not o.point_count}

    @property
    def photos(self) -> dict[str, str]:
        """{view name: absolute path} of the photos that gave a view."""
        return {o.name: o.path for o in self.outcomes if o.point_count}

    def summary(self) -> str:
        if self.nothing_found:
            return self.nothing_found
        found = sum(1 for o in self.outcomes if o.point_count)
        text = f"pattern found in {found} of {len(self.outcomes)} photo(s)"
        return text + (" (cancelled)" if self.cancelled else "")


def run_detection(paths: list[str], spec: BoardSpec,
                  progress: Callable[[int, int, str], None] | None = None,
                  cancel=None) -> DetectionRun:
    """Detect the pattern in photos (files or folders) with zhang_calib.detect, in this process.

    Args:
        progress: progress(done, total, photo name) after each photo.
        cancel: a threading.Event (or callable) checked between photos.
    Returns:
        the run; `observations` is None when no photo was usable (each outcome says why).
    Raises:
        InputError: a path that does not exist, or no files at all.
    """
    from ..detect import DetectionCancelledError, NoUsablePhotosError, default_cache_dir, detect_photos

    cancelled, nothing_found = False, ""
    try:
        # One worker: inside Blender a process pool would have to spawn Blender's own interpreter.
        # The user's detection cache, shared with the command line: after adding photos, Detect
        # only looks at the new ones.
        report = detect_photos(paths, spec, progress=progress, cancel=cancel, workers=1,
                               cache_dir=default_cache_dir())
    except DetectionCancelledError as error:
        report, cancelled = error.report, True
    except NoUsablePhotosError as error:
        report, nothing_found = error.report, str(error)
    outcomes = [PhotoOutcome(os.path.abspath(p.path), p.name, p.points if p.status == "detected" else 0,
                             "" if p.status == "detected" else p.reason)
                for p in report.photos]
    observations = None if cancelled else report.observations
    return DetectionRun(observations, outcomes, list(report.warnings), cancelled, nothing_found)


def run_calibration(obs: Observations | None, options: dict,
                    progress: Callable[[str, float], None] | None = None) -> Calibration:
    """Calibrate with core.calibrate; `options` are CalibrationOptions keywords."""
    from ..core.calibrate import CalibrationOptions, calibrate

    if obs is None or not obs.views:
        raise NotEnoughDataError("no photo showed the pattern, so there is nothing to calibrate; check the "
                                 "pattern settings (counts are inner corners for a chessboard)")
    return calibrate(obs, CalibrationOptions(**options), progress)
