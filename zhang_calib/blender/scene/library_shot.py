"""A shot through a lens that changes: a camera whose focal length is animated, rebuilt with a lens
library's intrinsics at every frame, and the per-frame ST maps of the exact compositor path.

The user's camera is read, never changed: its `lens` (and, where the library varies focus, its depth of
field's focus distance) at each frame is the marked setting of the shot. For each frame the library
gives the calibrated lens there (core/library/evaluate.py), and our camera `<name> lens`, which follows
the user's camera (Copy Transforms), gets a key per frame on lens and shift; `<name> overscan` under it
gets the overscanned render camera's keys (one overscan factor for the shot: the largest any frame
needs, so the render size is fixed). Blender keeps the pixel aspect in the scene and cannot key it, so
the shot takes one (the frames' median fy / fx) and the report says what that costs where the library's
aspect varies; a library built with --fix-aspect (an anamorphic one: one --fix squeeze) has none to lose. The undistort and redistort ST maps of every frame are written as
EXR sequences (`<name> stmaps/undistort.####.exr`, `redistort.####.exr` beside the saved .blend, or in
the plate cache for an unsaved one), the frame number in the name, for the exact paths (docs/stmaps.md).
The compositor's exact paths (compositor.py) read those sequences, so at frame N they apply frame N's lens:
the redistort path on the overscan render's frames, and with a clip the undistort path on the plate. Where
Blender's Map UV node has no bilinear filter (4.2-4.5) the four taps of each map are sequences too
(`<name> stmaps/taps/`, stmap_nodes.py). A clip's tracking camera can hold one lens only: it gets the
station nearest the shot's median setting, and the report says which.
"""
from __future__ import annotations

import os
import re
from dataclasses import dataclass, field

import bpy

from ...core.library.evaluate import calibration_at
from ...core.library.interpolate import dioptres
from ...core.library.record import LensLibrary
from ...core.tools.overscan import overscan_camera
from ...core.tools.stmap import bilinear_taps, build_stmap
from . import ownership
from .cameras import apply_render_settings, camera_settings, ensure_camera_data, fill_camera_data
from .clip_lens import CLIP_MODELS, choose_clip_lens
from .compositor import build_compositor
from .movie_clip import apply_clip_camera
from .overscan_render import (
    BUILT_FOR_KEY,
    build_overscan_render,
    frames_ready,
    overscan_camera_settings,
    overscan_render_image,
)
from .stmap_images import save_exr
from .stmap_nodes import TAPS_FOLDER, MapSequence, map_uv_is_bilinear

ROLE = "library lens"
KEYED = ("lens", "shift_x", "shift_y")


@dataclass
class LibraryShot:
    """What the build made.

    Attributes:
        camera: our camera object, keyed per frame.
        overscan: the overscan render camera under it.
        settings: {frame: (focal_mm, focus_m)} read from the user's camera.
        stmap_folder: where the per-frame maps are.
        station: the station the clip's tracking camera holds, or None without a clip.
        compositor: the compositor's exact paths on the per-frame maps (compositor.Compositor).
        notes: sentences for the user.
    """

    camera: object
    overscan: object
    settings: dict
    stmap_folder: str
    station: str | None = None
    compositor: object = None
    notes: list = field(default_factory=list)


def _fcurve(idblock, path: str):
    from .animated_camera import _fcurves

    action = idblock.animation_data.action if idblock.animation_data else None
    return next((c for c in _fcurves(action) if c.data_path == path), None) if action else None


def shot_settings(camera_obj, frames, varies_focus: bool) -> dict[int, tuple[float, float | None]]:
    """{frame: (marked focal length mm, focus distance m or None)} of the user's camera at each frame."""
    data = camera_obj.data
    lens_curve = _fcurve(data, "lens")
    focus_curve = _fcurve(data, "dof.focus_distance") if varies_focus else None
    out = {}
    for frame in frames:
        focal = lens_curve.evaluate(frame) if lens_curve else data.lens
        focus = None
        if varies_focus:
            focus = focus_curve.evaluate(frame) if focus_curve else data.dof.focus_distance
        out[frame] = (float(focal), None if focus is None else float(focus))
    return out


