"""A one-line progress bar on a terminal, for long detections. Silent when stderr is not a terminal."""
from __future__ import annotations

import sys


class ProgressBar:
    """Callable as progress(done, total, name), the callback detection takes."""

    def __init__(self, label: str, stream=None, width: int = 30):
        self.label = label
        self.stream = stream or sys.stderr
        self.width = width
        self.enabled = hasattr(self.stream, "isatty") and self.stream.isatty()

    def __call__(self, done: int, total: int, name: str = "") -> None:
        if not self.enabled or total <= 0:
            return
        filled = int(self.width * done / total)
        bar = "#" * filled + "-" * (self.width - filled)
        self.stream.write(f"\r{self.label} [{bar}] {done}/{total} {name[:30]:<30}")
        if done >= total:
            self.stream.write("\n")
        self.stream.flush()
