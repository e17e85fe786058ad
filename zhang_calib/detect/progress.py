"""How long detection reports on itself and is stopped: the progress callback and the cancel flag,
shared by photos (batch.py) and clips (video.py)."""
from __future__ import annotations

from typing import Any, Callable

#: Called as progress(done, total, name) after each photo or frame.
Progress = Callable[[int, int, str], Any]


def is_cancelled(cancel) -> bool:
    """True when `cancel` (a threading.Event, any callable returning True, or None) says stop."""
    if cancel is None:
        return False
    is_set = getattr(cancel, "is_set", None)
    return bool(is_set() if is_set else cancel())