def _folder_name(owner: str) -> str:
    return (re.sub(r'[\\/:*?"<>|]+', "_", owner).strip() or "zhang_calib") + " stmaps"


def _key(cam, settings, frame: int) -> None:
    fill_camera_data(cam, settings)
    for path in KEYED:
        cam.keyframe_insert(path, frame=frame)


def _one_aspect(calibrations: dict, image_size) -> tuple[dict, float, float]:
    """The calibrations with fy = fx * a for one pixel aspect a (their median fy / fx): Blender keeps
    the pixel aspect in the scene, not the camera, and cannot key it; an anamorphic lens's squeeze
    becomes a too. Returns (them, a, the largest error that makes, pixels: vertical at the frame's top
    and bottom edge, or for an anamorphic lens anywhere in the frame, `_moved_px`)."""
    import numpy as np
    from dataclasses import replace

    from ...core.lens.distortion import ANAMORPHIC, family

    aspects = {f: c.fy / c.fx for f, c in calibrations.items()}
    a = float(np.median(list(aspects.values())))
    half = 0.5 * image_size[1]
    worst, out = 0.0, {}
    for frame, cal in calibrations.items():
        K = np.array(cal.K, float)
        if family(cal.model) == ANAMORPHIC:  # its pixel aspect is its squeeze, which its distortion reads too
            K[1, 1] = K[0, 0] * a
            held = replace(cal, K=K, distortion=dict(cal.distortion, squeeze=a))
            worst = max(worst, _moved_px(cal, held))
            out[frame] = held
            continue
        worst = max(worst, abs(K[1, 1] - K[0, 0] * a) * half / K[1, 1])
        K[1, 1] = K[0, 0] * a
        out[frame] = replace(cal, K=K)
    return out, a, worst


def _moved_px(cal, held) -> float:
    """The largest distance, pixels, between where `cal` and `held` put what `cal` sees at a 9 x 9 grid of
    pixels across the frame (its edges included)."""
    import numpy as np

    from ...core.lens.distortion import full_vector
    from ...core.lens.undistort import pixels_from_rays, rays_from_pixels

    w, h = cal.image_size
    uv = np.stack(np.meshgrid(np.linspace(0, w - 1, 9), np.linspace(0, h - 1, 9)), axis=-1).reshape(-1, 2)
    rays, ok = rays_from_pixels(np.asarray(cal.K, float), full_vector(cal.model, cal.distortion), uv, cal.model)
    moved, ok_held = pixels_from_rays(np.asarray(held.K, float), full_vector(held.model, held.distortion), rays,
                                      held.model)
    keep = ok & ok_held
    return float(np.abs(moved[keep] - uv[keep]).max()) if keep.any() else 0.0


def _constant(idblock, paths=None) -> None:
    """Our keys hold from frame to frame (a key per frame: nothing between frames to invent)."""
    from .animated_camera import _fcurves

    if idblock.animation_data and idblock.animation_data.action:
        for curve in _fcurves(idblock.animation_data.action):
            if paths is None or curve.data_path in paths:
                for key in curve.keyframe_points:
                    key.interpolation = "CONSTANT"


def _one_aspect_hint(model: str, aspect: float) -> str:
    from ...core.lens.distortion import ANAMORPHIC, family

    if family(model) == ANAMORPHIC:  # the squeeze is the aspect, and its distortion reads it too
        return f"in the frame: build the library with one squeeze, --fix squeeze={aspect:.4g}"
    return "at the top and bottom edges: build the library with --fix-aspect (square pixels)"


def nearest_station(library: LensLibrary, focal_mm: float, focus_m: float | None):
    """The station closest to a setting (focal length relative to the range, focus in dioptres)."""
    grid = library.grid()
    span_z = max(grid.zooms[-1] - grid.zooms[0], 1e-9)
    span_f = max(grid.dioptres[-1] - grid.dioptres[0], 1e-9)

    def distance(s):
        dz = (s.settings.focal_mm - focal_mm) / span_z
        df = 0.0 if focus_m is None else (dioptres(s.settings.focus_m) - dioptres(focus_m)) / span_f
        return dz * dz + df * df
    return min(library.stations, key=distance)


