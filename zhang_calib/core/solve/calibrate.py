"""Zhang's method end to end: the one entry point, `calibrate(observations, options)`.

A named model is fitted by the stages of core/solve/stages.py; `auto` fits every candidate model that way,
cross-validates and keeps the simplest one within noise (core/trust/model_choice.py). A lens grid (straight-on
shots of a chart, `options.grid`) is solved by core/solve/grid.py. Then, unless the options say not to,
the even and the odd views are calibrated apart and compared with the stated uncertainty
(core/trust/repeatability.py).
"""
from __future__ import annotations

import numpy as np

from ..errors import CalibrationError
from ..trust import repeatability
from ..trust.candidate_fits import candidate_options
from ..trust.model_choice import calibrate_auto
from .grid import calibrate_grid
from ..options import AUTO, CalibrationOptions
from .stages import Progress, bow_check, calibrate_model
from ..types import Calibration, Observations


def calibrate(
    obs: Observations,
    options: CalibrationOptions | None = None,
    progress: Progress | None = None,
    start: Calibration | None = None,
    workers: int = 1,
) -> Calibration:
    """Calibrate a camera from the observations of a planar board (Zhang 2000).

    Args:
        obs: image size, board and per-view image points.
        options: model and constraints; CalibrationOptions() when None.
        progress: called as progress(stage, fraction in 0..1) between stages.
        start: an earlier calibration of the same views to start from (`seed_from`) instead of the
            closed form.
        workers: processes `auto` may fit its candidates on (core/trust/candidate_fits.py); 1, the
            default (and Blender's: it may start no process), fits them all here.
    Returns:
        the Calibration, with the closed-form values, standard deviations and per-point residuals.
    Raises:
        CalibrationError (InputError, NotEnoughDataError, DegenerateGeometryError, ConvergenceError)
        with a sentence for the user.
    """
    options = options or CalibrationOptions()
    if options.grid:  # straight-on shots of a chart: the lens grid (grid.py)
        return calibrate_grid(obs, options, progress)
    if options.model == AUTO:
        options.check()
        checked: dict = {}  # the chosen model's bow check, where auto ran it on this calibration already
        cal = calibrate_auto(obs, options, progress, workers, checked)
        used = candidate_options(options, cal.options["chosen_model"])
        used.board_warp = bool(cal.options.get("board_warp"))
        full = None
    else:
        solved: list = []
        cal = calibrate_model(obs, options, progress, start, solved=solved)
        used, full, checked = options, solved[0], {}
    if not used.board_warp:
        _report_bow(obs, used, cal, full, checked)
    if options.split_half:
        repeatability.add_to(cal, obs, full)
    return cal


def _report_bow(obs: Observations, options: CalibrationOptions, cal: Calibration, full=None,
                checked: dict | None = None) -> None:
    """A flat board's calibration says when the board seems bowed enough to matter (stages.bow_check).
    `checked`: {"record": the check's record} where it ran on `cal` with `options` already (auto's)."""
    if checked and "record" in checked:
        record = checked["record"]
    else:
        try:
            record = bow_check(obs, options, cal, full)
        except (CalibrationError, np.linalg.LinAlgError):  # the check only adds a note; never the calibration's end
            return
    if record is None:
        return
    cal.quality["board_warp"] = record
    if "warning" in record:
        cal.warnings.append(record["warning"])
