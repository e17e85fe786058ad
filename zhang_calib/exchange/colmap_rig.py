"""A rig for COLMAP: its text model with rigs and frames (COLMAP 3.12 and later; pycolmap 4.2 reads
and writes the same files), and the rig configuration its `rig_configurator` takes.

The folder holds:

    cameras.txt       one camera per rig camera, CAMERA_ID 1..C in the rig's order, each the simplest
                      COLMAP model that holds its lens (exchange/colmap.py: colmap_camera)
    rigs.txt          one rig: RIG_ID 1, the reference camera (CAMERA 1) and every other camera with its
                      sensor_from_rig = T_cam_ref as QW QX QY QZ TX TY TZ (Hamilton, metres)
    frames.txt        one frame per instant: its rig_from_world = T_ref_board (the board is COLMAP's
                      world) and the images taken then
    images.txt        one image per view: cam_from_world = T_cam_board, named <camera>/<view name>
    points3D.txt      empty: the points are COLMAP's to find
    rig_config.json   [{"cameras": [{"image_prefix": "<camera>/", "ref_sensor": true, ...}, {..., "cam_from_rig_rotation":
                      [w, x, y, z], "cam_from_rig_translation": [x, y, z]}]}], each with its
                      camera_model_name and camera_params, for `colmap rig_configurator` on a new
                      database whose images sit in a folder per camera

Pixels follow COLMAP's convention (the top-left pixel's centre is (0.5, 0.5)), as exchange/colmap.py's.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from ..core.errors import InputError
from ..core.files import check_folder_writable, write_text
from ..core.quaternion import quaternion_from_matrix
from ..core.rig.record import Rig, pose_matrix
from .colmap import POINTS3D_TXT, colmap_camera

FILES = ("cameras.txt", "rigs.txt", "frames.txt", "images.txt", "points3D.txt", "rig_config.json")


def _n(x: float) -> str:
    return repr(float(x))


def _pose_text(T: np.ndarray) -> str:
    return " ".join(_n(x) for x in (*quaternion_from_matrix(T[:3, :3]), *T[:3, 3]))


def _check_names(rig: Rig) -> None:
    for camera in rig.cameras:
        if any(c.isspace() for c in camera.name) or "/" in camera.name:
            raise InputError(f"COLMAP's image names are <camera>/<view>: the camera name {camera.name!r} has a space "
                             "or a slash; calibrate the rig with --names")
        for view in camera.calibration.views:
            if any(c.isspace() for c in view.name):
                raise InputError(f"COLMAP's images.txt cannot hold the view name {view.name!r}: it has a space")


def rig_texts(rig: Rig, region=None) -> dict[str, str]:
    """{file name: text} of the folder (module docstring)."""
    _check_names(rig)
    cameras = [colmap_camera(c.calibration, region) for c in rig.cameras]
    camera_lines = ["# Camera list with one line of data per camera:", "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]",
                    f"# Number of cameras: {len(rig.cameras)}"]
    for k, (camera, (model, params, conversion)) in enumerate(zip(rig.cameras, cameras), start=1):
        w, h = camera.calibration.image_size
        camera_lines.append(f"# zhang_calib camera {camera.name}: model {camera.calibration.model}; lens conversion "
                            f"{conversion.badge}")
        camera_lines.append(f"{k} {model} {int(w)} {int(h)} " + " ".join(_n(p) for p in params))
    sensors = " ".join(f"CAMERA {k} 1 {_pose_text(pose_matrix(c.rvec, c.tvec))}"
                       for k, c in enumerate(rig.cameras[1:], start=2))
    rig_lines = ["# Rig calib list with one line of data per calib:",
                 "#   RIG_ID, NUM_SENSORS, REF_SENSOR_TYPE, REF_SENSOR_ID, SENSORS[] as (SENSOR_TYPE, SENSOR_ID, "
                 "HAS_POSE, [QW, QX, QY, QZ, TX, TY, TZ])",
                 "# Number of rigs: 1",
                 f"1 {len(rig.cameras)} CAMERA 1 {sensors}"]
    image_ids: dict[tuple[str, str], int] = {}
    image_lines = ["# Image list with two lines of data per image:", "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME",
                   "#   POINTS2D[] as (X, Y, POINT3D_ID)"]
    body = []
    frame_lines = ["# Frame list with one line of data per frame:",
                   "#   FRAME_ID, RIG_ID, RIG_FROM_WORLD[QW, QX, QY, QZ, TX, TY, TZ], NUM_DATA_IDS, DATA_IDS[] as "
                   "(SENSOR_TYPE, SENSOR_ID, DATA_ID)",
                   f"# Number of frames: {len(rig.instants)}"]
    for f, instant in enumerate(rig.instants, start=1):
        T_ref_board = pose_matrix(instant.rvec, instant.tvec)
        data = []
        for k, camera in enumerate(rig.cameras, start=1):
            view = instant.views.get(camera.name)
            if view is None:
                continue
            image_id = len(image_ids) + 1
            image_ids[(camera.name, view)] = image_id
            T = pose_matrix(camera.rvec, camera.tvec) @ T_ref_board
            body += [f"{image_id} {_pose_text(T)} {k} {camera.name}/{view}", ""]
            data.append(f"CAMERA {k} {image_id}")
        frame_lines.append(f"{f} 1 {_pose_text(T_ref_board)} {len(data)} " + " ".join(data))
    image_lines.append(f"# Number of images: {len(image_ids)}, mean observations per image: 0")
    config = [{"cameras": [
        {"image_prefix": f"{c.name}/", **({"ref_sensor": True} if k == 0 else {
            "cam_from_rig_rotation": [float(x) for x in quaternion_from_matrix(pose_matrix(c.rvec, c.tvec)[:3, :3])],
            "cam_from_rig_translation": [float(x) for x in c.tvec]}),
         "camera_model_name": model, "camera_params": [float(p) for p in params]}
        for k, (c, (model, params, _)) in enumerate(zip(rig.cameras, cameras))]}]
    return {
        "cameras.txt": "\n".join(camera_lines) + "\n",
        "rigs.txt": "\n".join(rig_lines) + "\n",
        "frames.txt": "\n".join(frame_lines) + "\n",
        "images.txt": "\n".join(image_lines + body) + "\n",
        "points3D.txt": POINTS3D_TXT,
        "rig_config.json": json.dumps(config, indent=1) + "\n",
    }


def write_colmap_rig(rig: Rig, folder: str | os.PathLike, region=None) -> list[Path]:
    """Write the folder (made if missing; its parent must exist); returns the files written.

    Raises:
        InputError: `folder` is a file; a camera or view name COLMAP cannot hold; a lens it cannot (skew).
    """
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise InputError(f"COLMAP's export is a folder; {folder} is a file")
    texts = rig_texts(rig, region)
    if not folder.exists():
        check_folder_writable(folder, "the COLMAP folder")
        folder.mkdir()
    paths = []
    for name in FILES:
        write_text(folder / name, texts[name])
        paths.append(folder / name)
    return paths
