"""Which of the movie clip's four lens models holds the calibration, and what it loses.

Blender's clip offers POLYNOMIAL, DIVISION, NUKE and BROWN. exchange/fidelity.py fits each to our
lens and measures the error in pixels; Build Scene and Set Clip Camera take the best one the user
allows (the panel's "Clip lens models"), and say what it costs. Judged over the trusted region: the
core's trusted mask when the calibration has quality figures, else the observed corners' hull.
"""
from __future__ import annotations

from ...core.types import Calibration

#: Blender's clip lens models, in the clip editor's order.
CLIP_MODELS = ("POLYNOMIAL", "DIVISION", "NUKE", "BROWN")


def trusted_region(cal: Calibration):
    """(H, W) bool, True where the lens is trusted (core/trust/quality.py), or None when the calibration has
    no quality figures (an older file, an import): the fidelity engine then uses the observed hull."""
    from ...core.trust.quality import trusted_mask

    return trusted_mask(cal)


def choose_clip_lens(cal: Calibration, allowed=CLIP_MODELS, sensor_mm: float = 36.0):
    """The best allowed clip model for `cal` (skew 0): an exchange.fidelity.ClipChoice.

    Raises:
        InputError: no model allowed.
    """
    from ...exchange.fidelity import best_clip_model

    return best_clip_model(cal, tuple(m for m in CLIP_MODELS if m in set(allowed)), trusted_region(cal), sensor_mm)
