"""Build Scene: a calibration turned into one collection of cameras, an animated camera, the board,
a movie clip and the compositor set-up, and the result stored in the .blend.

Running it again with the same name updates the same datablocks (found by their ownership tags) and
removes only our objects that no longer have a view; the user's own objects are never touched.

Before anything is built, `check_buildable` refuses what Blender would silently get wrong (a value
it would clamp, a camera that would be NaN). What the build changes in the user's scene (its render
size) and what it cannot do (a photo of another size, a lens the allowed clip models only
approximate, colour management that alters the plate) is said in the report, by name.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field, replace

import bpy
import numpy as np

from ...core.tools.blender_camera import matrix_world_from_pose
from ...core.lens.distortion import FISHEYE, family
from ...core.errors import CalibrationError, InputError
from ...core.lens.projection import has_skew
from ...core.types import Calibration
from ...core.validation import check_calibration, check_sensor_mm
from .. import result_store
from . import ownership
from .animated_camera import ROLE as ANIMATED_ROLE
from .animated_camera import build_animated_camera
from .board_plane import GRID_ROLE
from .board_plane import ROLE as BOARD_ROLE
from .board_plane import build_board, build_board_grid
from .cameras import apply_render_settings, build_view_camera, camera_settings
from .clip_lens import CLIP_MODELS, choose_clip_lens
from .colour import make_plate_safe, plate_warning
from .compositor import Compositor, build_compositor
from .fisheye_camera import make_fisheye_cameras
from .limits import check_camera_settings
from .movie_clip import apply_clip_camera, build_clip, sequence_frames
from .overscan_render import ROLE as OVERSCAN_ROLE
from .overscan_render import (
    BUILT_FOR_KEY,
    build_overscan_render,
    frames_ready,
    overscan_camera_settings,
    overscan_render_image,
)
from .plates import clip_first_file, default_plate_dir, displayed_path
from .undistorted_photos import undistort_map, undistorted_photo_path

#: A numbered sequence keeps its file numbers as frames unless that would make more than half of the
#: clip's frames holds of a previous photo (IMG_0001 and IMG_0500 would give a 500-frame clip).
MAX_FRAMES_PER_VIEW = 2


@dataclass
class BuildReport:
    """What a build made, for the operator's report and the batch summary.

    Attributes:
        notes: what the build changed that the user should know (e.g. the scene's render size).
        warnings: what it could not do, or does only approximately, by name.
        clip_choice: the clip lens model chosen (exchange.fidelity.ClipChoice), or None without a clip.
    """

    collection: bpy.types.Collection
    cameras: list = field(default_factory=list)
    animated: object = None
    board: object = None
    grid: object = None
    clip: object = None
    clip_choice: object = None
    compositor: Compositor | None = None
    overscan: object = None
    overscan_scene: object = None
    frames: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)
    warnings: list = field(default_factory=list)


def _without_skew(cal: Calibration, warnings: list[str]) -> Calibration:
    if not has_skew(cal.K):
        return cal
    warnings.append(
        f"the calibration has skew {cal.skew:.3g} px (axes at {cal.theta_deg or 90:.4f} deg); Blender cameras "
        "cannot show skew, so the cameras are built with skew 0"
    )
    K = np.array(cal.K, dtype=float)
    K[0, 1] = 0.0
    return replace(cal, K=K)


def check_buildable(cal: Calibration, sensor_mm: float, fit: str) -> None:
    """Refuse, before anything is built, a calibration Blender would show wrong without a word.

    First the core's checks of any calibration (core/validation.check_calibration: a finite K with
    positive focal lengths, the principal point near the image, finite poses, the board in front of
    every camera), then Blender's own limits.

    Raises:
        InputError: what check_calibration refuses; a sensor width outside 1 to 1000 mm
            (check_sensor_mm, the command line's rule too); a camera or render setting Blender would clamp (a side over 65536 px, a lens under
            1 mm ...); a view whose camera matrix would not be finite. Each message names the setting or
            the view.
    """
    check_calibration(cal)
    check_sensor_mm(sensor_mm)
    K = np.array(cal.K, dtype=float)
    K[0, 1] = 0.0  # skew is dropped (with a warning) before anything is built
    settings = camera_settings(replace(cal, K=K), sensor_mm, fit)
    check_camera_settings(f"a {cal.image_size[0]}x{cal.image_size[1]} px calibration at a {sensor_mm:g} mm sensor",
                          settings)
    for view in cal.views:
        with np.errstate(invalid="ignore", over="ignore"):
            try:
                matrix = matrix_world_from_pose(view.rvec, view.tvec)
            except (ValueError, np.linalg.LinAlgError):
                matrix = np.full((4, 4), np.nan)
        if not np.all(np.isfinite(matrix)):
            raise InputError(f"view {view.name!r}: its pose (rvec {np.asarray(view.rvec).tolist()}) gives a camera "
                             "that is not a number (NaN); the calibration is broken")
        if np.abs(matrix).max() > 1e30:
            raise InputError(f"view {view.name!r}: its pose puts the camera {np.abs(matrix[:3, 3]).max():.3g} m "
                             "away, more than Blender can hold; the calibration is broken")


def view_frames(cal: Calibration, photos: dict[str, str]) -> dict[str, int]:
    """{view name: frame}: the photo's file number minus the first one, plus 1, when the photos form a
    numbered sequence (left01.jpg ... left13.jpg; a missing number is a frame that holds the previous
    photo), else the view's position in photo order, from 1. The clip shows the same photo at each
    view's frame (plates.py)."""
    paths = [photos.get(v.name) for v in cal.views]
    if all(paths):
        by_path = sequence_frames(paths)
        if by_path is not None and max(by_path.values()) <= MAX_FRAMES_PER_VIEW * len(paths):
            return {v.name: by_path[p] for v, p in zip(cal.views, paths)}
    return {v.name: i + 1 for i, v in enumerate(cal.views)}