def shot_fingerprint(overscans: dict, sensor_mm: float, fit: str) -> str:
    """A short digest of what the shot's overscan render camera sees at every frame (its K per frame, the
    size, the sensor): equal for a rebuild of the same shot, so overscan frames rendered for it still
    count (overscan_render.frames_ready), different for any other lens, range or setting."""
    import hashlib
    import json

    record = {"frames": {str(f): [list(map(float, row)) for row in oc.K] for f, oc in sorted(overscans.items())},
              "size": [int(v) for v in next(iter(overscans.values())).size], "sensor_mm": float(sensor_mm),
              "fit": fit}
    return "shot " + hashlib.sha1(json.dumps(record, sort_keys=True).encode()).hexdigest()[:16]


def build_library_shot(scene, owner: str, library: LensLibrary, camera_obj, sensor_mm: float = 36.0,
                       fit: str = "AUTO", plate_dir=None, clip=None, library_path: str = "",
                       clip_models=CLIP_MODELS) -> LibraryShot:
    """Key our camera with the library's lens at every frame of the scene's range (module docstring).

    Raises:
        InputError: a frame whose focal length (or focus) lies outside the library's range, by frame.
    """
    steps = library_shot_steps(scene, owner, library, camera_obj, sensor_mm, fit, plate_dir, clip, library_path,
                               clip_models)
    while True:
        try:
            next(steps)
        except StopIteration as done:
            return done.value


