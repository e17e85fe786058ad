"""How large an ST map may be, checked before a single pixel is allocated.

A map holds 4 float32 channels and takes a few times that while it is computed: 100 megapixels
(an 8K plate with a 1.3 overscan is 56) is about 1.6 GB written and a few GB at work. A size beyond
that is a typo (100000 x 100000 asked for 74 GiB; --overscan 1e6 for exabytes) or wants the limit
raised on purpose.
"""
from __future__ import annotations

from ..errors import InputError
from .overscan import overscan_camera
from ..types import Calibration

#: The default limit on a map's output pixels, in millions.
MAX_MAP_MEGAPIXELS = 100.0


def map_sizes(cal: Calibration, overscan) -> tuple[tuple[int, int], tuple[int, int]]:
    """((W, H) of the plate, (W_o, H_o) of the overscanned ideal image) for `overscan` ("auto", a
    factor, or an OverscanCamera), without building any map."""
    camera = overscan if hasattr(overscan, "size") else overscan_camera(cal, overscan)
    return tuple(int(v) for v in cal.image_size), tuple(int(v) for v in camera.size)


def check_map_size(cal: Calibration, overscan, max_megapixels: float = MAX_MAP_MEGAPIXELS) -> None:
    """Raise an InputError when either map of `cal` at `overscan` would exceed `max_megapixels`."""
    if not max_megapixels > 0:
        raise InputError(f"the map size limit must be a positive number of megapixels, not {max_megapixels!r}")
    for w, h in map_sizes(cal, overscan):
        if w * h > max_megapixels * 1e6:
            raise InputError(
                f"this map would be {w} x {h} px ({w * h / 1e6:.4g} megapixels, about {16 * w * h / 2**30:.3g} GiB), "
                f"over the limit of {max_megapixels:g} megapixels: check the image size and the overscan, or raise "
                "the limit with --max-megapixels"
            )
