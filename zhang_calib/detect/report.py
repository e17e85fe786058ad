"""What detection hands back: one PhotoRecord per photo, and the observations of the usable ones."""
from __future__ import annotations

from dataclasses import dataclass, field

from ..core.types import Observations
from ..core.views import PhotoRecord


@dataclass
class DetectionReport:
    """The result of ``detect_photos``.

    Attributes:
        observations: the usable views (detected, right size), in photo order; None when there are none
            (or the run was cancelled).
        photos: one record per photo that was looked at, in photo order.
        warnings: sentences for the user (an ambiguous pattern, photos left out).
        cancelled: the run was stopped before every photo was looked at.
        message: why nothing is usable, when nothing is.
    """

    observations: Observations | None
    photos: list[PhotoRecord]
    warnings: list[str] = field(default_factory=list)
    cancelled: bool = False
    message: str = ""

    def count(self, status: str) -> int:
        return sum(p.status == status for p in self.photos)

    def detected_paths(self) -> dict[str, str]:
        """{view name: photo path} of the photos that gave a view."""
        usable = set() if self.observations is None else {v.name for v in self.observations.views}
        return {p.view_name: p.path for p in self.photos if p.view_name in usable}

    def failures(self) -> dict[str, str]:
        """{view name: reason} of the photos that gave no view."""
        usable = set() if self.observations is None else {v.name for v in self.observations.views}
        return {p.view_name: p.reason for p in self.photos if p.view_name not in usable}

    def table(self) -> str:
        """The per-photo table the CLI prints: name, status, points, reason."""
        rows = [("name", "status", "points", "reason")]
        rows += [(p.view_name, p.label + (" (cached)" if p.cached else ""), str(p.point_count), p.reason)
                 for p in self.photos]
        widths = [max(len(r[i]) for r in rows) for i in range(3)]
        lines = [f"{r[0]:<{widths[0]}}  {r[1]:<{widths[1]}}  {r[2]:>{widths[2]}}  {r[3]}" for r in rows]
        return "\n".join(lines)

    def summary(self) -> str:
        """One line: how many photos gave a view (or why none did)."""
        if self.message:
            return self.message
        used = len(self.observations.views) if self.observations else 0
        text = f"pattern found in {used} of {len(self.photos)} photo(s)"
        return text + (" (cancelled)" if self.cancelled else "")
