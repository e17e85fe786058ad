"""Open or save a calibration in any format we understand, chosen by content and file name.

Formats: "json" (ours, zhang_calib.calibration/1), "opencv-yaml", "opencv-json", "opencv-xml"
(cv2.FileStorage) and "text" (a summary; write only).
"""
from __future__ import annotations

import json
import os
from pathlib import Path

from ..core.errors import InputError
from ..core.io import CALIBRATION_FORMAT, load_calibration, save_calibration
from ..core.types import Calibration
from .opencv_files import read_opencv, write_opencv
from .summary import write_summary

FORMATS = ("json", "opencv-yaml", "opencv-json", "opencv-xml", "text")
_SUFFIX = {"json": ".json", "opencv-yaml": ".yaml", "opencv-json": ".json", "opencv-xml": ".xml", "text": ".txt"}


def load_any(path: str | os.PathLike) -> Calibration:
    """Read our JSON, or an OpenCV YAML/JSON/XML calibration.

    A .json file is ours if its "format" says zhang_calib.calibration/1, else it is read as OpenCV's.
    Raises:
        InputError: unreadable, unknown suffix, or a model we cannot represent.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".json":
        try:
            head = json.loads(path.read_text(encoding="utf-8"))
        except OSError as error:
            raise InputError(f"cannot read {path}: {error.strerror or error}") from None
        except json.JSONDecodeError as error:
            # FileStorage's own JSON may carry // comments; let OpenCV have a go before giving up.
            try:
                return read_opencv(path)
            except InputError:
                raise InputError(f"{path} is not valid JSON (line {error.lineno}: {error.msg})") from None
        if isinstance(head, dict) and "format" in head:
            if head["format"] != CALIBRATION_FORMAT:
                raise InputError(
                    f"{path} is a {head['format']!r} file, not a calibration ({CALIBRATION_FORMAT}); "
                    "calibrate first"
                )
            return load_calibration(path)
        return read_opencv(path)
    if suffix in (".yaml", ".yml", ".xml"):
        return read_opencv(path)
    raise InputError(
        f"{path}: a calibration file is our .json, or OpenCV's .yaml/.yml/.json/.xml; cannot tell what "
        f"{suffix or 'a file without a suffix'} is"
    )


def format_from_name(path: str | os.PathLike) -> str:
    """The format a file name implies: .yaml/.yml/.xml -> OpenCV, .txt -> text, .json -> ours."""
    suffix = Path(path).suffix.lower()
    for fmt, known in (("opencv-yaml", (".yaml", ".yml")), ("opencv-xml", (".xml",)), ("text", (".txt",)),
                       ("json", (".json",))):
        if suffix in known:
            return fmt
    raise InputError(f"{path}: cannot tell the format from {suffix or 'no suffix'}; give --format")


def save_as(cal: Calibration, path: str | os.PathLike, fmt: str | None = None) -> str:
    """Write `cal` in `fmt` (default: from the file name). Returns the format used.

    Raises:
        InputError: an unknown format, a suffix that does not fit it, or a model the format cannot hold.
    """
    fmt = fmt or format_from_name(path)
    if fmt not in FORMATS:
        raise InputError(f"unknown format {fmt!r}; choose one of {', '.join(FORMATS)}")
    path = Path(path)
    if fmt == "json":
        save_calibration(cal, path)
    elif fmt == "text":
        write_summary(cal, path)
    else:
        wanted = ".yml" if fmt == "opencv-yaml" and path.suffix.lower() == ".yml" else _SUFFIX[fmt]
        if path.suffix.lower() != wanted:
            raise InputError(f"{path}: the {fmt} format needs a file name ending in {_SUFFIX[fmt]}")
        write_opencv(cal, path)
    return fmt
