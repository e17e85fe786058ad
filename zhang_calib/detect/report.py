"""What detection hands back: per-photo statuses, and the observations of the usable photos."""
from __future__ import annotations

from dataclasses import dataclass, field

from ..core.types import Observations


@dataclass
class PhotoStatus:
    """One photo's outcome.

    Attributes:
        name: the view name (the file name, e.g. ``left01.jpg``).
        path: the file.
        status: "detected", "not detected", "unreadable" or "wrong size".
        points: how many points were found (0 unless detected).
        reason: why, in a sentence (for detected: "54 of 54 points").
        image_size: (W, H) pixels as displayed (EXIF orientation applied), None if unreadable.
        cached: the result came from the detection cache.
    """

    name: str
    path: str
    status: str
    points: int
    reason: str
    image_size: tuple[int, int] | None = None
    cached: bool = False


@dataclass
class DetectionReport:
    """The result of ``detect_photos``.

    Attributes:
        observations: the usable views (detected, right size), in photo order; None when there are none.
        photos: one status per photo, in photo order.
        warnings: sentences for the user (an ambiguous pattern, photos left out).
    """

    observations: Observations | None
    photos: list[PhotoStatus]
    warnings: list[str] = field(default_factory=list)

    def count(self, status: str) -> int:
        return sum(p.status == status for p in self.photos)

    def table(self) -> str:
        """The per-photo table the CLI prints: name, status, points, reason."""
        rows = [("name", "status", "points", "reason")]
        rows += [(p.name, p.status + (" (cached)" if p.cached else ""), str(p.points), p.reason) for p in self.photos]
        widths = [max(len(r[i]) for r in rows) for i in range(3)]
        lines = [f"{r[0]:<{widths[0]}}  {r[1]:<{widths[1]}}  {r[2]:>{widths[2]}}  {r[3]}" for r in rows]
        return "\n".join(lines)

    def summary(self) -> str:
        used = len(self.observations.views) if self.observations else 0
        return f"{used} of {len(self.photos)} photos usable"
