"""The panel's settings turned into core values, once (the operators never hand a PropertyGroup on).

Also the per-photo bookkeeping: which photos are included, and their status after detection and
calibration.
"""
from __future__ import annotations

import os
import re

from ..core.options import CalibrationOptions, parse_fixed
from ..core.errors import InputError
from ..core.patterns import BoardSpec

PHOTO_EXTENSIONS = (".jpg", ".jpeg", ".png", ".tif", ".tiff", ".bmp", ".exr", ".webp")


def _metres(value: float) -> float:
    # Blender stores float32: 25 mm reads back as 0.02500000037. Round to 0.1 um, far below any print.
    return round(float(value), 7)


def board_spec(settings) -> BoardSpec:
    """The BoardSpec the panel describes (InputError with a sentence when it is not a valid pattern).

    The panel holds every setting at once; only those of the chosen pattern are passed on (a chessboard
    has no marker), and a marker of 0 means none given.
    """
    kind = settings.pattern
    counts = ("squares_x", "squares_y") if kind == "charuco" else ("cols", "rows")
    fields = {counts[0]: settings.cols, counts[1]: settings.rows, "square": _metres(settings.square)}
    if kind != "chessboard" and settings.marker > 0:
        fields["marker"] = _metres(settings.marker)
    if kind == "charuco":
        fields.update(dictionary=settings.dictionary, legacy=settings.legacy)
    return BoardSpec.from_fields(kind, fields, PANEL_NAMES)


#: Board settings as the panel labels them, for messages.
PANEL_NAMES = {"cols": "Columns", "rows": "Rows", "squares_x": "Columns", "squares_y": "Rows", "square": "Square",
               "marker": "Marker"}


def apply_board_spec(settings, spec: BoardSpec) -> None:
    """Show a BoardSpec (from a board.json) in the panel."""
    settings.pattern = spec.type
    settings.cols, settings.rows = spec.cols, spec.rows
    settings.square = spec.square
    settings.marker = spec.marker or 0.0
    if spec.dictionary:
        settings.dictionary = spec.dictionary
    settings.legacy = bool(spec.legacy)


#: What the panel shows for "no robust loss" (core's None); an outlier threshold of 0 is core's None too.
NO_ROBUST_LOSS = "NONE"


def calibration_options(settings) -> CalibrationOptions:
    """The CalibrationOptions the panel describes (checked): the panel's only options path."""
    options = CalibrationOptions(
        model=settings.model,
        free_skew=bool(settings.free_skew),
        fix_aspect=bool(settings.fix_aspect),
        fix_principal_point=bool(settings.fix_principal_point),
        fixed=parse_fixed(settings.fixed),
        robust=None if settings.robust == NO_ROBUST_LOSS else settings.robust,
        outlier_sigma=float(settings.outlier_sigma) if settings.outlier_sigma > 0 else None,
    )
    options.check()
    return options


def apply_calibration_options(settings, options: CalibrationOptions) -> None:
    """Show CalibrationOptions in the panel: the inverse of `calibration_options`."""
    settings.model = options.model
    settings.free_skew = options.free_skew
    settings.fix_aspect = options.fix_aspect
    settings.fix_principal_point = options.fix_principal_point
    settings.fixed = ", ".join(f"{k}={v:g}" for k, v in options.fixed.items())
    settings.robust = options.robust or NO_ROBUST_LOSS
    settings.outlier_sigma = options.outlier_sigma or 0.0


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


def is_photo_name(name: str) -> bool:
    """True for a file name with a photo's suffix (a .blend or a notes file never is one)."""
    return name.lower().endswith(PHOTO_EXTENSIONS)


def natural_key(name: str) -> tuple:
    """Sort key that orders the numbers in names by value, as a file browser does: left2 before left10."""
    parts = re.split(r"(\d+)", name.lower())
    return tuple(int(p) if i % 2 else p for i, p in enumerate(parts)), name


def photos_in_folder(folder: str) -> list[str]:
    """The image files directly in `folder`, in natural order (left2 before left10)."""
    if not os.path.isdir(folder):
        raise InputError(f"{folder} is not a folder")
    names = sorted((n for n in os.listdir(folder) if is_photo_name(n)), key=natural_key)
    if not names:
        raise InputError(f"{folder} holds no photos ({', '.join(PHOTO_EXTENSIONS)})")
    return [os.path.join(folder, n) for n in names]


def record_photos(rows, records) -> None:
    """Each detected PhotoRecord into its photo row (matched by path): status, points, reason and the
    view name every later step looks the photo up by. A new detection clears the row's old RMS."""
    by_path = {os.path.normpath(os.path.abspath(r.path)): r for r in records}
    for row in rows:
        record = by_path.get(photo_path(row))
        if record is None:
            continue
        row.view_name = record.view_name
        row.status = record.status
        row.point_count = record.point_count
        row.message = "" if record.detected else record.reason
        row.rms_px = -1.0


def record_clip_frames(settings, report, stills: dict[str, str]) -> None:
    """A clip detection into the photo list: one row per chosen frame (its still as the photo, so
    Show Detection, Look Through and the backgrounds treat it as one), and the run's summary. The
    rows of an earlier clip detection go; photos added by hand are never in a clip's list."""
    settings.photos.clear()
    settings.photos_index = 0
    chosen = {r.view_name: r for r in report.photos if r.view_name in stills}
    for name, still in stills.items():
        row = settings.photos.add()
        row.filepath = still
        row.view_name = name
        row.status = chosen[name].status
        row.point_count = chosen[name].point_count
        row.message = chosen[name].reason
    settings.clip_summary = report.summary()


def record_calibration(settings, cal) -> None:
    """Each view's RMS into its photo row (the panel's table); -1 for rows the calibration did not use."""
    rms = {v.name: v.rms_px for v in cal.views}
    for photo in settings.photos:
        photo.rms_px = float(rms.get(photo.view_name, -1.0)) if photo.view_name else -1.0


def included_view_names(settings) -> set[str]:
    """The view names of the ticked photos that have been detected."""
    return {p.view_name for p in settings.photos if p.include and p.view_name}


def reorder(rows, keys) -> None:
    """Sort a CollectionProperty's rows by `keys` (one per row, in the rows' order), stably."""
    order = sorted(range(len(rows)), key=lambda i: keys[i])
    # CollectionProperty has only move(): place each row in turn at its sorted position.
    current = list(range(len(rows)))
    for target, original in enumerate(order):
        source = current.index(original)
        rows.move(source, target)
        current.insert(target, current.pop(source))


def _name_keys(rows) -> list:
    return [natural_key(os.path.basename(r.filepath)) for r in rows]


def add_photos(settings, paths) -> int:
    """Add the photos not already in the list; returns how many were added. A list in name order
    stays in name order (left2 before left10); one the user sorted otherwise gets them at its end."""
    in_name_order = _name_keys(settings.photos) == sorted(_name_keys(settings.photos))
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
    if added and in_name_order:
        active = settings.photos[settings.photos_index].filepath if 0 <= settings.photos_index < len(settings.photos) else None
        reorder(settings.photos, _name_keys(settings.photos))
        if active is not None:
            settings.photos_index = next(i for i, p in enumerate(settings.photos) if p.filepath == active)
    return added
