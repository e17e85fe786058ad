"""The panel's settings turned into core values, once (the operators never hand a PropertyGroup on).

Also the per-photo bookkeeping: which photos are included, and their status after detection and
calibration.
"""
from __future__ import annotations

import os

from ..core.calibrate import parse_fixed
from ..core.errors import InputError
from ..core.patterns import BoardSpec

PHOTO_EXTENSIONS = (".jpg", ".jpeg", ".png", ".tif", ".tiff", ".bmp", ".exr", ".webp")


def _metres(value: float) -> float:
    # Blender stores float32: 25 mm reads back as 0.02500000037. Round to 0.1 um, far below any print.
    return round(float(value), 7)


def board_spec(settings) -> BoardSpec:
    """The BoardSpec the panel describes (InputError with a sentence when it is not a valid pattern)."""
    square = _metres(settings.square)
    marker = _metres(settings.marker) if settings.marker > 0 else None
    if settings.pattern == "charuco":
        return BoardSpec("charuco", settings.cols, settings.rows, square, marker,
                         settings.dictionary, settings.legacy)
    if settings.pattern == "chessboard":
        marker = None
    return BoardSpec(settings.pattern, settings.cols, settings.rows, square, marker)


def apply_board_spec(settings, spec: BoardSpec) -> None:
    """Show a BoardSpec (from a board.json) in the panel."""
    settings.pattern = spec.type
    settings.cols, settings.rows = spec.cols, spec.rows
    settings.square = spec.square
    settings.marker = spec.marker or 0.0
    if spec.dictionary:
        settings.dictionary = spec.dictionary
    settings.legacy = bool(spec.legacy)


def calibration_options(settings) -> dict:
    """Keyword arguments for core.calibrate.CalibrationOptions."""
    return {
        "model": settings.model,
        "free_skew": bool(settings.free_skew),
        "fix_aspect": bool(settings.fix_aspect),
        "fix_principal_point": bool(settings.fix_principal_point),
        "fixed": parse_fixed(settings.fixed),
        "robust": None if settings.robust == "NONE" else settings.robust,
        "outlier_sigma": settings.outlier_sigma if settings.outlier_sigma > 0 else None,
    }


def photo_path(photo) -> str:
    """The photo's absolute path (Blender's '//' relative paths resolved against the .blend)."""
    import bpy

    return os.path.normpath(bpy.path.abspath(photo.filepath))


def included_photos(settings) -> list:
    """The photos whose checkbox is on, in list order (InputError if there are none)."""
    photos = [p for p in settings.photos if p.include]
    if not photos:
        raise InputError("no photos to use: add photos of the pattern and tick at least one")
    return photos


def photos_in_folder(folder: str) -> list[str]:
    """The image files directly in `folder`, sorted by name."""
    if not os.path.isdir(folder):
        raise InputError(f"{folder} is not a folder")
    names = sorted(n for n in os.listdir(folder) if n.lower().endswith(PHOTO_EXTENSIONS))
    if not names:
        raise InputError(f"{folder} holds no photos ({', '.join(PHOTO_EXTENSIONS)})")
    return [os.path.join(folder, n) for n in names]


def add_photos(settings, paths) -> int:
    """Append photos not already in the list; returns how many were added."""
    known = {os.path.normpath(p.filepath) for p in settings.photos}
    added = 0
    for path in paths:
        path = os.path.normpath(path)
        if path in known:
            continue
        photo = settings.photos.add()
        photo.filepath = path
        known.add(path)
        added += 1
    return added
