"""Detection's errors: per photo (turned into a status in the report) and for the whole run."""
from __future__ import annotations

from ..core.errors import CalibrationError, NotEnoughDataError


class BoardNotFoundError(CalibrationError):
    """This photo does not show the pattern well enough; the message says why. Becomes "not detected"."""


class NoUsablePhotosError(NotEnoughDataError):
    """No photo gave a usable view. ``report`` holds the per-photo statuses, for the table."""

    def __init__(self, message: str, report=None):
        super().__init__(message)
        self.report = report


class DetectionCancelledError(CalibrationError):
    """The user cancelled; ``report`` holds what was detected before that."""

    def __init__(self, message: str, report=None):
        super().__init__(message)
        self.report = report
