"""A stereo pair for OpenCV: one FileStorage file with both cameras and the matrices cv2.stereoCalibrate
and cv2.stereoRectify give, and the pair's rectification ST maps.

The file (YAML, XML or JSON by its suffix), with the names of OpenCV's stereo_calib sample:

    image_width, image_height   the pair's image size (stereoRectify takes one size for both)
    M1, D1, M2, D2              each camera's K and distortion: k1 k2 p1 p2 k3 for the pinhole models,
                                k1..k4 for the fisheye (cv2.fisheye's own model)
    R, T                        camera 2 from camera 1: x2 = R x1 + T, metres (stereoCalibrate's R, T)
    E, F                        the essential and fundamental matrices: x2^T F x1 = 0 for undistorted
                                pixels, E = [T]x R, F = M2^-T E M1^-1
    R1, R2, P1, P2, Q           stereoRectify's, with CALIB_ZERO_DISPARITY and OpenCV's default scaling;
                                for a fisheye pair R1, R2 are cv2.fisheye.stereoRectify's and P1, P2 keep
                                the cameras' mean focal length, centred (`_fisheye_cameras` says why)
    rms, epipolar_rms           the rig's reprojection RMS and this pair's epipolar RMS, pixels
    distortion_model            "plumb_bob" (pinhole) or "fisheye"
    zhang_calib_pair            the two cameras' names, "left,right"

Read it with cv2.FileStorage(path, cv2.FILE_STORAGE_READ).getNode("R").mat() and so on; feed R1, P1
to cv2.initUndistortRectifyMap, or use the ST maps, which hold the same lookup for every lens model.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..core.errors import InputError
from ..core.files import atomic_path, check_folder_writable
from ..core.lens.distortion import FISHEYE, POLYNOMIAL, family, fisheye_k, full_vector
from ..core.rig.record import Rig, RigCamera, pose_matrix
from ..core.rotation import skew_matrix
from ..core.tools.rectify import rectify_stmap
from .exr import write_exr
from .opencv_files import opencv_vector

@dataclass
class StereoPair:
    """Two cameras of a rig and what OpenCV says of them (module docstring's names)."""

    first: RigCamera
    second: RigCamera
    fisheye: bool
    image_size: tuple[int, int]
    M1: np.ndarray
    D1: np.ndarray
    M2: np.ndarray
    D2: np.ndarray
    R: np.ndarray
    T: np.ndarray
    E: np.ndarray
    F: np.ndarray
    R1: np.ndarray
    R2: np.ndarray
    P1: np.ndarray
    P2: np.ndarray
    Q: np.ndarray


def choose_pair(rig: Rig, names: list[str] | None = None) -> tuple[RigCamera, RigCamera]:
    """The pair to export: the rig's two cameras, or the two `names` give.

    Raises:
        InputError: a rig of more than two cameras without names, names that are not two of its cameras.
    """
    if names is None:
        if len(rig.cameras) != 2:
            raise InputError(f"the rig has {len(rig.cameras)} cameras ({', '.join(rig.names)}); a stereo file holds "
                             "two: choose them with --cameras A,B")
        return rig.cameras[0], rig.cameras[1]
    if len(names) != 2 or names[0] == names[1]:
        raise InputError(f"--cameras takes two different cameras of the rig, not {','.join(names)}")
    return rig.camera(names[0]), rig.camera(names[1])


def _distortion(camera: RigCamera) -> np.ndarray:
    cal = camera.calibration
    if family(cal.model) == FISHEYE:
        return fisheye_k(full_vector(cal.model, cal.distortion)).reshape(4, 1)
    if family(cal.model) != POLYNOMIAL:
        raise InputError(f"camera {camera.name}'s {cal.model!r} lens has no OpenCV model: OpenCV's stereo functions "
                         "take the pinhole model (k1 k2 p1 p2 k3) or cv2.fisheye's; calibrate it with one of those")
    try:
        return opencv_vector(cal)
    except InputError as error:
        raise InputError(f"camera {camera.name}: {error}") from None


def stereo_pair(rig: Rig, names: list[str] | None = None) -> StereoPair:
    """The pair's OpenCV matrices (module docstring), rectification by cv2.stereoRectify.

    Raises:
        InputError: cameras of different sizes or lens families, a lens OpenCV cannot hold, skew, or two
            cameras at one place (no baseline to rectify along).
    """
    first, second = choose_pair(rig, names)
    a, b = first.calibration, second.calibration
    if tuple(a.image_size) != tuple(b.image_size):
        raise InputError(f"{first.name} is {a.image_size[0]} x {a.image_size[1]} px and {second.name} "
                         f"{b.image_size[0]} x {b.image_size[1]}: OpenCV's stereo rectification takes one image size "
                         "for both; export each camera on its own (--camera NAME)")
    fish = [family(c.model) == FISHEYE for c in (a, b)]
    if fish[0] != fish[1]:
        raise InputError(f"{first.name} and {second.name} have lenses of different kinds ({a.model}, {b.model}); "
                         "OpenCV rectifies a pinhole pair or a fisheye pair, not one of each")
    for camera in (first, second):
        if abs(camera.calibration.K[0, 1]) > 0:
            raise InputError(f"camera {camera.name} has skew, which OpenCV's stereo rectification does not model; "
                             "calibrate with the skew fixed at 0")
    D1, D2 = _distortion(first), _distortion(second)
    T_21 = pose_matrix(second.rvec, second.tvec) @ np.linalg.inv(pose_matrix(first.rvec, first.tvec))
    R, T = np.ascontiguousarray(T_21[:3, :3]), np.ascontiguousarray(T_21[:3, 3]).reshape(3, 1)
    if np.linalg.norm(T) == 0:
        raise InputError(f"{first.name} and {second.name} are at one place: there is no baseline to rectify along")
    M1, M2 = np.asarray(a.K, float), np.asarray(b.K, float)
    E = skew_matrix(T.ravel()) @ R
    F = np.linalg.inv(M2).T @ E @ np.linalg.inv(M1)
    size = (int(a.image_size[0]), int(a.image_size[1]))
    if fish[0]:
        R1, R2, _, _, _ = cv2.fisheye.stereoRectify(M1, D1, M2, D2, size, R, T, cv2.CALIB_ZERO_DISPARITY)
        P1, P2, Q = _fisheye_cameras(M1, M2, R2, T, size)
    else:
        R1, R2, P1, P2, Q, _, _ = cv2.stereoRectify(M1, D1, M2, D2, size, R, T, flags=cv2.CALIB_ZERO_DISPARITY)
    return StereoPair(first, second, fish[0], size, M1, D1, M2, D2, R, T, E, F / F[2, 2] if F[2, 2] else F,
                      R1, R2, P1, P2, Q)


def _fisheye_cameras(M1, M2, R2, T, size):
    """P1, P2 and Q of a rectified fisheye pair: both at the cameras' mean focal length (the plates' scale at
    their centres), centred on the frame. cv2.fisheye.stereoRectify's own choice collapses for lenses near
    180 degrees (a focal length of 0.0008 px for a 170-degree pair, measured with OpenCV 4.11)."""
    f = float(np.mean([M1[0, 0], M1[1, 1], M2[0, 0], M2[1, 1]]))
    cx, cy = (size[0] - 1) / 2.0, (size[1] - 1) / 2.0
    P1 = np.array([[f, 0.0, cx, 0.0], [0.0, f, cy, 0.0], [0.0, 0.0, 1.0, 0.0]])
    P2 = P1.copy()
    baseline = (R2 @ T).ravel()  # the second camera's offset in its rectified frame: along x, or y for a vertical pair
    axis = 0 if abs(baseline[0]) >= abs(baseline[1]) else 1
    P2[axis, 3] = f * baseline[axis]
    Q = np.array([[1.0, 0.0, 0.0, -cx], [0.0, 1.0, 0.0, -cy], [0.0, 0.0, 0.0, f], [0.0, 0.0, -1.0 / baseline[axis], 0.0]])
    return P1, P2, Q


def _format_for(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix not in (".yaml", ".yml", ".xml", ".json"):
        raise InputError(f"{path}: an OpenCV stereo file ends in .yaml, .yml, .xml or .json")
    return suffix


def write_opencv_stereo(rig: Rig, path: str | os.PathLike, names: list[str] | None = None) -> list[Path]:
    """Write the pair's FileStorage file (module docstring); returns [path].

    Raises:
        InputError: what `stereo_pair` refuses, or a suffix FileStorage does not know.
    """
    path = Path(path)
    suffix = _format_for(path)
    pair = stereo_pair(rig, names)
    epipolar = next((row["rms_px"] for row in rig.epipolar
                     if set(row["cameras"]) == {pair.first.name, pair.second.name}), None)
    with atomic_path(path) as tmp:
        fs = cv2.FileStorage(str(tmp), cv2.FILE_STORAGE_WRITE)
        if not fs.isOpened():
            raise InputError(f"cannot write {path}: OpenCV could not open the file")
        try:
            if suffix != ".json":
                fs.writeComment(f"Written by zhang_calib: the stereo pair {pair.first.name} (1) and "
                                f"{pair.second.name} (2) of a rig; x2 = R x1 + T, metres.")
            fs.write("zhang_calib_pair", f"{pair.first.name},{pair.second.name}")
            fs.write("image_width", pair.image_size[0])
            fs.write("image_height", pair.image_size[1])
            fs.write("distortion_model", "fisheye" if pair.fisheye else "plumb_bob")
            for key in ("M1", "D1", "M2", "D2", "R", "T", "E", "F", "R1", "R2", "P1", "P2", "Q"):
                fs.write(key, np.asarray(getattr(pair, key), dtype=np.float64))
            if math.isfinite(rig.rms_px):
                fs.write("rms", float(rig.rms_px))
            if epipolar is not None:
                fs.write("epipolar_rms", float(epipolar))
        finally:
            fs.release()
    return [path]


def rectify_map_paths(folder: str | os.PathLike, pair: StereoPair) -> tuple[Path, Path]:
    folder = Path(folder)
    return folder / f"{pair.first.name}.rectify.exr", folder / f"{pair.second.name}.rectify.exr"


def write_rectify_maps(rig: Rig, folder: str | os.PathLike, names: list[str] | None = None) -> list[Path]:
    """Write each camera's rectification ST map (core/tools/rectify.py) into `folder` (made if missing), as
    `<camera>.rectify.exr`, with the stereo file beside them (`stereo.yaml`); returns the files.

    Raises:
        InputError: what `stereo_pair` refuses; `folder` is a file or its parent is missing.
    """
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise InputError(f"the rectification maps go in a folder; {folder} is a file")
    pair = stereo_pair(rig, names)
    if not folder.exists():
        check_folder_writable(folder, "the maps' folder")
        folder.mkdir()
    written = []
    for camera, R_rect, P_rect, path in zip((pair.first, pair.second), (pair.R1, pair.R2), (pair.P1, pair.P2),
                                            rectify_map_paths(folder, pair)):
        write_exr(path, rectify_stmap(camera.calibration, R_rect, P_rect, pair.image_size).rgba())
        written.append(path)
    return written + write_opencv_stereo(rig, folder / "stereo.yaml", names)
