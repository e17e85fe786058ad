"""Detect, calibrate, build and save a .blend without a user interface.

Shared by `python -m zhang_calib blend` (the bpy module), `blender -b --python zhang_calib/batch.py`
(a real Blender) and `python -m zhang_calib build-scene`. The scene's panel settings are filled in
too, so opening the .blend in Blender with the extension shows the photos and the result.
"""
from __future__ import annotations

import contextlib
import os
from typing import Callable

import bpy

from ..core.tools.blender_camera import camera_from_intrinsics
from ..core.errors import InputError
from ..core import files
from ..core.files import read_json
from ..core.options import CalibrationOptions
from ..core.patterns import BoardSpec
from ..core.validation import check_sensor_mm
from ..core.types import Calibration
from ..exchange.summary import summary_text
from . import pipeline, result_store, settings_bridge
from .scene.build import BuildReport, build_scene, check_buildable


@contextlib.contextmanager
def _registered():
    """Our classes registered for the run (the panel settings are saved with the .blend); unregistered
    afterwards only if this run registered them, so a caller's own registration is left alone."""
    from . import register, unregister

    mine = not hasattr(bpy.types.Scene, "zhang_calib")
    if mine:
        register()
    try:
        yield
    finally:
        if mine:
            unregister()


def check_photo_sizes(cal: Calibration, photos: dict[str, str]) -> None:
    """Refuse, before any work, photos (on disk) of another size than the calibration's: the camera
    backgrounds and the clip would not line up with the lens. Names them."""
    from ..detect.image_io import UnreadableImageError, displayed_size

    size = tuple(int(s) for s in cal.image_size)
    wrong = {}
    for path in photos.values():
        if path and os.path.isfile(path):
            try:
                found = displayed_size(path)
            except UnreadableImageError:
                continue  # the build says it cannot read it, and builds the camera without it
            if found != size:
                wrong[path] = found
    if wrong:
        first = sorted(wrong)[0]
        more = f" (and {len(wrong) - 1} more photos are not {size[0]} x {size[1]})" if len(wrong) > 1 else ""
        raise InputError(
            f"the photo {first} is {wrong[first][0]} x {wrong[first][1]} px{more}, but the calibration is "
            f"{size[0]} x {size[1]} px: give the photos it was calibrated from, as they came from the camera "
            "(not resized or cropped)")


#: The scene property that marks a .blend as written by these commands (core/files.py: BLEND_MARK).
WRITTEN_BY = files.BLEND_MARK.decode()


def save_blend(path: str) -> None:
    """Save; an existing file is kept as `<name>.blend1` (Blender's save versions), never lost. The
    scene is marked as ours, uncompressed so the mark can be found, and a later run may replace it."""
    bpy.context.scene[WRITTEN_BY] = "python -m zhang_calib"
    bpy.context.preferences.filepaths.save_version = max(1, bpy.context.preferences.filepaths.save_version)
    bpy.ops.wm.save_as_mainfile(filepath=path, check_existing=False, compress=False)


def _fill_settings(scene, name: str, spec: BoardSpec, options: CalibrationOptions, sensor_mm: float, fit: str,
                   report, cal: Calibration, photos: dict[str, str], clip_frames=None) -> None:
    """The panel shows what the run did: its pattern, options, photos (or clip and chosen frames) and
    their per-view RMS."""
    settings = scene.zhang_calib
    settings.name = name
    settings_bridge.apply_board_spec(settings, spec)
    settings_bridge.apply_calibration_options(settings, options)
    settings.sensor_width, settings.sensor_fit = sensor_mm, fit
    settings.photos.clear()
    if clip_frames is not None:
        settings.source, settings.clip = "CLIP", clip_frames.clip
        settings_bridge.record_clip_frames(settings, report, photos)
    else:
        settings_bridge.add_photos(settings, [os.path.abspath(r.path) for r in report.photos])
        settings_bridge.record_photos(settings.photos, report.photos)
    settings_bridge.record_calibration(settings, cal)


def summary_lines(cal: Calibration, report: BuildReport, sensor_mm: float, fit: str) -> list[str]:
    """The lines printed after a run: the calibration summary with its standard deviations (the same
    as `python -m zhang_calib calibrate` prints), the lens in mm, and what was built."""
    K = [[cal.fx, 0, cal.cx], [0, cal.fy, cal.cy], [0, 0, 1]]
    lens = camera_from_intrinsics(K, cal.image_size, sensor_mm, fit).lens
    lines = summary_text(cal).rstrip("\n").split("\n") + [
        f"lens {lens:.3f} mm at a {sensor_mm:g} mm sensor ({fit} fit)",
        f"built collection {report.collection.name!r}: {len(report.cameras)} cameras, "
        f"animated camera {report.animated.name!r}"
        + (f", board {report.board.name!r}" if report.board else "")
        + (f", clip {report.clip.name!r}" if report.clip else ""),
    ]
    return lines + report.notes + [f"warning: {w}" for w in report.warnings]  # the calibration's are in the summary