@dataclass
class ClipFrames:
    """A user's movie clip the calibration's views are frames of: the clip, and the scene frame at
    which it shows each view's frame (active_clip.ClipTiming). Build Scene then sets that clip's
    tracking camera and keys the animated camera at those frames, instead of making a clip of the
    photos; the scene's frame range stays the user's."""

    clip: object
    frames: dict

    @classmethod
    def of(cls, clip, view_names) -> "ClipFrames":
        """The clip's scene frame of each view named clip#frame, as the clip is timed now."""
        from ..active_clip import clip_timing, view_number

        timing = clip_timing(clip)
        return cls(clip, {name: timing.scene_frame(view_number(name)) for name in view_names})


@dataclass
class Plates:
    """The pictures a build shows, for the views whose photo is on disk and of the calibration's size.

    Attributes:
        displayed: {view name: the photo as displayed (upright)}: the movie clip's frames.
        undistorted: {view name: that photo undistorted with the lens}: its camera's background.
        missing: the views whose photo is not on disk.
    """

    displayed: dict = field(default_factory=dict)
    undistorted: dict = field(default_factory=dict)
    missing: list = field(default_factory=list)


def _plates(cal: Calibration, photos: dict[str, str], plate_dir, warnings: list[str]) -> Plates:
    plates = Plates()
    stmap = None
    for view in cal.views:
        path = photos.get(view.name)
        if not path or not os.path.isfile(path):
            plates.missing.append(view.name)
            continue
        try:
            stmap = stmap or undistort_map(cal)
            plates.undistorted[view.name] = undistorted_photo_path(path, cal, stmap, plate_dir)
            plates.displayed[view.name] = displayed_path(path, plate_dir)
        except CalibrationError as error:  # unreadable now, another size, or the cache cannot be written
            warnings.append(f"{view.name}: {error}; its camera has no background and the clip skips it")
    return plates


def _missing_photos_warning(missing: list[str], photos: dict[str, str]) -> str:
    listed = f"{', '.join(missing[:3])}{' ...' if len(missing) > 3 else ''}"
    where = {os.path.dirname(photos[m]) for m in missing if photos.get(m)}
    looked = f" (looked in {', '.join(sorted(where))})" if where else ""
    return (f"{len(missing)} photo(s) not found{looked}: {listed}; their cameras have no background. Give the "
            "photos' folder (--photos FOLDER on the command line, or Add Photos in the panel)")


def _render_size_note(scene, settings) -> str | None:
    """What the build changes in the scene's render settings, each change with what it was; None when
    nothing changes."""
    render = scene.render
    size, was_size = (settings.resolution_x, settings.resolution_y), (render.resolution_x, render.resolution_y)
    aspect = (round(settings.pixel_aspect_x, 6), round(settings.pixel_aspect_y, 6))
    was_aspect = (round(render.pixel_aspect_x, 6), round(render.pixel_aspect_y, 6))
    changes = []
    if size != was_size:
        changes.append(f"at {size[0]} x {size[1]} px (it was {was_size[0]} x {was_size[1]})")
    if render.resolution_percentage != 100:
        changes.append(f"at 100 % (it was {render.resolution_percentage} %)")
    if aspect != was_aspect:
        changes.append(f"with pixel aspect {aspect[0]:g}:{aspect[1]:g} (it was {was_aspect[0]:g}:{was_aspect[1]:g})")
    if not changes:
        return None
    return f"the scene now renders {', '.join(changes)}: the photos' size and pixel aspect, for every camera"