def library_shot_steps(scene, owner: str, library: LensLibrary, camera_obj, sensor_mm: float = 36.0,
                       fit: str = "AUTO", plate_dir=None, clip=None, library_path: str = "",
                       clip_models=CLIP_MODELS):
    """`build_library_shot` a step at a time, for a caller that shows progress and may stop between steps
    (the Build Shot button): a generator that yields (steps done, steps in all, what it does now) after
    each frame's lens and after each frame's maps, and returns the LibraryShot (StopIteration.value).

    Until its last step it only evaluates lenses and writes the map files: the scene itself (our
    cameras, their keys, the compositor, the clip) changes in the last step alone, so stopping between
    steps leaves the scene as it was.
    """
    from ...core.errors import InputError
    from .plates import default_plate_dir

    grid = library.grid()
    frames = range(scene.frame_start, scene.frame_end + 1)
    settings = shot_settings(camera_obj, frames, grid.varies_focus)
    total = 2 * len(frames)
    keys, cache = {}, {}  # one calibration per distinct setting, shared by its frames
    for done, (frame, (focal, focus)) in enumerate(settings.items(), 1):
        key = (round(focal, 6), None if focus is None else round(focus, 6))
        if key not in cache:
            try:
                cache[key] = calibration_at(library, focal, focus, source=library_path)
            except InputError as error:
                raise InputError(f"frame {frame} of {camera_obj.name!r}: {error}") from None
        keys[frame] = key
        yield done, total, f"the lens at frame {frame}"
    cache, aspect, aspect_error = _one_aspect(cache, library.image_size)
    calibrations = {frame: cache[key] for frame, key in keys.items()}
    factor = max(overscan_camera(c, "auto").factor for c in cache.values())
    overscans = {frame: overscan_camera(c, factor) for frame, c in calibrations.items()}
    # Beside the saved .blend (the shot's own files, as the overscan render's frames are), else the cache.
    base = plate_dir or (os.path.dirname(bpy.data.filepath) if bpy.data.filepath else default_plate_dir())
    folder = os.path.join(str(base), _folder_name(owner))
    os.makedirs(folder, exist_ok=True)
    sequences = {d: MapSequence(folder, d, frames[0], frames[-1]) for d in ("undistort", "redistort")}
    taps = not map_uv_is_bilinear()  # 4.2-4.5: the compositor reads the four taps of each map
    if taps:
        os.makedirs(os.path.join(folder, TAPS_FOLDER), exist_ok=True)
    maps: dict = {}  # a setting held over several frames is mapped once
    for done, (frame, cal) in enumerate(calibrations.items(), len(frames) + 1):
        for direction, sequence in sequences.items():
            key = (id(cal), direction)
            if key not in maps:
                stmap = build_stmap(cal, direction, overscans[frame])
                maps[key] = (stmap.rgba(), bilinear_taps(stmap) if taps else [])
            rgba, tap_arrays = maps[key]
            save_exr(sequence.path(frame), rgba)
            for k, tap in enumerate(tap_arrays):
                save_exr(sequence.tap_path(k, frame), tap)
        yield done, total, f"the ST maps of frame {frame}"

    collection = ownership.ensure_collection(scene, owner)
    cam = ensure_camera_data(owner, ROLE, f"{owner} lens")
    cam.animation_data_clear()
    obj = ownership.ensure_object(collection, owner, ROLE, f"{owner} lens", cam)
    constraint = obj.constraints.get("zhang_calib follow") or obj.constraints.new("COPY_TRANSFORMS")
    constraint.name = "zhang_calib follow"
    constraint.target = camera_obj
    plate = camera_settings(calibrations[frames[0]], sensor_mm, fit)
    apply_render_settings(scene, plate)
    first_oc = overscans[frames[0]]
    oc_obj, render_scene = build_overscan_render(collection, owner, scene, first_oc,
                                                 overscan_camera_settings(first_oc, plate, sensor_mm, fit), obj)
    oc_obj.data.animation_data_clear()
    for frame, cal in calibrations.items():
        settings_f = camera_settings(cal, sensor_mm, fit)
        _key(cam, settings_f, frame)
        _key(oc_obj.data, overscan_camera_settings(overscans[frame], settings_f, sensor_mm, fit), frame)
    _constant(cam)
    _constant(oc_obj.data)

    obj["zhang_calib_library"] = library_path or library.name
    shot = LibraryShot(obj, oc_obj, settings, folder)
    # The exact paths on the per-frame maps; until the overscan frames are rendered (Render Overscan
    # Frames), this scene's plain render drives the output, as after Build Scene.
    fingerprint = shot_fingerprint(overscans, sensor_mm, fit)
    render_scene[BUILT_FOR_KEY] = fingerprint
    shot.compositor = build_compositor(scene, owner, None, clip, first_oc, render_scene,
                                       overscan_render_image(owner, render_scene), scene.frame_end,
                                       frames_ready=frames_ready(render_scene, fingerprint), maps=sequences)
    focals = sorted(f for f, _ in settings.values())
    shot.notes.append(f"{obj.name!r} follows {camera_obj.name!r} with the library's lens at each of its "
                      f"{len(settings)} frames ({focals[0]:g}-{focals[-1]:g} mm); per-frame ST maps in {folder}, "
                      f"overscan {factor:.4f} for the whole shot")
    paths = "distort render and undistort plate paths read" if clip is not None else "distort render path reads"
    shot.notes.append(f"the compositor's exact {paths} them frame by frame; Render Overscan Frames renders "
                      f"the frames the distort path bends")
    if aspect_error > 0.01:
        shot.notes.append(f"warning: the library's pixel aspect (fy / fx) varies over the shot; Blender holds one per "
                          f"scene ({aspect:.6f}), which puts frames up to {aspect_error:.2f} px off "
                          f"{_one_aspect_hint(library.model, aspect)}")
    if clip is not None:
        median = focals[len(focals) // 2]
        focus = next((f for _, f in settings.values() if f is not None), None)
        station = nearest_station(library, median, focus)
        choice = choose_clip_lens(station.calibration, clip_models, sensor_mm)
        apply_clip_camera(clip, choice.settings, choice.lens_note)
        clip["zhang_calib_station"] = station.name
        shot.station = station.name
        shot.notes.append(f"the clip {clip.name!r} holds one lens: station {station.name}, the nearest to the "
                          f"shot's median {median:g} mm; frames elsewhere use {obj.name!r} and the per-frame maps")
    return shot
