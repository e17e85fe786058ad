"""Detect and calibrate, without bpy: the work the operators, `batch.py` and `cli/blend.py` share.

`run_detection` may run in a worker thread (it touches no Blender data); it reports each photo through
`on_photo` and stops between photos when `should_cancel()` turns true.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Callable

from ..core.errors import CalibrationError, NotEnoughDataError
from ..core.patterns import BoardSpec
from ..core.types import Calibration, Observations


@dataclass
class PhotoOutcome:
    """One photo's detection: `point_count` > 0 when found, else `reason` says why not."""

    path: str
    point_count: int = 0
    reason: str = ""


@dataclass
class DetectionRun:
    """Detections of a list of photos: the observations (found photos only) and every outcome."""

    observations: Observations | None
    outcomes: list[PhotoOutcome] = field(default_factory=list)
    cancelled: bool = False

    @property
    def failures(self) -> dict[str, str]:
        return {os.path.basename(o.path): o.reason for o in self.outcomes if not o.point_count}

    @property
    def photos(self) -> dict[str, str]:
        """{view name: path} of the photos that gave a view."""
        return {os.path.basename(o.path): o.path for o in self.outcomes if o.point_count}


def run_detection(paths: list[str], spec: BoardSpec,
                  on_photo: Callable[[int, PhotoOutcome], None] | None = None,
                  should_cancel: Callable[[], bool] | None = None) -> DetectionRun:
    """Detect the pattern in each photo, one at a time (so progress and cancelling are per photo)."""
    from ..detect import detect_photos  # OpenCV: imported only when detection runs

    views, outcomes, image_size, board = [], [], None, spec.board()
    cancelled = False
    for index, path in enumerate(paths):
        if should_cancel is not None and should_cancel():
            cancelled = True
            break
        outcome = PhotoOutcome(path)
        try:
            obs = detect_photos([path], spec)
            view = obs.views[0]
            if image_size is not None and tuple(obs.image_size) != tuple(image_size):
                raise CalibrationError(
                    f"is {obs.image_size[0]}x{obs.image_size[1]}, but the first photo is "
                    f"{image_size[0]}x{image_size[1]}; all photos must come from one camera set-up"
                )
            image_size = tuple(obs.image_size)
            board = obs.board
            views.append(view)
            outcome.point_count = len(view.point_ids)
        except CalibrationError as error:
            outcome.reason = str(error)
        outcomes.append(outcome)
        if on_photo is not None:
            on_photo(index, outcome)
    observations = Observations(image_size, board, views) if views else None
    return DetectionRun(observations, outcomes, cancelled)


def run_calibration(obs: Observations | None, options: dict,
                    progress: Callable[[str, float], None] | None = None) -> Calibration:
    """Calibrate with core.calibrate; `options` are CalibrationOptions keywords."""
    from ..core.calibrate import CalibrationOptions, calibrate

    if obs is None or not obs.views:
        raise NotEnoughDataError("no photo showed the pattern, so there is nothing to calibrate; check the "
                                 "pattern settings (counts are inner corners for a chessboard)")
    return calibrate(obs, CalibrationOptions(**options), progress)
