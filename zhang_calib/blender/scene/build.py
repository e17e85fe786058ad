"""Build Scene: a calibration turned into one collection of cameras, an animated camera, the board,
a movie clip and the compositor set-up, and the result stored in the .blend.

Running it again with the same name updates the same datablocks (found by their ownership tags) and
removes only our objects that no longer have a view; the user's own objects are never touched.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field, replace

import bpy
import numpy as np

from ...core.distortion import FISHEYE, family
from ...core.errors import CalibrationError
from ...core.projection import has_skew
from ...core.types import Calibration
from .. import result_store
from . import ownership
from .animated_camera import ROLE as ANIMATED_ROLE
from .animated_camera import build_animated_camera
from .board_plane import ROLE as BOARD_ROLE
from .board_plane import build_board
from .cameras import apply_render_settings, build_view_camera, camera_settings
from .compositor import Compositor, build_compositor
from .fisheye_camera import make_fisheye_cameras
from .movie_clip import build_clip, sequence_frames
from .overscan_render import ROLE as OVERSCAN_ROLE
from .overscan_render import build_overscan_render, overscan_camera_settings, overscan_render_image
from .plates import clip_first_file, default_plate_dir, displayed_path

#: A numbered sequence keeps its file numbers as frames unless that would make more than half of the
#: clip's frames holds of a previous photo (IMG_0001 and IMG_0500 would give a 500-frame clip).
MAX_FRAMES_PER_VIEW = 2


@dataclass
class BuildReport:
    """What a build made, for the operator's report and the batch summary."""

    collection: bpy.types.Collection
    cameras: list = field(default_factory=list)
    animated: object = None
    board: object = None
    clip: object = None
    compositor: Compositor | None = None
    overscan: object = None
    overscan_scene: object = None
    frames: dict = field(default_factory=dict)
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


def _displayed_photos(cal: Calibration, photos: dict[str, str], plate_dir, warnings: list[str]) -> dict[str, str]:
    """{view name: the file Blender shows for it} (an upright copy for an EXIF-rotated photo), for the
    views whose photo is on disk."""
    shown = {}
    for view in cal.views:
        path = photos.get(view.name)
        if not path or not os.path.isfile(path):
            continue
        try:
            shown[view.name] = displayed_path(path, plate_dir)
        except CalibrationError as error:  # unreadable now, or the cache cannot be written
            warnings.append(f"{view.name}: {error}; its camera has no background")
    return shown


def build_scene(scene, name: str, cal: Calibration, photos: dict[str, str], sensor_mm: float = 36.0,
                fit: str = "AUTO", store: bool = True, plate_dir=None) -> BuildReport:
    """Build (or update) the collection `name` in `scene` from `cal`.

    Args:
        scene: the bpy Scene to build in.
        name: the calibration's name; names the collection and tags every datablock.
        cal: the calibration (views with poses, K, distortion).
        photos: {view name: absolute photo path}; missing or absent photos only lose the backgrounds
            and the clip.
        sensor_mm: sensor size along the fitted side, millimetres; fit: Blender's sensor_fit.
        store: also keep the result in the .blend (text `<name>.calibration.json`).
        plate_dir: where upright copies and the clip's own sequence go (plates.py); None = the
            per-user cache, `plates.default_plate_dir()`. The photos themselves are never written.
    """
    warnings: list[str] = []
    cal_blender = _without_skew(cal, warnings)
    collection = ownership.ensure_collection(scene, name)
    report = BuildReport(collection=collection, warnings=warnings)
    settings = camera_settings(cal_blender, sensor_mm, fit)
    apply_render_settings(scene, settings)

    has_board = len(cal_blender.board.object_points) > 0
    keep = {BOARD_ROLE, ANIMATED_ROLE, OVERSCAN_ROLE} if has_board else {ANIMATED_ROLE, OVERSCAN_ROLE}
    plate_dir = default_plate_dir() if plate_dir is None else plate_dir
    shown = _displayed_photos(cal_blender, photos, plate_dir, warnings)
    missing = []
    for view in cal_blender.views:
        path = photos.get(view.name)
        if not path or not os.path.isfile(path):
            missing.append(view.name)
        report.cameras.append(build_view_camera(collection, name, cal_blender, view, shown.get(view.name), settings))
        keep.add(f"view:{view.name}")
    if missing:
        warnings.append(f"{len(missing)} photo(s) not found ({', '.join(missing[:3])}"
                        f"{' ...' if len(missing) > 3 else ''}); their cameras have no background")
    ownership.remove_stale_objects(collection, name, keep)

    report.frames = view_frames(cal_blender, photos)
    by_frame = {report.frames[v]: f for v, f in shown.items()}
    first = None
    if not by_frame:
        warnings.append("no movie clip: the photos are not on disk")
    else:
        try:
            first = clip_first_file(name, by_frame, plate_dir)
        except (CalibrationError, OSError) as error:
            warnings.append(f"no movie clip: {error}")
    report.clip = build_clip(name, cal_blender, first, sensor_mm)
    report.animated = build_animated_camera(collection, name, cal_blender, report.frames, settings, report.clip)
    if has_board:
        report.board = build_board(collection, name, cal_blender.board)
    else:  # e.g. imported from an OpenCV file: the intrinsics without the board they came from
        warnings.append("the calibration has no board points, so no board plane was built")
    frames = sorted(report.frames.values())
    if frames:
        scene.frame_start, scene.frame_end = frames[0], frames[-1]
    oc = _overscan_render(report, scene, name, cal_blender, settings, sensor_mm, fit)
    report.compositor = build_compositor(
        scene, name, cal_blender, report.clip, oc, report.overscan_scene,
        overscan_render_image(name, report.overscan_scene) if oc else None, scene.frame_end)
    _scale_frustums(report, cal_blender)
    if family(cal_blender.model) == FISHEYE:  # Cycles' own fisheye camera holds the lens (fisheye_camera.py)
        warnings += make_fisheye_cameras(scene, cal_blender, [*report.cameras, report.animated], sensor_mm,
                                         clip=report.clip)[1]
    scene.camera = report.cameras[0] if report.cameras else report.animated
    if store:
        result_store.store_result(name, cal, photos)
    collection["zhang_calib_rms_px"] = float(cal.rms_px)
    return report


def _scale_frustums(report: BuildReport, cal: Calibration) -> None:
    """Draw the cameras at the board's scale: Blender's default 1 m frustums would dwarf a 20 cm board
    photographed from 40 cm, and hide it in the viewport."""
    points = cal.board.object_points
    if len(points) < 2:
        return
    size = 0.5 * float(np.ptp(points, axis=0).max())
    for obj in [*report.cameras, report.animated, report.overscan]:
        if obj is not None:
            obj.data.display_size = size


def _overscan_render(report: BuildReport, scene, name: str, cal: Calibration, settings, sensor_mm: float,
                     fit: str):
    """The overscan render camera and scene (docs/stmaps.md); returns the OverscanCamera, or None for a
    lens that needs more than MAX_AUTO_OVERSCAN, which then has no exact paths (with a warning)."""
    from ...core.overscan import overscan_camera

    try:
        oc = overscan_camera(cal, "auto")
    except CalibrationError as error:
        report.warnings.append(f"no overscan camera and no exact (ST map) distortion paths: {error}")
        return None
    report.overscan, report.overscan_scene = build_overscan_render(
        report.collection, name, scene, oc, overscan_camera_settings(oc, settings, sensor_mm, fit), report.animated)
    return oc
