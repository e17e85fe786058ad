"""COLMAP's text model: cameras.txt (the lens), images.txt (the views' poses), points3D.txt (empty).

The export is a folder, the layout COLMAP itself reads and writes as a text model (its doc/format.rst),
so `colmap model_converter`, COLMAP's GUI import and pycolmap.Reconstruction(folder) take it as it is:

    cameras.txt   # CAMERA_ID MODEL WIDTH HEIGHT PARAMS[]: one camera, the calibrated lens
    images.txt    # IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME, then a (here empty) POINTS2D line
    points3D.txt  # no points: the poses seed a reconstruction, the points are COLMAP's to find

Conventions (docs/conventions.md):
- **Pixels.** COLMAP puts the origin at the top-left *corner* of the image, so the centre of the
  top-left pixel is (0.5, 0.5) (doc/cameras.rst, doc/faq.rst): cx_colmap = cx + 0.5, cy_colmap = cy + 0.5;
  focal lengths and distortion coefficients are unchanged.
- **Poses**: world-to-camera, x_cam = R X_world + t with R from the Hamilton quaternion (w, x, y, z),
  camera axes x right, y down, z forward: exactly our T_cam_board with the board as the world.
- **The model** is the simplest that holds the lens exactly (exchange/fidelity.colmap_model_name):
  SIMPLE_RADIAL (f, cx, cy, k) or RADIAL (f, cx, cy, k1, k2) when fx == fy and the lens is radial,
  OPENCV (fx, fy, cx, cy, k1, k2, p1, p2) when k3 = 0, else FULL_OPENCV (fx, fy, cx, cy, k1, k2, p1,
  p2, k3, k4, k5, k6; k4-k6 are rational terms, 0 here), fitted only for brown4's r^8 term.
A comment line `# zhang_calib model NAME` in cameras.txt restores our model name on import.
"""
from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from ..core.lens.distortion import FAMILIES, MODELS
from ..core.errors import InputError
from ..core.files import check_folder_writable, read_text, write_text
from ..core.lens.projection import has_skew
from ..core.quaternion import matrix_from_quaternion, quaternion_from_matrix
from ..core.rotation import matrix_to_rodrigues, rodrigues_to_matrix
from ..core.types import Calibration, ViewResult
from .fidelity import convert
from .opencv_files import calibration_from_intrinsics

#: Our lens_models names -> COLMAP's model names.
COLMAP_NAMES = {
    "colmap-simple-radial": "SIMPLE_RADIAL",
    "colmap-radial": "RADIAL",
    "colmap-opencv": "OPENCV",
    "colmap-full-opencv": "FULL_OPENCV",
    "colmap-opencv-fisheye": "OPENCV_FISHEYE",
}
_FILES = ("cameras.txt", "images.txt", "points3D.txt")


def _number(x: float) -> str:
    return repr(float(x))  # the shortest text that reads back as the same double


def colmap_camera(cal: Calibration, region=None) -> tuple[str, list[float], object]:
    """(COLMAP model name, PARAMS, the exchange.fidelity Conversion) for the calibration's lens.

    Raises:
        InputError: skew, which COLMAP cannot hold.
    """
    if has_skew(cal.K):
        raise InputError("K has skew, which COLMAP's camera models cannot hold; calibrate with skew fixed to 0")
    conversion = convert(cal, "colmap", region)
    name = COLMAP_NAMES[conversion.model.name]
    cx, cy = cal.cx + 0.5, cal.cy + 0.5  # COLMAP: the top-left pixel's centre is (0.5, 0.5)
    focal = [cal.fx] if name in ("SIMPLE_RADIAL", "RADIAL") else [cal.fx, cal.fy]
    return name, focal + [cx, cy] + list(conversion.values), conversion


def cameras_txt(cal: Calibration, region=None) -> str:
    """The text of cameras.txt: one camera, id 1."""
    name, params, conversion = colmap_camera(cal, region)
    w, h = cal.image_size
    return (
        "# Camera list with one line of data per camera:\n"
        "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
        "# Number of cameras: 1\n"
        f"# zhang_calib model {cal.model}; lens conversion {conversion.badge}\n"
        f"1 {name} {int(w)} {int(h)} " + " ".join(_number(p) for p in params) + "\n"
    )


def images_txt(cal: Calibration) -> str:
    """The text of images.txt: every view's T_cam_board, the board being COLMAP's world."""
    lines = [
        "# Image list with two lines of data per image:",
        "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME",
        "#   POINTS2D[] as (X, Y, POINT3D_ID)",
        f"# Number of images: {len(cal.views)}, mean observations per image: 0",
    ]
    for i, view in enumerate(cal.views, start=1):
        if any(c.isspace() for c in view.name):
            raise InputError(f"COLMAP's images.txt cannot hold the view name {view.name!r}: it has a space")
        q = quaternion_from_matrix(rodrigues_to_matrix(np.asarray(view.rvec, float)))
        t = np.asarray(view.tvec, float)
        lines.append(f"{i} " + " ".join(_number(x) for x in (*q, *t)) + f" 1 {view.name}")
        lines.append("")
    return "\n".join(lines) + "\n"


POINTS3D_TXT = (
    "# 3D point list with one line of data per point:\n"
    "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n"
    "# Number of points: 0, mean track length: 0\n"
)


