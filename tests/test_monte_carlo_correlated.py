"""Standard deviations that survive errors the views share: over 100 fresh scenes of 20 views each
(random poses, 0.2 px noise, model brown), each parameter's spread against the RMS of the std stated.

Three errors that many corners share (core/synthetic.py: correlated_scene): a board bowed by 0.5 mm
and by 2 mm, a per-view corner bias of 0.5 px, a board moved by 0.5 mm between the two exposures of
each photo. The std reported must cover the spread within 25% (a std from 100 draws is itself good to
about 7%), where pixel noise alone is short by more than that; on clean scenes the reported std must
stay within 10% of pixel noise's. The seeds are those of bench/repeatability.py, whose table
docs/theory.md quotes.
"""
import numpy as np
import pytest

from zhang_calib.core.synthetic import correlated_monte_carlo

NAMES = ["fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"]
TRIALS = 100
CASES = {"bowed board 0.5 mm": ("bowed board", 0.0005), "bowed board 2 mm": ("bowed board", 0.002),
         "view bias 0.5 px": ("view bias", 0.5), "moved board 0.5 mm": ("moved board", 0.0005)}


def _ratios(run):
    """spread / RMS of the std, per parameter: of pixel noise alone, and reported."""
    spread = run["estimates"].std(axis=0, ddof=1)
    rms = lambda a: np.sqrt(np.mean(a ** 2, axis=0))  # noqa: E731
    return spread / rms(run["pixel_noise"]), spread / rms(run["reported"])


@pytest.mark.slow
@pytest.mark.parametrize("case", list(CASES))
def test_the_reported_std_covers_the_spread_where_pixel_noise_alone_does_not(case):
    today, reported = _ratios(correlated_monte_carlo(*CASES[case], TRIALS, NAMES))
    # Reported within 25% of the spread, every parameter: spread / std between 1 / 1.25 and 1.25.
    assert np.all((reported > 0.8) & (reported < 1.25)), dict(zip(NAMES, reported.round(2)))
    # Pixel noise alone is short by more than 25% on the principal point, and on most parameters.
    assert today[NAMES.index("cx")] > 1.25 and today[NAMES.index("cy")] > 1.25, dict(zip(NAMES, today.round(2)))
    assert np.sum(today > 1.25) >= 5, dict(zip(NAMES, today.round(2)))


@pytest.mark.slow
def test_clean_scenes_keep_the_pixel_noise_std():
    run = correlated_monte_carlo(None, 0.0, TRIALS, NAMES)
    ratio = run["reported"] / run["pixel_noise"]
    assert np.median(ratio) == pytest.approx(1.0, abs=1e-9)
    assert np.all(np.abs(ratio.mean(axis=0) - 1) < 0.1), dict(zip(NAMES, ratio.mean(axis=0).round(3)))
    today, reported = _ratios(run)
    assert np.all(np.abs(reported / today - 1) < 0.1)