def build_scene(scene, name: str, cal: Calibration, photos: dict[str, str], sensor_mm: float = 36.0,
                fit: str = "AUTO", store: bool = True, plate_dir=None, clip_models=CLIP_MODELS,
                own_scene: bool = False, clip_frames: ClipFrames | None = None) -> BuildReport:
    """Build (or update) the collection `name` in `scene` from `cal`.

    Args:
        scene: the bpy Scene to build in.
        name: the calibration's name; names the collection and tags every datablock.
        cal: the calibration (views with poses, K, distortion).
        photos: {view name: absolute photo path}; missing or absent photos only lose the backgrounds
            and the clip.
        sensor_mm: sensor size along the fitted side, millimetres; fit: Blender's sensor_fit.
        store: also keep the result in the .blend (text `<name>.calibration.json`).
        plate_dir: where upright copies, undistorted backgrounds and the clip's own sequence go
            (plates.py); None = the per-user cache, `plates.default_plate_dir()`. The photos
            themselves are never written.
        clip_models: the clip lens models the user allows; the best of them is used (clip_lens.py).
        own_scene: `scene` was made for this build (the headless commands): it gets the colour
            settings that pass a plate through untouched. A user's scene only gets a warning.
        clip_frames: the views are frames of this clip (ClipFrames); `photos` are their stills.
    Raises:
        InputError: `check_buildable`'s refusals, before anything is built.
    """
    check_buildable(cal, sensor_mm, fit)
    if clip_frames is not None:
        check_clip_frames(cal, clip_frames)
    warnings: list[str] = []
    cal_blender = _without_skew(cal, warnings)
    collection = ownership.ensure_collection(scene, name)
    report = BuildReport(collection=collection, warnings=warnings)
    settings = camera_settings(cal_blender, sensor_mm, fit)
    note = _render_size_note(scene, settings)
    if note:
        report.notes.append(note)
    apply_render_settings(scene, settings)
    if own_scene:
        make_plate_safe(scene)
    elif plate_warning(scene):
        warnings.append(plate_warning(scene))

    has_board = len(cal_blender.board.object_points) > 0
    keep = {BOARD_ROLE, GRID_ROLE, ANIMATED_ROLE, OVERSCAN_ROLE} if has_board else {ANIMATED_ROLE, OVERSCAN_ROLE}
    plate_dir = default_plate_dir() if plate_dir is None else plate_dir
    plates = _plates(cal_blender, photos, plate_dir, warnings)
    for view in cal_blender.views:
        report.cameras.append(build_view_camera(collection, name, cal_blender, view,
                                                plates.undistorted.get(view.name), settings))
        keep.add(f"view:{view.name}")
    if plates.missing:
        warnings.append(_missing_photos_warning(plates.missing, photos))
    ownership.remove_stale_objects(collection, name, keep)

    if clip_frames is None:  # a clip of the photos, and the scene's range over their frames
        report.frames = view_frames(cal_blender, photos)
        _movie_clip(report, name, cal_blender, plates, plate_dir, sensor_mm, clip_models)
        if report.frames:
            scene.frame_start, scene.frame_end = min(report.frames.values()), max(report.frames.values())
    else:  # the user's clip at its own frames; its range is the user's shot, left as it is
        report.frames = {v.name: clip_frames.frames[v.name] for v in cal_blender.views}
        _user_clip(report, cal_blender, clip_frames.clip, sensor_mm, clip_models)
    report.animated = build_animated_camera(collection, name, cal_blender, report.frames, settings, report.clip)
    if has_board:
        report.board = build_board(collection, name, cal_blender.board)
        report.grid = build_board_grid(collection, name, cal_blender.board)
    else:  # e.g. imported from an OpenCV file: the intrinsics without the board they came from
        warnings.append("the calibration has no board points, so no board plane was built")
    fingerprint = result_store.calibration_fingerprint(cal)
    oc = _overscan_render(report, scene, name, cal_blender, settings, sensor_mm, fit)
    if report.overscan_scene is not None:
        report.overscan_scene[BUILT_FOR_KEY] = fingerprint
    report.compositor = build_compositor(
        scene, name, cal_blender, report.clip, oc, report.overscan_scene,
        overscan_render_image(name, report.overscan_scene) if oc else None, scene.frame_end,
        frames_ready=frames_ready(report.overscan_scene, fingerprint))
    _scale_frustums(report, cal_blender)
    if family(cal_blender.model) == FISHEYE:  # Cycles' own fisheye camera holds the lens (fisheye_camera.py)
        warnings += make_fisheye_cameras(scene, cal_blender, [*report.cameras, report.animated], sensor_mm,
                                         clip=report.clip)[1]
    _hidden_by(report, scene)
    if report.grid is not None:
        try:
            report.grid.hide_set(True)  # Look Through shows it
        except RuntimeError:  # not in the active view layer (a build into a scene not being viewed)
            report.grid.hide_viewport = True
    scene.camera = report.cameras[0] if report.cameras else report.animated
    if store:
        result_store.store_result(name, cal, photos)
    collection["zhang_calib_rms_px"] = float(cal.rms_px)
    collection[ownership.BUILT_FROM_KEY] = fingerprint
    return report


