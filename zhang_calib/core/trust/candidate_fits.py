"""`auto`'s candidates fitted, in this process or on two cores.

Each candidate is fitted by core/solve/stages.py: `calibrate_model`; in a chain (none, radial2,
radial3, brown, brown4) each starts from the one before it, which skips the closed form's alternation
and most of the iterations. On two cores the chain is cut in two: this process fits the first part
while one worker process fits the second, its first model from its own closed form, and the wide
candidates likewise (division1 and division2 here, the fisheye there).

A worker process costs its start (a forkserver fork, and importing the solver: about a fifth of a
second on a quiet machine, more when the forkserver itself must start), so the pool is used only
where the fits take longer than that: POOL_MIN_POINTS points or more (bench/auto_speed.py measures
it). The pool is core/process_pool.py's: it starts with Ctrl-C held, so Ctrl-C is one line, and an
unfinished pool's worker is ended at once. Inside Blender no pool may start at all (its
sys.executable may not be a Python that can import the extension): `workers=1`, the default of
`calibrate`, never starts one.
"""
from __future__ import annotations

import os

from ..errors import CalibrationError
from ..options import CalibrationOptions, candidate_model
from ..solve.stages import calibrate_model
from ..types import Calibration, Observations

#: Below this many observed points in all views together (150 views of a 14 x 10 board; auto fits its
#: candidates on at most 150 views) the fits take too little for a second process to pay for its start.
POOL_MIN_POINTS = 20000


def candidate_options(options: CalibrationOptions, candidate: str) -> CalibrationOptions:
    """`options` for one candidate: its model, and only the fixed coefficients that model has; a
    "+warp" candidate frees the board's bow too (options.candidate_model)."""
    from ..lens.distortion import MODELS

    model, warp = candidate_model(candidate)
    fixed = {k: v for k, v in options.fixed.items() if k in ("fx", "fy", "skew", "cx", "cy") or k in MODELS[model]}
    values = options.to_json()
    values.update(model=model, fixed=fixed, board_warp=warp or options.board_warp)
    return CalibrationOptions.from_json(values)


def fit_chain(obs: Observations, options: CalibrationOptions, models: list[str], chained: bool,
              start: Calibration | None = None) -> list[tuple[str, Calibration | None, CalibrationError | None]]:
    """Fit `models` in turn, each (when `chained`) from the last one that fitted, the first from `start`
    or its closed form. Returns (model, calibration or None, the error that stopped it or None) each.
    A plain function of plain values: it runs in a worker process as it runs here."""
    out = []
    previous = start
    for model in models:
        try:
            cal = calibrate_model(obs, candidate_options(options, model), start=previous if chained else None,
                                  candidate=True)
        except CalibrationError as error:  # e.g. too few points for brown4's extra unknowns
            out.append((model, None, error))
            continue
        out.append((model, cal, None))
        previous = cal
    return out


def _points(obs: Observations) -> int:
    return sum(len(v.point_ids) for v in obs.views)


def fit_candidates(obs: Observations, options: CalibrationOptions, models: tuple[str, ...], chained: bool,
                   workers: int = 1, progress=None, share: tuple[float, float] = (0.0, 0.5)):
    """Fit `models` (module docstring) on up to `workers` processes.

    Returns:
        [(model, calibration or None, error or None)] in the order of `models`.
    """
    first, last = share

    def report(model: str, k: int) -> None:
        if progress is not None:
            progress(f"model {model}", first + (last - first) * k / max(len(models), 1))

    if workers <= 1 or len(models) < 2 or _points(obs) < POOL_MIN_POINTS:
        out = []
        previous = None
        for k, model in enumerate(models):
            report(model, k)
            [(name, cal, error)] = fit_chain(obs, options, [model], chained, previous)
            out.append((name, cal, error))
            previous = cal or previous
        return out
    half = (len(models) + 1) // 2
    here, there = list(models[:half]), list(models[half:])
    return _in_two(obs, options, here, there, chained, report)


def _in_two(obs, options, here, there, chained, report):
    """`here` fitted in this process while one worker fits `there`; Ctrl-C and errors end the worker."""
    # Imported here: multiprocessing is no cost of the calibrations that fit in this process alone.
    import concurrent.futures as futures
    import concurrent.futures.process  # noqa: F401  (futures.process.BrokenProcessPool)

    from ..process_pool import pool_context, sigint_held, stop_pool

    executor, finished = None, False
    try:
        with sigint_held():
            executor = futures.ProcessPoolExecutor(max_workers=1, mp_context=pool_context([__name__]),
                                                   initializer=_worker_init)
            pending = executor.submit(fit_chain, obs, options, there, chained)
        out = []
        previous = None
        for k, model in enumerate(here):
            report(model, k)
            [(name, cal, error)] = fit_chain(obs, options, [model], chained, previous)
            out.append((name, cal, error))
            previous = cal or previous
        report(there[0], len(here))
        try:
            out += pending.result()
        except futures.process.BrokenProcessPool:  # the worker died (out of memory, killed): fit here
            out += fit_chain(obs, options, there, chained)
        finished = True
        return out
    finally:
        if executor is not None:
            stop_pool(executor, finished=finished)


def _worker_init() -> None:
    """The worker leaves Ctrl-C to the main process (which ends it), and keeps its BLAS to one thread:
    the two processes already fill the two cores."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
