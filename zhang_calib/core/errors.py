"""The one family of errors the calibration core raises.

Every message is a sentence a user can act on. The CLI prints it and exits non-zero; the Blender
operators turn it into ``self.report({'ERROR'}, ...)``.
"""


class CalibrationError(Exception):
    """Base class: anything the user can fix by changing the input or the options."""


class InputError(CalibrationError):
    """The observations are malformed: NaN, mismatched counts, unknown names, bad files."""


class NotEnoughDataError(CalibrationError):
    """Too few views, or too few (or collinear) points in a view, for the chosen options."""


class DegenerateGeometryError(CalibrationError):
    """The views do not constrain the parameters: parallel boards, pure translation, a flat Jacobian."""


class NoPinholeCameraError(DegenerateGeometryError):
    """Zhang's closed form finds no pinhole camera that explains the homographies: views too similar or
    too noisy, or boards bent by a strong lens distortion (calibrate then starts from an equidistant lens)."""


#: What a user reads when the boards' orientations do not vary enough to fix the intrinsics.
PARALLEL_BOARDS = ("the views do not constrain the intrinsics: the boards look parallel to each other or the "
                   "camera only translated; tilt the board differently (by 20 degrees or more) between photos")


class ConvergenceError(CalibrationError):
    """The nonlinear refinement did not converge to a usable minimum."""