def _movie_clip(report: BuildReport, name: str, cal: Calibration, plates: Plates, plate_dir, sensor_mm: float,
                clip_models) -> None:
    """The photos as a clip, its tracking camera the best allowed lens model; fills report.clip(_choice)."""
    by_frame = {report.frames[v]: f for v, f in plates.displayed.items()}
    if not by_frame:
        report.warnings.append("no movie clip: no photo is on disk")
        return
    try:
        first = clip_first_file(name, by_frame, plate_dir)
    except (CalibrationError, OSError) as error:
        report.warnings.append(f"no movie clip: {error}")
        return
    choice = choose_clip_lens(cal, clip_models, sensor_mm)
    clip = build_clip(name, cal.image_size, first, choice.settings, choice.lens_note)
    if clip is not None:
        _record_clip(report, cal, clip, choice)


def _user_clip(report: BuildReport, cal: Calibration, clip, sensor_mm: float, clip_models) -> None:
    """The user's clip gets the best allowed lens model as its tracking camera; fills report.clip(_choice)."""
    choice = choose_clip_lens(cal, clip_models, sensor_mm)
    apply_clip_camera(clip, choice.settings, choice.lens_note)
    _record_clip(report, cal, clip, choice)


def _record_clip(report: BuildReport, cal: Calibration, clip, choice) -> None:
    """report.clip and its lens choice, and the report's line on what that lens model loses."""
    report.clip, report.clip_choice = clip, choice
    if family(cal.model) != FISHEYE:  # a fisheye build reports the clip's note with its cameras
        (report.notes if choice.exact else report.warnings).append(choice.message)


def check_clip_frames(cal: Calibration, clip_frames: ClipFrames) -> None:
    """Refuse a clip of another size, or views it has no frame for, before anything is built."""
    clip = clip_frames.clip
    if tuple(clip.size) != tuple(cal.image_size):
        raise InputError(f"the clip {clip.name!r} is {clip.size[0]} x {clip.size[1]} px, but the calibration is "
                         f"{cal.image_size[0]} x {cal.image_size[1]} px: it was calibrated from other footage")
    missing = [v.name for v in cal.views if v.name not in clip_frames.frames]
    if missing:
        raise InputError(f"the calibration's view {missing[0]!r} is not a frame of the clip {clip.name!r}")


def _hidden_by(report: BuildReport, scene) -> None:
    """Warn of the user's objects that enclose the build (the default cube around a small board)."""
    from ..viewport import enclosing_objects, world_points

    points = world_points([*report.cameras, report.board])
    hiding = enclosing_objects(scene, points, report.collection.objects)
    if hiding:
        names = ", ".join(repr(o.name) for o in hiding)
        report.warnings.append(f"{names} (not ours) encloses the board and its cameras and hides them in the "
                               "viewport: hide it (H) or move it to see them")


def _scale_frustums(report: BuildReport, cal: Calibration) -> None:
    """Draw the cameras at the board's scale: Blender's default 1 m frustums would dwarf a 20 cm board
    photographed from 40 cm, and hide it in the viewport."""
    points = cal.board.object_points
    if len(points) < 2:
        return
    size = max(0.01, 0.5 * float(np.ptp(points, axis=0).max()))  # Blender's smallest display size
    for obj in [*report.cameras, report.animated, report.overscan]:
        if obj is not None:
            obj.data.display_size = size


def _overscan_render(report: BuildReport, scene, name: str, cal: Calibration, settings, sensor_mm: float,
                     fit: str):
    """The overscan render camera and scene (docs/stmaps.md); returns the OverscanCamera, or None for a
    lens that needs more than MAX_AUTO_OVERSCAN, which then has no exact paths (with a warning)."""
    from ...core.tools.overscan import overscan_camera

    try:
        oc = overscan_camera(cal, "auto")
        oc_settings = overscan_camera_settings(oc, settings, sensor_mm, fit)
        check_camera_settings(f"the overscan render camera ({oc.size[0]}x{oc.size[1]} px)", oc_settings)
    except CalibrationError as error:
        report.warnings.append(f"no overscan camera and no exact (ST map) distortion paths: {error}")
        return None
    report.overscan, report.overscan_scene = build_overscan_render(
        report.collection, name, scene, oc, oc_settings, report.animated)
    make_plate_safe(report.overscan_scene)  # our scene: what it shows and renders is not tone-mapped
    return oc
