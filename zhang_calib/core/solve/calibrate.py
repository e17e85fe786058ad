"""Zhang's method end to end: the one entry point, `calibrate(observations, options)`.

A named model is fitted by the stages of core/solve/stages.py; `auto` fits every candidate model that way,
cross-validates and keeps the simplest one within noise (core/trust/model_choice.py).
"""
from __future__ import annotations

from ..trust.model_choice import calibrate_auto
from ..options import AUTO, CalibrationOptions
from .stages import Progress, calibrate_model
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
    if options.model == AUTO:
        options.check()
        return calibrate_auto(obs, options, progress, workers)
    return calibrate_model(obs, options, progress, start)
