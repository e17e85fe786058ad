"""The one table of calibration export formats, read by the CLI, its --help and the Blender panel.

Each row says: the format's name (what --format takes), the file suffixes it writes, a label and a
one-line description for menus, whether the suffix alone names it, the writer and the reader. A writer
takes (calibration, path, ExportOptions) and returns the files it wrote; a reader takes a path and
returns a Calibration (None: the format is not read back).
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from ..core.errors import InputError
from ..core.types import Calibration


@dataclass(frozen=True)
class ExportOptions:
    """Settings some writers take.

    Attributes:
        sensor_mm: the sensor (filmback, aperture) width, millimetres, for Nuke and 3DE.
        region: (H, W) bool trusted mask for fitted lenses, or None (the calibration's trusted region).
        fit_over: "trusted" or "frame" (exchange/fidelity.convert).
        overscan: the ST maps' overscan for the Nuke script: "auto" or a factor >= 1.
        fov: degrees: the Nuke script's ST maps hold the plate out to this field of view instead
            (core/tools/overscan.fov_camera; what a fisheye needs); None for `overscan`.
    """

    sensor_mm: float = 36.0
    region: object = None
    fit_over: str = "trusted"
    overscan: object = "auto"
    fov: float | None = None


@dataclass(frozen=True)
class ExportFormat:
    """One row of the table (module docstring).

    Attributes:
        name: e.g. "nuke".
        suffixes: the accepted suffixes, the first the default; () for a folder.
        label: for menus, e.g. "Nuke script (.nk)".
        description: one line.
        by_suffix: True when the suffix alone names this format (.nk, .chan, ...).
        writer: (cal, path, ExportOptions) -> [written paths].
        reader: path -> Calibration, or None.
        kind: what a written file holds, as core/files.file_kind words it, so an existing file of
            another kind is never replaced by it; None for a folder.
        side_files: path -> [(file, kind)], the other files a write to `path` makes (a Nuke script's
            ST maps; a folder format's files), so every one is checked before any work.
        lens: the exchange/fidelity.py target whose fit the file holds (the Nuke script: its
            LensDistortion node's), so the export can say when it misses the lens; None if the file
            holds our lens as it is (or none).
        check: cal -> None, raising the writer's InputError when the format cannot hold the
            calibration's lens at all (OpenCV's pinhole file and an anamorphic lens, 3DE's anamorphic
            file and a round one); None when every lens fits. `refusal` asks it without writing.
    """

    name: str
    suffixes: tuple[str, ...]
    label: str
    description: str
    by_suffix: bool
    writer: Callable[[Calibration, Path, ExportOptions], list[Path]]
    reader: Callable[[Path], Calibration] | None
    kind: str | None = None
    side_files: Callable[[Path], list[tuple[Path, str]]] = lambda path: []
    lens: str | None = None
    check: Callable[[Calibration], None] | None = None

    @property
    def is_folder(self) -> bool:
        return not self.suffixes

    def refusal(self, cal: Calibration) -> str | None:
        """The one line the writer refuses `cal`'s lens with, or None when this format can hold it."""
        if self.check is None:
            return None
        try:
            self.check(cal)
        except InputError as error:
            return str(error)
        return None


def _json(cal, path, options):
    from ..core.io import save_calibration
    save_calibration(cal, path)
    return [path]


def _text(cal, path, options):
    from ..core.files import write_text
    from .summary import summary_text
    write_text(path, summary_text(cal))
    return [path]


def _opencv(cal, path, options):
    from .opencv_files import write_opencv
    write_opencv(cal, path)
    return [path]


def _nuke(cal, path, options):
    from ..core.tools.overscan import fov_camera
    from .nuke import write_nuke
    overscan = options.overscan if options.fov is None else fov_camera(cal, options.fov)
    return write_nuke(cal, path, options.region, options.sensor_mm, overscan, options.fit_over)


def _chan(cal, path, options):
    from .nuke import write_chan
    return write_chan(cal, path)


def _tde(fmt):
    def writer(cal, path, options):
        from .tde import write_tde_lens
        write_tde_lens(cal, path, fmt, options.region, options.sensor_mm, options.fit_over)
        return [path]
    return writer


def _tde_anamorphic(cal, path, options):
    from .tde import write_tde_anamorphic
    write_tde_anamorphic(cal, path, options.sensor_mm)
    return [path]


def _check_opencv(cal):
    from .opencv_files import opencv_vector
    opencv_vector(cal)


def _check_tde_anamorphic(cal):
    from .tde import check_tde_anamorphic
    check_tde_anamorphic(cal)


def _colmap(cal, path, options):
    from .colmap import write_colmap
    return write_colmap(cal, path, options.region)


def _nuke_maps(path):
    from .nuke import map_paths
    return [(p, "an OpenEXR image") for p in map_paths(path)]


def _colmap_files(folder):
    return [(Path(folder) / name, "a COLMAP text model file") for name in ("cameras.txt", "images.txt", "points3D.txt")]


def _read_json(path):
    from .load import load_any
    return load_any(path)


def _read_opencv(path):
    from .opencv_files import read_opencv
    return read_opencv(path)


def _read_nuke(path):
    from .nuke import read_nuke
    return read_nuke(path)


def _read_tde(path):
    from .tde import read_tde_lens
    return read_tde_lens(path)


def _read_colmap(path):
    from .colmap import read_colmap
    return read_colmap(path)


OPENCV_KIND = "an OpenCV calibration file"

FORMATS: dict[str, ExportFormat] = {f.name: f for f in (
    ExportFormat("json", (".json",), "zhang_calib JSON",
                 "our zhang_calib.calibration/1 file, with the views and the uncertainties", True, _json, _read_json,
                 "a zhang_calib.calibration/1 file"),
    ExportFormat("opencv-yaml", (".yaml", ".yml"), "OpenCV YAML",
                 "cv2.FileStorage YAML: camera_matrix, distortion_coefficients, image size", True, _opencv, _read_opencv,
                 OPENCV_KIND, check=_check_opencv),
    ExportFormat("opencv-json", (".json",), "OpenCV JSON", "cv2.FileStorage JSON, the same keys", False, _opencv,
                 _read_opencv, OPENCV_KIND, check=_check_opencv),
    ExportFormat("opencv-xml", (".xml",), "OpenCV XML", "cv2.FileStorage XML, the same keys", True, _opencv,
                 _read_opencv, OPENCV_KIND, check=_check_opencv),
    ExportFormat("nuke", (".nk",), "Nuke script (.nk)",
                 "Camera node with the views keyed, ST maps through STMap nodes, a NukeX LensDistortion node",
                 True, _nuke, _read_nuke, "a Nuke script", _nuke_maps, "3de-radial4"),
    ExportFormat("chan", (".chan",), "Nuke .chan", "the views' camera poses, one per frame (ZXY, degrees, Y up)",
                 True, _chan, None, "a Nuke .chan file"),
    ExportFormat("3de-radial4", (".txt",), "3DE lens: Radial - Standard, Degree 4",
                 "3DEqualizer lens file, 3DE4 Radial - Standard, Degree 4, coefficients fitted", False, _tde("3de-radial4"),
                 _read_tde, "a 3DEqualizer lens file", lens="3de-radial4"),
    ExportFormat("3de-classic", (".txt",), "3DE lens: Classic LD Model",
                 "3DEqualizer lens file, 3DE Classic LD Model, coefficients fitted", False, _tde("3de-classic"), _read_tde,
                 "a 3DEqualizer lens file", lens="3de-classic"),
    ExportFormat("3de-fisheye8", (".txt",), "3DE lens: Radial - Fisheye, Degree 8",
                 "3DEqualizer lens file, 3DE4 Radial - Fisheye, Degree 8 (for fisheye lenses), coefficients fitted",
                 False, _tde("3de-fisheye8"), _read_tde,
                 "a 3DEqualizer lens file", lens="3de-fisheye8"),
    ExportFormat("3de-anamorphic4", (".txt",), "3DE lens: Anamorphic - Standard, Degree 4",
                 "3DEqualizer lens file, 3DE4 Anamorphic - Standard (or Rescaled), Degree 4: our anamorphic lens, exact",
                 False, _tde_anamorphic, _read_tde, "a 3DEqualizer lens file", check=_check_tde_anamorphic),
    ExportFormat("colmap", (), "COLMAP text model (folder)",
                 "a folder with cameras.txt, images.txt and an empty points3D.txt", False, _colmap, _read_colmap,
                 None, _colmap_files, "colmap"),
    ExportFormat("text", (".txt",), "Text summary", "a plain text summary for people", False, _text, None,
                 "a calibration summary"),
)}


def export_format(name: str) -> ExportFormat:
    """The row called `name`, or an InputError naming them all."""
    try:
        return FORMATS[name]
    except KeyError:
        raise InputError(f"unknown format {name!r}; choose one of {', '.join(FORMATS)}") from None


def format_from_name(path: str | os.PathLike) -> str:
    """The format an output name names by itself: a suffix that one format claims alone (.json ours,
    .yaml/.yml, .xml, .nk, .chan), or a folder (a name ending in a slash, or an existing folder) for
    the one folder format.

    Raises:
        InputError: a suffix no format claims alone (.txt is a 3DE lens or a summary); the message lists
            the formats that take it, or every --format choice.
    """
    if str(path).endswith(("/", os.sep)) or Path(path).is_dir():
        return next(f.name for f in FORMATS.values() if f.is_folder)
    suffix = Path(path).suffix.lower()
    for fmt in FORMATS.values():
        if fmt.by_suffix and suffix in fmt.suffixes:
            return fmt.name
    takers = [f.name for f in FORMATS.values() if suffix and suffix in f.suffixes]
    if takers:
        raise InputError(f"{path}: cannot tell the format from {suffix}: it is the suffix of {', '.join(takers)}; "
                         f"give --format {' or --format '.join(takers)}")
    raise InputError(f"{path}: cannot tell the format from {suffix or 'no suffix'}; give --format, one of "
                     f"{', '.join(FORMATS)} (a name ending in / is a COLMAP folder)")


def check_path(fmt: ExportFormat, path: str | os.PathLike) -> Path:
    """`path` if it fits the format's suffixes (a folder format takes a name without a suffix, or an
    existing folder), else an InputError."""
    path = Path(path)
    if fmt.is_folder:
        if path.exists() and not path.is_dir():
            raise InputError(f"{path}: the {fmt.name} format writes a folder, and this is a file")
        return path
    if path.suffix.lower() not in fmt.suffixes:
        raise InputError(f"{path}: the {fmt.name} format needs a file name ending in {' or '.join(fmt.suffixes)}")
    return path


def save(cal: Calibration, path: str | os.PathLike, fmt: str | None = None,
         options: ExportOptions | None = None) -> tuple[str, list[Path]]:
    """Write `cal` in `fmt` (default: from the file name). Returns (the format, the files written).

    Raises:
        InputError: an unknown format, a suffix that does not fit it, or a lens the format cannot hold.
    """
    row = export_format(fmt or format_from_name(path))
    written = row.writer(cal, check_path(row, path), options or ExportOptions())
    return row.name, [Path(p) for p in written]