def blend_from_photos(paths: list[str], spec: BoardSpec, options: CalibrationOptions, out: str, name: str | None = None,
                      sensor_mm: float = 36.0, fit: str = "AUTO", json_out: str | None = None,
                      echo: Callable[[str], None] = print, clip_options: dict | None = None) -> Calibration:
    """Photos (or one clip) to a saved .blend. `clip_options`: for a clip, any of detect_clip's
    every, start, end and max_frames. Raises CalibrationError (with a sentence) on any failure."""
    out = os.path.abspath(out)  # checked by the caller before any work (cli/blend.py: check_scene_outputs)
    name = name or _default_name(paths)
    check_sensor_mm(sensor_mm)
    # An empty scene, but the user's preferences kept: factory settings would also disable the
    # extension, and take its bundled OpenCV and SciPy off sys.path.
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    with _registered():
        return _photos_to_blend(paths, spec, options, out, name, sensor_mm, fit, json_out, echo, clip_options or {})


def _photos_to_blend(paths, spec, options, out, name, sensor_mm, fit, json_out, echo, clip_options) -> Calibration:
    from ..detect import is_clip_input

    scene = bpy.context.scene

    def progress(done, total, photo):
        echo(f"detected {done}/{total}: {photo}")

    clip_frames = None
    is_clip = is_clip_input(paths, bool(clip_options))
    if is_clip:
        detection, photos, clip_frames = _detect_clip(scene, paths[0], spec, options, progress, **clip_options)
    else:
        detection = pipeline.run_detection(paths, spec, progress=progress)
        photos = detection.detected_paths()
    for warning in detection.warnings:
        echo(f"warning: {warning}")
    # A clip's frames left out are many: its summary counts them, and they are no photos to keep.
    failures = {} if is_clip else detection.failures()
    for photo, reason in failures.items():
        echo(f"not used: {photo}: {reason}")
    if detection.observations is None:
        raise InputError(detection.summary())
    if is_clip:
        echo(detection.summary())
    result_store.store_observations(name, detection.observations, failures, photos)
    cal = pipeline.run_calibration(detection.observations, options)
    cal.photos = {name: os.path.abspath(path) for name, path in photos.items()}  # for build-scene later
    check_photo_sizes(cal, photos)
    if json_out:
        from ..core.io import save_calibration

        save_calibration(cal, json_out)
    report = build_scene(scene, name, cal, photos, sensor_mm, fit, own_scene=True, clip_frames=clip_frames)
    _fill_settings(scene, name, spec, options, sensor_mm, fit, detection, cal, photos, clip_frames)
    if clip_options.get("max_frames"):
        scene.zhang_calib.max_frames = clip_options["max_frames"]
    save_blend(out)
    for line in summary_lines(cal, report, sensor_mm, fit):
        echo(line)
    echo(f"saved {out}")
    return cal


def _detect_clip(scene, path: str, spec: BoardSpec, options: CalibrationOptions, progress, every: int = 1,
                 start: int | None = None, end: int | None = None, max_frames: int | None = None):
    """A clip given to `blend`: its frames `start`..`end` (every `every`-th) read, at most `max_frames`
    chosen for `options`, the clip loaded into the scene from frame 1, and the scene's range set to
    it. Returns (report, {view: still}, ClipFrames)."""
    from ..core.options import DEFAULT_MAX_FRAMES
    from ..detect import open_clip
    from .active_clip import clip_timing
    from .scene.build import ClipFrames
    from .scene.plates import default_plate_dir

    source = open_clip(path)
    info = source.info
    numbers = (info.first if start is None else start, info.last if end is None else end)
    report, stills = pipeline.run_clip_detection(path, spec, numbers, options,
                                                 DEFAULT_MAX_FRAMES if max_frames is None else max_frames,
                                                 str(default_plate_dir() / "clip-frames"), progress, every=every)
    if report.observations is None:
        return report, stills, None
    # Blender loads a sequence from one of its files: the first, so clip frame 0 is frame info.first.
    first_file = path if info.kind == "video" else source.frame_path(info.first)
    clip = bpy.data.movieclips.load(os.path.abspath(first_file))
    clip.frame_start, clip.frame_offset = 1, 0
    timing = clip_timing(clip)
    # The scene's range over the frames read, so the panel's Detect reads the same ones again.
    scene.frame_start, scene.frame_end = timing.scene_frame(numbers[0]), timing.scene_frame(numbers[1])
    return report, stills, ClipFrames.of(clip, stills)


def find_photos(cal: Calibration, recorded: dict[str, str], photos_dir: str | None, result_path: str) -> dict[str, str]:
    """{view name: photo path} for a build from a saved result: in `photos_dir` when given; else where
    the result recorded each photo, or next to the result file when it is not there any more."""
    if photos_dir:
        if not os.path.isdir(photos_dir):
            raise InputError(f"--photos {photos_dir} is not a folder")
        return {v.name: os.path.join(photos_dir, v.name) for v in cal.views}
    beside = os.path.dirname(os.path.abspath(result_path))
    photos = {}
    for view in cal.views:
        path = recorded.get(view.name)
        if not path or not os.path.isfile(path):
            candidate = os.path.join(beside, view.name)
            path = candidate if os.path.isfile(candidate) else (path or candidate)
        photos[view.name] = path
    return photos


