"""A rig for Nuke: one Axis that moves as the rig did, keyed one instant a frame, and one Camera per rig
camera under it, each at its fixed place in the rig with its own lens.

    Root        the reference camera's format, frames 1..N (one instant a frame)
    Axis2       zhang_calib_rig: the reference camera's pose at each instant (translate and rotate keyed,
                rot_order ZXY, Nuke's Y-up world with the board on its ground plane: core/tools/nuke.py)
    Camera2     one per camera, named as in the rig, its input the Axis (in a .nk file a node takes the
                top of the stack as its input; `set` and `push` put the Axis back on top for each camera);
                translate and rotate are its fixed place in the Axis's frame, focal, haperture, vaperture
                and win_translate its own lens (core/tools/nuke.py: nuke_camera_from_intrinsics).

The cameras' lens distortion is each camera's own export (`export rig.json --camera NAME -o NAME.nk`:
ST maps and a LensDistortion node); this script holds where the cameras are and what they see.
"""
from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from ..core.errors import InputError
from ..core.files import write_text
from ..core.rig.record import Rig, pose_matrix, pose_vectors
from ..core.tools.nuke import euler_zxy_degrees, matrix_from_euler_zxy, nuke_camera_from_intrinsics, nuke_pose

AXIS_NAME = "zhang_calib_rig"
#: Nuke node names: a letter or underscore, then letters, digits and underscores.
_NODE_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def _n(x: float) -> str:
    return repr(float(x))


def _keyed(values: np.ndarray) -> str:
    """Three keyed curves, frame 1 onwards: {{curve x1 a x2 b ...} {...} {...}}."""
    return "{" + " ".join("{curve " + " ".join(f"x{i} {_n(v)}" for i, v in enumerate(values[:, k], start=1)) + "}"
                          for k in range(3)) + "}"


def nuke_matrix(translate, rotate_deg) -> np.ndarray:
    """(4, 4) the world (or parent) transform of a Nuke node: translate, then rotate in ZXY (M = T R)."""
    M = np.eye(4)
    M[:3, :3] = matrix_from_euler_zxy(*rotate_deg)
    M[:3, 3] = translate
    return M


def _world(rvec, tvec) -> np.ndarray:
    translate, rotate = nuke_pose(rvec, tvec)
    return nuke_matrix(translate, rotate)


def local_transforms(rig: Rig) -> list[tuple[np.ndarray, tuple[float, float, float]]]:
    """Each camera's (translate (3,), rotate (3,) degrees) in the Axis's frame: the Axis is the reference
    camera, so this is the camera's fixed place in the rig, in Nuke's camera axes (y up, looking down -z)."""
    if not rig.instants:
        raise InputError("the rig has no instants: nothing says where it was")
    first = rig.instants[0]
    axis = _world(first.rvec, first.tvec)
    out = []
    for camera in rig.cameras:
        T = pose_matrix(camera.rvec, camera.tvec) @ pose_matrix(first.rvec, first.tvec)
        if camera is rig.reference:  # exactly the Axis, not the Axis to rounding
            out.append((np.zeros(3), (0.0, 0.0, 0.0)))
            continue
        local = np.linalg.inv(axis) @ _world(*pose_vectors(T))
        out.append((local[:3, 3], euler_zxy_degrees(local[:3, :3])))
    return out


def nuke_rig_script(rig: Rig, haperture_mm: float = 36.0) -> str:
    """The .nk text (module docstring)."""
    for camera in rig.cameras:
        if not _NODE_NAME.match(camera.name) or camera.name == AXIS_NAME:
            raise InputError(f"the camera name {camera.name!r} is no Nuke node name (letters, digits and _, not "
                             "starting with a digit); calibrate the rig with --names")
    reference = rig.reference.calibration
    ref_cam = nuke_camera_from_intrinsics(reference.K, reference.image_size, haperture_mm)
    w, h = ref_cam.format_size
    poses = [nuke_pose(i.rvec, i.tvec) for i in rig.instants]
    lines = [
        "#! nuke script written by zhang_calib",
        "version 12.0 v1",
        "Root {",
        " inputs 0",
        f' format "{w} {h} 0 0 {w} {h} {_n(ref_cam.pixel_aspect)} zhang_calib_rig"',
        " first_frame 1",
        f" last_frame {max(1, len(rig.instants))}",
        "}",
        "Axis2 {",
        " inputs 0",
        " rot_order ZXY",
        f" translate {_keyed(np.array([p[0] for p in poses]))}",
        f" rotate {_keyed(np.array([p[1] for p in poses]))}",
        f" name {AXIS_NAME}",
        ' label "the rig: the reference camera\'s pose, frame N = instant N"',
        " addUserKnob {20 zhang_calib}",
        " addUserKnob {1 zhang_calib_instants l instants}",
        ' zhang_calib_instants "' + " ".join(i.name.replace('"', "") for i in rig.instants) + '"',
        "}",
        "set N_zhang_calib_rig [stack 0]",
    ]
    for k, (camera, (translate, rotate)) in enumerate(zip(rig.cameras, local_transforms(rig))):
        cal = camera.calibration
        if abs(cal.K[0, 1]) > 0:
            raise InputError(f"camera {camera.name} has skew, which Nuke's camera cannot hold")
        cam = nuke_camera_from_intrinsics(cal.K, cal.image_size, haperture_mm)
        if k:
            lines.append("push $N_zhang_calib_rig")
        lines += [
            "Camera2 {",
            " rot_order ZXY",
            f" translate {{{' '.join(_n(x) for x in translate)}}}",
            f" rotate {{{' '.join(_n(x) for x in rotate)}}}",
            f" focal {_n(cam.focal)}",
            f" haperture {_n(cam.haperture)}",
            f" vaperture {_n(cam.vaperture)}",
            f" win_translate {{{_n(cam.win_translate[0])} {_n(cam.win_translate[1])}}}",
            f" name {camera.name}",
            f' label "{cal.image_size[0]} x {cal.image_size[1]} px, {cal.model} lens (its own export holds the distortion)"',
            "}",
        ]
    return "\n".join(lines) + "\n"


def write_nuke_rig(rig: Rig, path: str | os.PathLike, haperture_mm: float = 36.0) -> list[Path]:
    path = Path(path)
    if path.suffix.lower() != ".nk":
        raise InputError(f"{path}: a Nuke script ends in .nk")
    write_text(path, nuke_rig_script(rig, haperture_mm))
    return [path]
