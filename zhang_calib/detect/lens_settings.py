"""The lens settings a photo's EXIF records: FocalLength (0x920A), SubjectDistance (0x9206) and
FNumber (0x829D) from the Exif sub-IFD, and the camera body (Make 0x010F, Model 0x0110) from IFD0,
for the stations of a lens library (core/library/).

A folder of photos is one station: every photo must record the same settings, or it is refused by
name (a zoom ring nudged between shots makes two stations). SubjectDistance is the distance the
camera focused at as it reports it; 0 is "unknown" and 0xFFFFFFFF/1 is infinity (EXIF 2.3).
"""
from __future__ import annotations

import math
import os
import struct
from dataclasses import dataclass

from ..core.errors import InputError
from ..core.library.settings import LensSettings
from .image_io import exif_tiff, read_bytes

MAKE, MODEL, EXIF_IFD = 0x010F, 0x0110, 0x8769
FOCAL_LENGTH, SUBJECT_DISTANCE, F_NUMBER = 0x920A, 0x9206, 0x829D
_SIZES = {1: 1, 2: 1, 3: 2, 4: 4, 5: 8, 7: 1, 9: 4, 10: 8}


@dataclass(frozen=True)
class PhotoLens:
    """What one photo's EXIF says: the settings (None where it says nothing) and the camera body."""

    settings: LensSettings
    camera: str | None


def _entries(tiff: bytes, offset: int, order: str) -> dict[int, tuple[int, int, bytes]]:
    """{tag: (type, count, value bytes)} of the IFD at `offset`."""
    count = struct.unpack(order + "H", tiff[offset:offset + 2])[0]
    out = {}
    for i in range(count):
        entry = offset + 2 + 12 * i
        tag, kind, n = struct.unpack(order + "HHI", tiff[entry:entry + 8])
        size = _SIZES.get(kind, 1) * n
        if size <= 4:
            value = tiff[entry + 8:entry + 8 + size]
        else:
            start = struct.unpack(order + "I", tiff[entry + 8:entry + 12])[0]
            value = tiff[start:start + size]
        out[tag] = (kind, n, value)
    return out


def _rational(entry, order: str) -> float | None:
    if entry is None or entry[0] not in (5, 10) or len(entry[2]) < 8:
        return None
    num, den = struct.unpack(order + ("II" if entry[0] == 5 else "ii"), entry[2][:8])
    if num == 0xFFFFFFFF and entry[0] == 5:
        return math.inf
    return None if den == 0 else num / den


def _text(entry) -> str | None:
    if entry is None or entry[0] != 2:
        return None
    return entry[2].split(b"\x00")[0].decode("utf-8", "replace").strip() or None


def photo_lens(data: bytes) -> PhotoLens:
    """The lens settings and body an encoded photo's EXIF records (nothing for a photo without EXIF)."""
    tiff = exif_tiff(data)
    try:
        if not tiff or tiff[:2] not in (b"II", b"MM"):
            return PhotoLens(LensSettings(), None)
        order = "<" if tiff[:2] == b"II" else ">"
        ifd0 = _entries(tiff, struct.unpack(order + "I", tiff[4:8])[0], order)
        camera = " ".join(t for t in (_text(ifd0.get(MAKE)), _text(ifd0.get(MODEL))) if t) or None
        exif = {}
        if EXIF_IFD in ifd0 and ifd0[EXIF_IFD][0] == 4:
            exif = _entries(tiff, struct.unpack(order + "I", ifd0[EXIF_IFD][2][:4])[0], order)
    except (struct.error, IndexError):
        return PhotoLens(LensSettings(), None)
    focal = _rational(exif.get(FOCAL_LENGTH), order)
    distance = _rational(exif.get(SUBJECT_DISTANCE), order)
    iris = _rational(exif.get(F_NUMBER), order)
    return PhotoLens(LensSettings(focal if focal and focal > 0 else None,
                                  distance if distance and distance > 0 else None,
                                  iris if iris and iris > 0 else None), camera)


