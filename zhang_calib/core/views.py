"""One record per photo (or video frame), and the one rule that names it.

A view's name is made once, by `view_names`, when its photos are listed. The same string then keys
the detection (`PhotoRecord.view_name`), the observations (`View.name`), the calibration
(`ViewResult.name`), the Blender panel's photo row (`view_name`) and the scene's camera (its
`zhang_calib_view` property). Nothing downstream derives a name again from a path.
"""
from __future__ import annotations

import base64
import collections
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .types import View

#: Detection outcomes, as stored everywhere (the Blender panel's status enum uses the same ids).
DETECTED = "DETECTED"
NOT_DETECTED = "NOT_DETECTED"
UNREADABLE = "UNREADABLE"
WRONG_SIZE = "WRONG_SIZE"
#: A clip's frames where the board was found but frame choice left the frame out (detect/frame_choice.py);
#: a chosen frame is DETECTED.
BLURRED = "BLURRED"
NEAR_DUPLICATE = "NEAR_DUPLICATE"
NOT_CHOSEN = "NOT_CHOSEN"
#: status id -> how it reads in tables and the panel.
STATUS_LABELS = {
    DETECTED: "detected",
    NOT_DETECTED: "not detected",
    UNREADABLE: "unreadable",
    WRONG_SIZE: "wrong size",
    BLURRED: "blurred",
    NEAR_DUPLICATE: "near duplicate",
    NOT_CHOSEN: "not chosen",
}


def view_names(paths: list[str | os.PathLike]) -> list[str]:
    """Each photo's view name: its file name, or ``folder/name`` where two folders hold that file name.

    Args:
        paths: the photos of one calibration, in order (no path twice).
    Returns:
        One unique name per path, in the same order.
    """
    paths = [Path(p) for p in paths]
    counts = collections.Counter(p.name for p in paths)
    names = [p.name if counts[p.name] == 1 else f"{p.parent.name}/{p.name}" for p in paths]
    if len(set(names)) != len(names):  # the same folder name in two places: fall back to the whole path
        names = [n if names.count(n) == 1 else str(p) for n, p in zip(names, paths)]
    return names


@dataclass
class PhotoRecord:
    """What detection found in one photo; plain data, so a worker process can hand it back.

    Attributes:
        view_name: the view's one name (`view_names`).
        path: the photo file.
        status: one of STATUS_LABELS.
        reason: why, in a sentence (for a detection: "54 of 54 points").
        image_size: (W, H) pixels as displayed (EXIF orientation applied); None if unreadable.
        points: (M, 2) float pixels, OpenCV's integer-centre convention; empty unless detected.
        ids: (M,) int indices into the board's points; empty unless detected.
        cached: the result came from the detection cache.
        std_px: (M,) each point's estimated precision, px (View.point_std_px), or None.
        thumbnail: (h, w) uint8 grey thumbnail of the photo (core/lens/image_circle.py: how the image
            circle is found), or None where the photo could not be read.
    """

    view_name: str
    path: str
    status: str = UNREADABLE
    reason: str = ""
    image_size: tuple[int, int] | None = None
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    ids: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    cached: bool = False
    std_px: np.ndarray | None = None
    thumbnail: np.ndarray | None = None

    def __post_init__(self):
        if self.status not in STATUS_LABELS:
            raise ValueError(f"unknown detection status {self.status!r}")
        self.points = np.asarray(self.points, dtype=float).reshape(-1, 2)
        self.ids = np.asarray(self.ids, dtype=int).reshape(-1)
        if self.image_size is not None:
            self.image_size = (int(self.image_size[0]), int(self.image_size[1]))
        if self.std_px is not None:
            self.std_px = np.asarray(self.std_px, dtype=float).reshape(-1)

    @property
    def detected(self) -> bool:
        return self.status == DETECTED

    @property
    def point_count(self) -> int:
        """How many points were found (0 unless detected)."""
        return len(self.ids) if self.detected else 0

    @property
    def label(self) -> str:
        return STATUS_LABELS[self.status]

    def view(self) -> View:
        """The observations' view of a detected photo."""
        return View(self.view_name, self.points, self.ids, self.std_px)

    def outcome(self) -> dict:
        """The detection's outcome as a cache entry stores it (no name or path: those are the caller's)."""
        out = {"status": self.status, "reason": self.reason,
               "image_size": None if self.image_size is None else list(self.image_size),
               "points": self.points.tolist(), "ids": self.ids.tolist()}
        if self.std_px is not None:
            out["std_px"] = self.std_px.tolist()
        if self.thumbnail is not None:
            thumbnail = np.ascontiguousarray(self.thumbnail, dtype=np.uint8)
            out["thumbnail"] = {"shape": list(thumbnail.shape), "grey": base64.b64encode(thumbnail.tobytes()).decode()}
        return out

    @classmethod
    def from_outcome(cls, view_name: str, path: str, outcome: dict, cached: bool = False) -> "PhotoRecord":
        """The record for a photo whose outcome came from `outcome()` (the detection cache)."""
        return cls(view_name, path, outcome["status"], outcome.get("reason", ""), outcome.get("image_size"),
                   outcome.get("points") or np.zeros((0, 2)), outcome.get("ids") or [], cached,
                   outcome.get("std_px"), _thumbnail(outcome.get("thumbnail")))


def _thumbnail(stored) -> np.ndarray | None:
    """A thumbnail from its cache entry ({"shape": [h, w], "grey": base64 bytes}); None if absent or damaged."""
    try:
        h, w = (int(n) for n in stored["shape"])
        return np.frombuffer(base64.b64decode(stored["grey"]), np.uint8).reshape(h, w).copy()
    except (TypeError, KeyError, ValueError):
        return None