def blend_from_result(result_path: str, out: str, photos_dir: str | None = None, name: str | None = None,
                      sensor_mm: float = 36.0, fit: str = "AUTO",
                      echo: Callable[[str], None] = print, camera: str | None = None) -> Calibration:
    """A calibration JSON (core/io.py's format, or a stored Blender result) to a saved .blend.

    The photos are looked for in `photos_dir`, else where the result recorded them, else next to the
    result file (`find_photos`); a build without them says that --photos FOLDER is the fix. Photos
    of another size are refused (`check_photo_sizes`). A rig file (calibrate-rig's) builds the whole rig
    (`blend_from_rig`), or with `camera` that one camera alone, named `<rig>.<camera>`.
    """
    from ..core.rig.rig_file import camera_calibration, is_rig

    out = os.path.abspath(out)  # checked by the caller before any work (cli/blend.py: check_scene_outputs)
    data = read_json(result_path, "the calibration")
    if not isinstance(data, dict):
        raise InputError(f"{result_path} is not a calibration result")
    if is_rig(data) and camera is None:
        return blend_from_rig(data, result_path, out, photos_dir, name, sensor_mm, fit, echo)
    if camera is not None:
        if not is_rig(data):
            raise InputError(f"--camera {camera} chooses a camera of a rig file (calibrate-rig's); {result_path} is not one")
        cal = camera_calibration(data, camera, result_path)
        recorded = dict(cal.photos)
        name = name or f"{os.path.splitext(os.path.basename(result_path))[0]}.{camera}"
    else:
        cal, recorded = result_store.result_from_dict(data, result_path)
    check_buildable(cal, sensor_mm, fit)  # before the file is emptied
    photos = find_photos(cal, recorded, photos_dir, result_path)
    check_photo_sizes(cal, photos)
    name = name or os.path.splitext(os.path.basename(result_path))[0]
    # An empty scene, but the user's preferences kept: factory settings would also disable the
    # extension, and take its bundled OpenCV and SciPy off sys.path.
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    with _registered():
        scene = bpy.context.scene
        report = build_scene(scene, name, cal, photos, sensor_mm, fit, own_scene=True)
        scene.zhang_calib.name = name
        scene.zhang_calib.sensor_width, scene.zhang_calib.sensor_fit = sensor_mm, fit
        save_blend(out)
    for line in summary_lines(cal, report, sensor_mm, fit):
        echo(line)
    echo(f"saved {out}")
    return cal


def blend_from_rig(data: dict, rig_path: str, out: str, photos_dir: str | None = None, name: str | None = None,
                   sensor_mm: float = 36.0, fit: str = "AUTO", echo: Callable[[str], None] = print):
    """A rig file to a saved .blend (blender/scene/rig.py). Each camera's photos are looked for where its
    calibration recorded them, else in `photos_dir`/<camera>/ and `photos_dir`, else beside the rig file."""
    from ..core.rig.rig_file import rig_from_json
    from ..exchange.rig_summary import rig_summary_text
    from .scene.rig import build_rig

    rig = rig_from_json(data, rig_path)
    for camera in rig.cameras:
        check_buildable(camera.calibration, sensor_mm, fit)  # before the file is emptied
    photos = {}
    for camera in rig.cameras:
        cal = camera.calibration
        folder = None
        if photos_dir:
            if not os.path.isdir(photos_dir):
                raise InputError(f"--photos {photos_dir} is not a folder")
            inside = os.path.join(photos_dir, camera.name)
            folder = inside if os.path.isdir(inside) else photos_dir
        photos[camera.name] = find_photos(cal, dict(cal.photos), folder, rig_path)
        check_photo_sizes(cal, photos[camera.name])
    name = name or os.path.splitext(os.path.basename(rig_path))[0]
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    with _registered():
        scene = bpy.context.scene
        report = build_rig(scene, name, rig, photos, sensor_mm, fit)
        scene.zhang_calib.name = name
        scene.zhang_calib.sensor_width, scene.zhang_calib.sensor_fit = sensor_mm, fit
        save_blend(out)
    for line in rig_summary_text(rig).rstrip("\n").split("\n"):
        echo(line)
    cameras = sum(len(row) for row in report.cameras.values())
    echo(f"built collection {report.collection.name!r}: {len(report.instants)} instants, {cameras} cameras under them, "
         f"the animated rig {report.animated.name!r}")
    for line in report.notes + [f"warning: {w}" for w in report.warnings]:
        echo(line)
    echo(f"saved {out}")
    return rig


def _default_name(paths: list[str]) -> str:
    first = os.path.abspath(paths[0]) if paths else "calibration"
    base = first if os.path.isdir(first) else os.path.dirname(first)
    return os.path.basename(base.rstrip(os.sep)) or "calibration"
