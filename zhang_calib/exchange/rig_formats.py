"""The one table of rig export formats: what `export RIG.json -o OUT` writes when no --camera is given.

A format keeps the name it has for one camera (exchange/formats.py) where the tool is the same: for a
rig, `opencv-yaml` is OpenCV's stereo file, `nuke` a script with a Camera per rig camera under an
Axis, `colmap` a text model with rigs and frames, `json` our rig file. `rectify-maps` has no one-camera
form. Each writer takes (rig, path, RigExportOptions) and returns the files it wrote.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Callable

from ..core.errors import InputError

if TYPE_CHECKING:  # the table is read by export's --help: nothing heavier than the errors at import
    from ..core.rig.record import Rig


@dataclass(frozen=True)
class RigExportOptions:
    """sensor_mm: the Nuke cameras' horizontal aperture, mm; cameras: the pair to export for the stereo
    formats ([a, b]), or None for a rig of two."""

    sensor_mm: float = 36.0
    cameras: list[str] | None = None


@dataclass(frozen=True)
class RigFormat:
    """One row: name, suffixes (() for a folder), label, description, whether the suffix alone names it,
    the writer, and what a written file holds (core/files.file_kind's words; None for a folder)."""

    name: str
    suffixes: tuple[str, ...]
    label: str
    description: str
    by_suffix: bool
    writer: Callable[[Rig, Path, RigExportOptions], list[Path]]
    kind: str | None = None

    @property
    def is_folder(self) -> bool:
        return not self.suffixes


def _json(rig, path, options):
    from ..core.rig.rig_file import save_rig
    save_rig(rig, path)
    return [path]


def _stereo(rig, path, options):
    from .stereo import write_opencv_stereo
    return write_opencv_stereo(rig, path, options.cameras)


def _maps(rig, path, options):
    from .stereo import write_rectify_maps
    return write_rectify_maps(rig, path, options.cameras)


def _nuke(rig, path, options):
    from .nuke_rig import write_nuke_rig
    return write_nuke_rig(rig, path, options.sensor_mm)


def _colmap(rig, path, options):
    from .colmap_rig import write_colmap_rig
    return write_colmap_rig(rig, path)


STEREO_KIND = "an OpenCV stereo calibration file"


def output_files(row: RigFormat, rig: Rig, path: str | os.PathLike,
                 options: RigExportOptions | None = None) -> list[tuple[Path, str]]:
    """Every file a write of `row` to `path` makes, as (file, kind), the one whose mark vouches for the
    others first (an OpenEXR map carries none), so that all are checked before any is written."""
    path = Path(path)
    if row.name == "colmap":
        from .colmap_rig import FILES

        return [(path / name, "a COLMAP rig configuration" if name.endswith(".json") else "a COLMAP text model file")
                for name in FILES]
    if row.name == "rectify-maps":
        from .stereo import choose_pair

        first, second = choose_pair(rig, (options or RigExportOptions()).cameras)
        return [(path / "stereo.yaml", STEREO_KIND)] + [(path / f"{c.name}.rectify.exr", "an OpenEXR image")
                                                         for c in (first, second)]
    return [(path, row.kind)]

RIG_FORMATS: dict[str, RigFormat] = {f.name: f for f in (
    RigFormat("json", (".json",), "zhang_calib rig JSON", "our zhang_calib.rig/1 file", True, _json,
              "a zhang_calib.rig/1 file"),
    RigFormat("opencv-yaml", (".yaml", ".yml"), "OpenCV stereo YAML",
              "cv2.FileStorage: M1 D1 M2 D2 R T E F R1 R2 P1 P2 Q of a pair", True, _stereo, STEREO_KIND),
    RigFormat("opencv-xml", (".xml",), "OpenCV stereo XML", "the same keys as XML", True, _stereo, STEREO_KIND),
    RigFormat("opencv-json", (".json",), "OpenCV stereo JSON", "the same keys as JSON", False, _stereo, STEREO_KIND),
    RigFormat("rectify-maps", (), "Rectification ST maps (folder)",
              "a pair's rectification ST maps, <camera>.rectify.exr, and its stereo.yaml", False, _maps),
    RigFormat("nuke", (".nk",), "Nuke rig (.nk)", "an Axis keyed per instant, a Camera per rig camera under it",
              True, _nuke, "a Nuke script"),
    RigFormat("colmap", (), "COLMAP rig (folder)",
              "cameras, rigs, frames and images .txt, and rig_config.json for rig_configurator", False, _colmap),
)}


def rig_format(name: str) -> RigFormat:
    try:
        return RIG_FORMATS[name]
    except KeyError:
        raise InputError(f"a rig exports as {', '.join(RIG_FORMATS)}, not {name!r}; for one camera's {name}, "
                         "give --camera NAME") from None


def rig_format_from_name(path: str | os.PathLike) -> str:
    """The rig format a file name names by its suffix alone, or an InputError saying to give --format."""
    suffix = Path(path).suffix.lower()
    for fmt in RIG_FORMATS.values():
        if fmt.by_suffix and suffix in fmt.suffixes:
            return fmt.name
    folders = " or ".join(f.name for f in RIG_FORMATS.values() if f.is_folder)
    raise InputError(f"{path}: cannot tell the rig format from {suffix or 'no suffix'}; give --format "
                     f"(a folder: {folders})")


def save_rig_as(rig: Rig, path: str | os.PathLike, fmt: str | None = None,
                options: RigExportOptions | None = None) -> tuple[str, list[Path]]:
    """Write `rig` in `fmt` (default: from the name). Returns (the format, the files written)."""
    row = rig_format(fmt or rig_format_from_name(path))
    path = Path(path)
    if row.is_folder:
        if path.exists() and not path.is_dir():
            raise InputError(f"{path}: the {row.name} format writes a folder, and this is a file")
    elif path.suffix.lower() not in row.suffixes:
        raise InputError(f"{path}: the {row.name} format needs a file name ending in {' or '.join(row.suffixes)}")
    return row.name, [Path(p) for p in row.writer(rig, path, options or RigExportOptions())]
