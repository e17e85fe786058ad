"""Detections cached per photo, keyed by the file's content and the pattern settings.

Rerunning a calibration after adding two photos detects only those two. The key is the SHA-256 of
the photo's bytes, of the BoardSpec's JSON and of ``DETECTOR_VERSION`` (bumped whenever detection
changes its output), so renaming or moving a photo keeps its entry, and editing it does not.
"""
from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any

import cv2

from ..core.errors import InputError
from ..core.files import write_text
from ..core.patterns import BoardSpec

#: part of every key: change it when a detector change would make old entries wrong.
DETECTOR_VERSION = "4"


def default_cache_dir() -> Path:
    """``$XDG_CACHE_HOME/zhang_calib/detections`` (``~/.cache/...``; ``%LOCALAPPDATA%`` on Windows)."""
    base = os.environ.get("XDG_CACHE_HOME") or os.environ.get("LOCALAPPDATA") or Path.home() / ".cache"
    return Path(base) / "zhang_calib" / "detections"


def cache_key(data: bytes, spec: BoardSpec) -> str:
    digest = hashlib.sha256()
    digest.update(hashlib.sha256(data).digest())
    digest.update(json.dumps(spec.to_json(), sort_keys=True).encode())
    digest.update(f"{DETECTOR_VERSION} {cv2.__version__}".encode())
    return digest.hexdigest()


def load_entry(cache_dir: str | os.PathLike, key: str) -> dict[str, Any] | None:
    """The cached result for a key, or None (absent, or unreadable: then we simply detect again)."""
    try:
        return json.loads((Path(cache_dir) / f"{key}.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def store_entry(cache_dir: str | os.PathLike, key: str, entry: dict[str, Any]) -> None:
    """Write an entry atomically; a cache that cannot be written is not an error, only slower."""
    folder = Path(cache_dir)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        write_text(folder / f"{key}.json", json.dumps(entry))
    except (OSError, InputError):
        pass