def write_colmap(cal: Calibration, folder: str | os.PathLike, region=None) -> list[Path]:
    """Write the text model into `folder` (made if missing, with any missing parents). Returns the files.

    Raises:
        InputError: `folder` or a parent is a file or not writable, skew, or a view name with a space.
    """
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise InputError(f"COLMAP's export is a folder (cameras.txt, images.txt, points3D.txt); {folder} is a file")
    texts = (cameras_txt(cal, region), images_txt(cal), POINTS3D_TXT)
    if not folder.exists():
        missing = [folder]  # the folders to make, innermost first, up to the first one that exists
        while not missing[-1].parent.exists() and missing[-1].parent != missing[-1]:
            missing.append(missing[-1].parent)
        check_folder_writable(missing[-1], "the COLMAP folder")
        try:
            folder.mkdir(parents=True)
        except OSError as error:
            raise InputError(f"cannot make the COLMAP folder {folder}: {error.strerror}") from None
    paths = [folder / name for name in _FILES]
    for path, text in zip(paths, texts):
        write_text(path, text)
    return paths


# ---- import --------------------------------------------------------------------------------------

_PARAMS = {"SIMPLE_PINHOLE": 3, "PINHOLE": 4, "SIMPLE_RADIAL": 4, "RADIAL": 5, "OPENCV": 8, "FULL_OPENCV": 12,
           "OPENCV_FISHEYE": 8}


def _data_lines(path: Path) -> list[str]:
    text = read_text(path)
    return [line.strip() for line in text.splitlines()]


def read_colmap(path: str | os.PathLike) -> Calibration:
    """Read COLMAP's cameras.txt (the first camera) and, beside it, images.txt's poses of that camera.

    Args:
        path: the model folder, or its cameras.txt.
    Returns:
        A Calibration with our lens (exact for every model we write) and one view per image (pose only).
    Raises:
        InputError: missing or malformed files, a camera model our lens cannot represent.
    """
    path = Path(path)
    cameras = path / "cameras.txt" if path.is_dir() else path
    lines = _data_lines(cameras)
    declared = None
    for line in lines:
        match = re.match(r"#\s*zhang_calib model (\S+?);?(\s|$)", line)
        if match:
            declared = match.group(1)
    data = [line for line in lines if line and not line.startswith("#")]
    if not data:
        raise InputError(f"{cameras} holds no camera")
    fields = data[0].split()
    if len(fields) < 4:
        raise InputError(f"{cameras}: a camera line is CAMERA_ID MODEL WIDTH HEIGHT PARAMS[]")
    camera_id, model = fields[0], fields[1]
    if model not in _PARAMS:
        raise InputError(
            f"{cameras} uses COLMAP's {model} model, which our lens (and Blender's) cannot represent; "
            f"we read {', '.join(_PARAMS)}")
    try:
        w, h = int(fields[2]), int(fields[3])
        p = [float(x) for x in fields[4:]]
    except ValueError:
        raise InputError(f"{cameras}: the camera line of camera {camera_id} has a value that is not a number") from None
    if len(p) != _PARAMS[model]:
        raise InputError(f"{cameras}: COLMAP's {model} model has {_PARAMS[model]} parameters, not {len(p)}")
    single = model in ("SIMPLE_PINHOLE", "SIMPLE_RADIAL", "RADIAL")
    fx, fy = (p[0], p[0]) if single else (p[0], p[1])
    rest = p[3:] if single else p[4:]
    cx, cy = (p[1], p[2]) if single else (p[2], p[3])
    names = {"SIMPLE_PINHOLE": (), "PINHOLE": (), "SIMPLE_RADIAL": ("k1",), "RADIAL": ("k1", "k2"),
             "OPENCV": ("k1", "k2", "p1", "p2"), "FULL_OPENCV": ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6"),
             "OPENCV_FISHEYE": ("k1", "k2", "k3", "k4")}[model]
    coefficients = dict(zip(names, rest))
    if model != "OPENCV_FISHEYE" and any(coefficients.pop(n, 0.0) != 0.0 for n in ("k4", "k5", "k6")):
        raise InputError(f"{cameras}: FULL_OPENCV's rational terms k4-k6 are not zero; our lens (and Blender's) "
                         "has no rational model")
    ours = {"SIMPLE_PINHOLE": "none", "PINHOLE": "none", "SIMPLE_RADIAL": "radial2", "RADIAL": "radial2",
            "OPENCV": "brown", "FULL_OPENCV": "brown", "OPENCV_FISHEYE": "fisheye"}[model]
    if (declared in MODELS and FAMILIES[declared] == FAMILIES[ours]
            and set(k for k, v in coefficients.items() if v != 0.0) <= set(MODELS[declared])):
        ours = declared
    distortion = {n: coefficients.get(n, 0.0) for n in MODELS[ours]}
    K = np.array([[fx, 0.0, cx - 0.5], [0.0, fy, cy - 0.5], [0.0, 0.0, 1.0]])
    cal = calibration_from_intrinsics(K, (w, h), ours, distortion)
    images = cameras.parent / "images.txt"
    if images.is_file():
        cal.views = _read_images(images, camera_id)
    return cal


def _read_images(path: Path, camera_id: str) -> list[ViewResult]:
    views = []
    data = [line for line in _data_lines(path) if not line.startswith("#")]
    # Two lines per image: the pose line, then the (possibly empty) POINTS2D line.
    for pose_line in data[0::2]:
        fields = pose_line.split()
        if not fields:
            continue
        if len(fields) < 10:
            raise InputError(f"{path}: an image line is IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME")
        if fields[8] != camera_id:
            continue
        try:
            q = [float(x) for x in fields[1:5]]
            t = np.array([float(x) for x in fields[5:8]])
        except ValueError:
            raise InputError(f"{path}: image {fields[0]} has a pose value that is not a number") from None
        rvec = matrix_to_rodrigues(matrix_from_quaternion(q))
        views.append(ViewResult(" ".join(fields[9:]), rvec, t, float("nan"), np.zeros(0, int), np.zeros((0, 2)),
                                np.zeros(0, bool)))
    return views
