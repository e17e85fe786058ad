"""A lens's settings as users write them: `35mm`, `2m`, `inf`, `f/2.8`, and a station argument
`PATH@focal=35mm,focus=2m,iris=f/4`.

Inside the core a focal length is in millimetres and a focus distance in metres (math.inf for
infinity); docs/library.md lists the units each accepts.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass

from ..errors import InputError

#: Length units a focus distance may be given in, to metres.
DISTANCE_UNITS = {"mm": 1e-3, "cm": 1e-2, "m": 1.0, "ft": 0.3048, "in": 0.0254}
#: The settings a station argument may name.
SETTING_NAMES = ("focal", "focus", "iris")
_NUMBER = r"([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)"


@dataclass(frozen=True)
class LensSettings:
    """Where a lens's rings were.

    Attributes:
        focal_mm: the focal length as marked or recorded (EXIF FocalLength), millimetres; None if unknown.
        focus_m: the focus distance, metres (math.inf: infinity); None if unknown.
        iris: the f-number; None if unknown.
    """

    focal_mm: float | None = None
    focus_m: float | None = None
    iris: float | None = None


def parse_focal(text: str, where: str = "focal") -> float:
    """A focal length in millimetres from '35mm' or '35' (millimetres, the only unit lenses are marked in)."""
    match = re.fullmatch(_NUMBER + r"\s*(mm)?", str(text).strip().lower())
    if not match or not float(match.group(1)) > 0:
        raise InputError(f"{where}: a focal length is a positive number of millimetres, e.g. 35mm; got {text!r}")
    return float(match.group(1))


def parse_distance(text: str, where: str = "focus") -> float:
    """A focus distance in metres from '2m', '150cm', '6ft', '2' (metres) or 'inf'."""
    value = str(text).strip().lower()
    if value in ("inf", "infinity"):
        return math.inf
    match = re.fullmatch(_NUMBER + r"\s*(mm|cm|m|ft|in)?", value)
    if not match or not float(match.group(1)) > 0:
        raise InputError(f"{where}: a focus distance is a positive length (e.g. 2m, 150cm, 6ft) or inf; got {text!r}")
    return float(match.group(1)) * DISTANCE_UNITS[match.group(2) or "m"]


def parse_iris(text: str, where: str = "iris") -> float:
    """An f-number from 'f/2.8', 'f2.8' or '2.8'."""
    match = re.fullmatch(r"(?:f/?)?" + _NUMBER, str(text).strip().lower())
    if not match or not float(match.group(1)) > 0:
        raise InputError(f"{where}: an iris is an f-number, e.g. f/2.8; got {text!r}")
    return float(match.group(1))


def parse_station(argument: str) -> tuple[str, LensSettings]:
    """(PATH, the settings it names) from 'PATH@focal=35mm,focus=2m'; a setting left out is None.

    The last '@' splits the path from the settings, so a path may hold '@' itself.

    Raises:
        InputError: no settings part, an unknown setting, one given twice, or a value that is no length.
    """
    path, sep, spec = str(argument).rpartition("@")
    if not sep or not path:
        return str(argument), LensSettings()
    values: dict[str, float] = {}
    for item in spec.split(","):
        name, eq, value = item.partition("=")
        name = name.strip().lower()
        where = f"station {argument!r}"
        if not eq or name not in SETTING_NAMES:
            raise InputError(f"{where}: settings are {', '.join(n + '=...' for n in SETTING_NAMES)} after the @ "
                             f"(e.g. photos/@focal=35mm,focus=2m); got {item.strip()!r}")
        if name in values:
            raise InputError(f"{where}: {name} is given twice")
        parse = {"focal": parse_focal, "focus": parse_distance, "iris": parse_iris}[name]
        values[name] = parse(value, f"{where}: {name}")
    return path, LensSettings(values.get("focal"), values.get("focus"), values.get("iris"))


def describe(settings: LensSettings) -> str:
    """'35 mm, focus 2 m, f/2.8' for messages and station names."""
    parts = [] if settings.focal_mm is None else [f"{settings.focal_mm:g} mm"]
    if settings.focus_m is not None:
        parts.append("focus inf" if math.isinf(settings.focus_m) else f"focus {settings.focus_m:g} m")
    if settings.iris is not None:
        parts.append(f"f/{settings.iris:g}")
    return ", ".join(parts) or "no settings"
