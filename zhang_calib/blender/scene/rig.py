"""Build Scene for a rig: one empty per instant with the rig's cameras as its children, an animated rig
for playing through the instants, the board, and Blender's stereo 3D for a pair.

- **An empty per instant** (`<rig> <instant>`) stands where the reference camera was then, in a
  camera's axes (looking down its -Z, Y up: the pose `core/tools/blender_camera.matrix_world_from_pose`
  gives a camera). Each rig camera is its child at the camera's fixed place in the rig, with its own
  lens (K, sensor, shift for its own image size; a Cycles fisheye for a fisheye) and, where that camera
  saw the board at that instant and the photo is on disk, its photo undistorted with its own lens as the
  background. Every camera is there at every instant: a camera that did not see the board still stood
  where the rig puts it.
- **The animated rig** (`<rig> rig`): an empty keyed at frame k with instant k's pose (constant
  interpolation), and one camera per rig camera under it. The scene camera is its first (or left) one;
  the scene's frames are the instants', and a current frame outside them goes to frame 1.
- **Stereo 3D** for a rig of two: the scene's views on, format MULTIVIEW, so that each eye renders through
  its own calibrated camera (its own rotation and lens, not Blender's idealised offset), the left and
  right views' suffixes `_L` and `_R` on the two cameras' names, and each camera's interocular distance
  set to the baseline (what Blender's STEREO_3D format would use). The left camera is the one further to
  the left (-x) in the reference camera's frame, whichever was given first.

Everything is tagged with the rig's name and a role (ownership.py): rebuilding the rig updates it in
place and a second rig (or a single camera's build) of another name never replaces it. Blender renders
one resolution per scene: it is the reference camera's, and cameras of another size say so.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field

import bpy
import numpy as np
from mathutils import Matrix

from ...core.errors import CalibrationError
from ...core.lens.distortion import ANAMORPHIC, FISHEYE, family
from ...core.rig.record import Rig, RigCamera, pose_matrix
from ...core.rig.rig_file import rig_to_json
from ...core.tools.blender_camera import matrix_world_from_pose
from . import ownership
from .animated_camera import _fcurves
from .board_plane import build_board
from .build import check_buildable
from .cameras import apply_render_settings, camera_settings, ensure_camera_data, fill_camera_data, set_background_photo
from .fisheye_camera import make_fisheye_cameras
from .plates import default_plate_dir
from .undistorted_photos import undistort_map, undistorted_photo_path

#: Blender's default stereo views and the suffixes their cameras' names end in.
STEREO_SUFFIXES = {"left": "_L", "right": "_R"}
RIG_ROLE = "rig"


@dataclass
class RigBuildReport:
    """What a rig build made: the collection, per instant its empty and {camera: object}, the animated
    rig and its cameras, the board, and sentences for the user."""

    collection: object
    instants: dict = field(default_factory=dict)
    cameras: dict = field(default_factory=dict)
    animated: object = None
    animated_cameras: dict = field(default_factory=dict)
    board: object = None
    stereo: tuple | None = None
    notes: list = field(default_factory=list)
    warnings: list = field(default_factory=list)


def rig_text_name(name: str) -> str:
    return f"{name}.rig.json"


def stereo_order(rig: Rig) -> tuple[RigCamera, RigCamera] | None:
    """(left, right) of a rig of two: the camera further to -x in the reference frame is left."""
    if len(rig.cameras) != 2:
        return None
    first, second = rig.cameras
    return (first, second) if second.centre[0] > first.centre[0] else (second, first)


def _names(rig: Rig, name: str) -> dict[str, str]:
    """{camera: the suffix its objects' names end in}: _L and _R for a pair, else ' <camera>'."""
    pair = stereo_order(rig)
    if pair is None:
        return {c.name: f" {c.name}" for c in rig.cameras}
    return {pair[0].name: STEREO_SUFFIXES["left"], pair[1].name: STEREO_SUFFIXES["right"]}


def _empty(collection, owner: str, role: str, name: str):
    obj = ownership.ensure_object(collection, owner, role, name, None)
    obj.empty_display_type = "PLAIN_AXES"
    obj.rotation_mode = "QUATERNION"
    return obj


def _child_camera(collection, owner: str, role: str, name: str, parent, local: np.ndarray, settings, photo):
    cam = ensure_camera_data(owner, role, name)
    fill_camera_data(cam, settings)
    set_background_photo(cam, photo)
    obj = ownership.ensure_object(collection, owner, role, name, cam)
    obj.rotation_mode = "QUATERNION"
    obj.parent = parent
    obj.matrix_parent_inverse = Matrix.Identity(4)
    obj.matrix_basis = Matrix(local.tolist())
    return obj


def _local(camera: RigCamera) -> np.ndarray:
    """The camera's matrix in its parent's (the reference camera's Blender axes): constant over instants."""
    # Blender's camera world matrix is [R^T | -R^T t] diag(1, -1, -1, 1); so the child's, relative to
    # the reference camera's, is flip (T_cam_ref)^-1 flip.
    flip = np.diag([1.0, -1.0, -1.0, 1.0])
    return flip @ np.linalg.inv(pose_matrix(camera.rvec, camera.tvec)) @ flip


def _backgrounds(rig: Rig, photos: dict[str, dict[str, str]], plate_dir, warnings: list[str]) -> dict:
    """{(camera, view): undistorted photo path} for the views whose photo is on disk."""
    out, missing = {}, 0
    for camera in rig.cameras:
        cal = camera.calibration
        stmap = None
        for view in cal.views:
            path = photos.get(camera.name, {}).get(view.name)
            if not path or not os.path.isfile(path):
                missing += 1
                continue
            try:
                stmap = stmap or undistort_map(cal)
                out[(camera.name, view.name)] = undistorted_photo_path(path, cal, stmap, plate_dir)
            except CalibrationError as error:
                warnings.append(f"{camera.name}: {view.name}: {error}; its camera has no background")
    if missing:
        warnings.append(f"{missing} photo(s) of the rig's views are not on disk; their cameras have no background "
                        "(give the photos' folder: --photos FOLDER, a folder per camera inside it)")
    return out


def _stereo(scene, rig: Rig, objects: dict) -> tuple:
    left, right = stereo_order(rig)
    render = scene.render
    render.use_multiview = True
    render.views_format = "MULTIVIEW"
    for view_name, suffix in STEREO_SUFFIXES.items():
        view = render.views.get(view_name) or render.views.new(view_name)
        view.use = True
        view.camera_suffix = suffix
    baseline = float(np.linalg.norm(right.centre - left.centre))
    for obj in objects.values():
        obj.data.stereo.interocular_distance = baseline
        obj.data.stereo.convergence_mode = "PARALLEL"
    return left.name, right.name, baseline


def _one_aspect_hint(reference: RigCamera, camera: RigCamera) -> str:
    """How to give two cameras one pixel aspect: square pixels, one squeeze (an anamorphic lens's pixel
    aspect is its squeeze, core/lens/anamorphic.py), or a scene per camera for one of each."""
    anamorphic = [family(c.calibration.model) == ANAMORPHIC for c in (reference, camera)]
    if all(anamorphic):
        return "calibrate the rig with --fix squeeze=S for one squeeze in every camera"
    if any(anamorphic):
        return (f"an anamorphic lens and a spherical one have no pixel aspect in common: build {camera.name}'s "
                f"scene alone with --camera {camera.name}")
    return "calibrate the rig with --fix-aspect for square pixels in every camera"


def _pixel_aspect_warnings(rig: Rig, settings: dict) -> list[str]:
    """Blender's pixel aspect is the scene's, the reference camera's: a camera of the same size whose own
    differs is off by what the frame corners show, said when it is over 0.01 px."""
    from dataclasses import replace

    from ...core.tools.blender_camera import intrinsics_from_camera

    reference = settings[rig.reference.name]
    out = []
    for camera in rig.cameras[1:]:
        cal, own = camera.calibration, settings[camera.name]
        if (own.resolution_x, own.resolution_y) != (reference.resolution_x, reference.resolution_y):
            continue  # the resolution's warning says it
        shown = intrinsics_from_camera(replace(own, pixel_aspect_x=reference.pixel_aspect_x,
                                               pixel_aspect_y=reference.pixel_aspect_y))
        w, h = cal.image_size
        corners = np.array([[0, 0, 1], [w - 1, 0, 1], [0, h - 1, 1], [w - 1, h - 1, 1]], float).T
        moved = shown @ np.linalg.inv(np.asarray(cal.K, float)) @ corners
        error = float(np.abs(moved[:2] / moved[2] - corners[:2]).max())
        if error > 0.01:
            out.append(f"Blender holds one pixel aspect per scene ({rig.reference.name}'s, fy/fx "
                       f"{rig.reference.calibration.fy / rig.reference.calibration.fx:.5f}); {camera.name}'s is "
                       f"{cal.fy / cal.fx:.5f}, so its frame corners are up to {error:.2f} px off when looking "
                       f"through it; {_one_aspect_hint(rig.reference, camera)}")
    return out


def build_rig(scene, name: str, rig: Rig, photos: dict[str, dict[str, str]], sensor_mm: float = 36.0,
              fit: str = "AUTO", plate_dir=None, store: bool = True) -> RigBuildReport:
    """Build (or update) the rig `name` in `scene` (module docstring).

    Args:
        photos: {camera name: {view name: photo path}}; missing photos only lose backgrounds.
        store: keep the rig in the .blend (text `<name>.rig.json`).
    Raises:
        InputError: a camera Blender would show wrong (scene/build.py: check_buildable), before anything
            is built.
    """
    for camera in rig.cameras:
        check_buildable(camera.calibration, sensor_mm, fit)
    warnings: list[str] = []
    collection = ownership.ensure_collection(scene, name)
    report = RigBuildReport(collection, warnings=warnings)
    settings = {c.name: camera_settings(c.calibration, sensor_mm, fit) for c in rig.cameras}
    apply_render_settings(scene, settings[rig.reference.name])
    sizes = {c.name: tuple(c.calibration.image_size) for c in rig.cameras}
    other = [n for n, s in sizes.items() if s != sizes[rig.reference.name]]
    if other:
        w, h = sizes[rig.reference.name]
        warnings.append(f"the scene renders at {w} x {h} px, {rig.reference.name}'s size; "
                        f"{', '.join(f'{n} is {sizes[n][0]} x {sizes[n][1]}' for n in other)}: set the scene's "
                        "resolution to a camera's size to look through it or render it")
    warnings += _pixel_aspect_warnings(rig, settings)
    backgrounds = _backgrounds(rig, photos, default_plate_dir() if plate_dir is None else plate_dir, warnings)
    suffix = _names(rig, name)
    local = {c.name: _local(c) for c in rig.cameras}
    keep = {RIG_ROLE, "board"}
    for instant in rig.instants:
        role = f"instant:{instant.name}"
        empty = _empty(collection, name, role, f"{name} {instant.name}")
        empty.matrix_world = Matrix(matrix_world_from_pose(instant.rvec, instant.tvec).tolist())
        keep.add(role)
        report.instants[instant.name] = empty
        report.cameras[instant.name] = {}
        for camera in rig.cameras:
            camera_role = f"camera:{camera.name}@{instant.name}"
            view = instant.views.get(camera.name)
            obj = _child_camera(collection, name, camera_role, f"{name} {instant.name}{suffix[camera.name]}", empty,
                                local[camera.name], settings[camera.name], backgrounds.get((camera.name, view)))
            obj["zhang_calib_view"] = view or ""
            keep.add(camera_role)
            report.cameras[instant.name][camera.name] = obj
    report.animated = _empty(collection, name, RIG_ROLE, f"{name} rig")
    report.animated.animation_data_clear()
    for frame, instant in enumerate(rig.instants, start=1):
        report.animated.matrix_world = Matrix(matrix_world_from_pose(instant.rvec, instant.tvec).tolist())
        report.animated.keyframe_insert("location", frame=frame)
        report.animated.keyframe_insert("rotation_quaternion", frame=frame)
    if report.animated.animation_data and report.animated.animation_data.action:
        for curve in _fcurves(report.animated.animation_data.action):
            for key in curve.keyframe_points:
                key.interpolation = "CONSTANT"
    for camera in rig.cameras:
        role = f"rig:{camera.name}"
        report.animated_cameras[camera.name] = _child_camera(collection, name, role, f"{name}{suffix[camera.name]}",
                                                             report.animated, local[camera.name],
                                                             settings[camera.name], None)
        keep.add(role)
    board = rig.reference.calibration.board
    if len(board.object_points):
        report.board = build_board(collection, name, board)
    ownership.remove_stale_objects(collection, name, keep)
    for camera in rig.cameras:
        if family(camera.calibration.model) == FISHEYE:
            objects = [report.cameras[i][camera.name] for i in report.cameras] + [report.animated_cameras[camera.name]]
            warnings += make_fisheye_cameras(scene, camera.calibration, objects, sensor_mm)[1]
    if len(rig.cameras) == 2:
        report.stereo = _stereo(scene, rig, {**{f"{i}:{c}": o for i, row in report.cameras.items() for c, o in row.items()},
                                             **report.animated_cameras})
        report.notes.append(f"stereo 3D: {report.stereo[0]} is the left eye (_L), {report.stereo[1]} the right (_R), "
                            f"{1000 * report.stereo[2]:.1f} mm apart; the views render through their own cameras "
                            "(Output Properties > Stereoscopy, Multi-View)")
    first = stereo_order(rig)[0].name if len(rig.cameras) == 2 else rig.reference.name
    scene.camera = report.animated_cameras[first]
    scene.frame_start, scene.frame_end = 1, max(1, len(rig.instants))
    if not scene.frame_start <= scene.frame_current <= scene.frame_end:
        scene.frame_set(1)  # outside the instants the rig would stand still at its last
    size = max(0.01, 0.5 * float(np.ptp(board.object_points, axis=0).max())) if len(board.object_points) > 1 else 0.1
    for obj in [*(o for row in report.cameras.values() for o in row.values()), *report.animated_cameras.values()]:
        obj.data.display_size = size
    for empty in [*report.instants.values(), report.animated]:
        empty.empty_display_size = size
    if store:
        import json

        text = bpy.data.texts.get(rig_text_name(name)) or bpy.data.texts.new(rig_text_name(name))
        text.clear()
        text.write(json.dumps({"rig": rig_to_json(rig), "photos": photos}, indent=1, allow_nan=False) + "\n")
    collection["zhang_calib_rms_px"] = float(rig.rms_px)
    return report
