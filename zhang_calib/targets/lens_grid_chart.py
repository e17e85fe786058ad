"""A lens-grid chart: a marked chessboard sized to fill a stated frame at a stated distance, and past it.

A lens grid (docs/lens-grid.md) is shot straight-on with the chart filling the frame, so that the grid
reaches the frame's corners, where the distortion is largest. The chart is therefore made larger than the
view, by `margin` of it each way (a barrel lens pulls the corners in, and nobody frames to the
millimetre), and carries OpenCV's marker dots in its middle, so that the part of it a frame shows is
still numbered (detect/marked_chessboard.py).

At distance D a lens of focal length F on a sensor area S wide sees D S / F across (a pinhole's view:
the distortion only moves it a little) and that times H / W down. The square is that width over
`squares_across`, so the frame spans about `squares_across` squares.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..core.errors import InputError
from ..core.patterns import BoardSpec
from ..core.validation import check_sensor_mm, pixel_size

#: How far past the view the chart reaches, each way, as a share of the view.
DEFAULT_MARGIN = 0.15
#: The squares across the frame: 30 gives 31 corners across, as a lens grid is usually shot.
DEFAULT_SQUARES_ACROSS = 30


@dataclass(frozen=True)
class ChartPlan:
    """A lens-grid chart and what it was made for.

    Attributes:
        spec: the marked chessboard.
        view_m: (width, height) of what the frame sees at the distance, metres.
        chart_m: (width, height) of the printed pattern, metres.
    """

    spec: BoardSpec
    view_m: tuple[float, float]
    chart_m: tuple[float, float]

    def describe(self) -> str:
        (vw, vh), (cw, ch) = self.view_m, self.chart_m
        return (f"the frame sees {vw:.3f} x {vh:.3f} m there; the chart is {cw:.3f} x {ch:.3f} m, "
                f"{self.spec.cols} x {self.spec.rows} inner corners of {self.spec.square * 1000:.2f} mm")


def lens_grid_chart(focal_mm: float, sensor_mm: float, distance_m: float, image_size,
                    squares_across: int = DEFAULT_SQUARES_ACROSS, margin: float = DEFAULT_MARGIN) -> ChartPlan:
    """The chart (module docstring) for a lens of `focal_mm` on a sensor area `sensor_mm` wide, whose
    image is `image_size` (W, H) pixels, at `distance_m` from the chart.

    Raises:
        InputError: a value that is no lens, frame or distance.
    """
    for name, value in (("focal length", focal_mm), ("distance", distance_m)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise InputError(f"the {name} must be a positive number, not {value!r}")
    check_sensor_mm(sensor_mm, "--sensor-mm")
    width, height = pixel_size(image_size, "--image-size")
    if not (isinstance(squares_across, int) and squares_across >= 6):
        raise InputError(f"--squares-across must be a whole number, 6 or more, not {squares_across!r}")
    if not 0 <= margin <= 1:
        raise InputError(f"the margin must be between 0 and 1 of the view, not {margin!r}")
    view_w = distance_m * sensor_mm / focal_mm
    view_h = view_w * height / width
    square = view_w / squares_across
    # Inner corners: the squares the chart spans, minus one (the outer squares close the pattern).
    cols = math.ceil(view_w * (1 + 2 * margin) / square) - 1
    rows = math.ceil(view_h * (1 + 2 * margin) / square) - 1
    spec = BoardSpec("chessboard", cols, rows, square, markers=True)
    return ChartPlan(spec, (view_w, view_h), ((cols + 1) * square, (rows + 1) * square))