def station_lens(photos: list[str | os.PathLike], where: str) -> PhotoLens:
    """The settings every photo of a station agrees on, and its body.

    Raises:
        InputError: two photos recording different focal lengths, focus distances, irises or bodies.
    """
    found: dict[str, dict[float | str, str]] = {"focal": {}, "focus": {}, "iris": {}, "camera": {}}
    for path in photos:
        try:
            lens = photo_lens(read_bytes(path))
        except (OSError, InputError):
            continue  # detection reports an unreadable photo; it records no settings
        for key, value in (("focal", lens.settings.focal_mm), ("focus", lens.settings.focus_m),
                           ("iris", lens.settings.iris), ("camera", lens.camera)):
            if value is not None:
                found[key].setdefault(value, os.path.basename(str(path)))
    for key, values in found.items():
        if len(values) > 1:
            (a, pa), (b, pb) = list(values.items())[:2]
            raise InputError(f"{where}: the photos record different {key} settings ({pa}: {a:g}, {pb}: {b:g}); "
                             "one station is one setting of the lens" if key != "camera" else
                             f"{where}: the photos were shot on different cameras ({pa}: {a}, {pb}: {b})")
    first = {k: next(iter(v), None) for k, v in found.items()}
    return PhotoLens(LensSettings(first["focal"], first["focus"], first["iris"]), first["camera"])


FOCAL_35MM, FOCAL_PLANE_X_RESOLUTION, FOCAL_PLANE_UNIT, PIXEL_X_DIMENSION = 0xA405, 0xA20E, 0xA210, 0xA002
#: FocalPlaneResolutionUnit -> millimetres per unit (2: inch, 3: cm, 4: mm, 5: micrometre).
_FOCAL_PLANE_UNITS_MM = {2: 25.4, 3: 10.0, 4: 1.0, 5: 0.001}


def _whole(entry, order: str) -> float | None:
    """A SHORT or LONG tag's first value, or None."""
    if entry is None or entry[0] not in (3, 4) or len(entry[2]) < (2 if entry[0] == 3 else 4):
        return None
    return float(struct.unpack(order + ("H" if entry[0] == 3 else "I"), entry[2][:2 if entry[0] == 3 else 4])[0])


def exif_focal_px(data: bytes, image_size: tuple[int, int]) -> tuple[float, str] | None:
    """(the focal length in pixels, how it was had) from an encoded photo's EXIF, for a photo of
    `image_size` as displayed, or None when the EXIF does not hold it (a lens grid's focal length,
    core/solve/grid.py). The focal plane's resolution (FocalPlaneXResolution, pixels per unit along the
    width the EXIF records) is used when that width is this photo's long side; else the 35 mm equivalent
    (FocalLengthIn35mmFilm, which 35 mm film's 43.27 mm diagonal defines)."""
    tiff = exif_tiff(data)
    try:
        if not tiff or tiff[:2] not in (b"II", b"MM"):
            return None
        order = "<" if tiff[:2] == b"II" else ">"
        ifd0 = _entries(tiff, struct.unpack(order + "I", tiff[4:8])[0], order)
        if EXIF_IFD not in ifd0 or ifd0[EXIF_IFD][0] != 4:
            return None
        exif = _entries(tiff, struct.unpack(order + "I", ifd0[EXIF_IFD][2][:4])[0], order)
    except (struct.error, IndexError):
        return None
    width, height = image_size
    focal = _rational(exif.get(FOCAL_LENGTH), order)
    resolution = _rational(exif.get(FOCAL_PLANE_X_RESOLUTION), order)
    unit = _FOCAL_PLANE_UNITS_MM.get(int(_whole(exif.get(FOCAL_PLANE_UNIT), order) or 2))
    recorded_width = _whole(exif.get(PIXEL_X_DIMENSION), order)
    if focal and resolution and unit and recorded_width == max(width, height) and math.isfinite(focal):
        return focal * resolution / unit, f"EXIF: {focal:g} mm at {resolution / unit:.5g} px/mm on the focal plane"
    focal_35 = _whole(exif.get(FOCAL_35MM), order)
    if focal_35:
        return focal_35 * math.hypot(width, height) / math.hypot(36.0, 24.0), f"EXIF: {focal_35:g} mm in 35 mm terms"
    return None
