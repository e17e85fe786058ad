"""OpenCV FileStorage calibration files (YAML and JSON), written and read with cv2.FileStorage.

The layout is the one OpenCV's own calibration sample writes and reads:

    image_width, image_height       int, pixels
    camera_matrix                   3x3 double, [[fx, skew, cx], [0, fy, cy], [0, 0, 1]]
    distortion_coefficients         5x1 double, k1 k2 p1 p2 k3 (OpenCV's order, our `brown` order)
    avg_reprojection_error          double, pixels (when known)
    zhang_calib_model               our model name, so re-importing restores e.g. `radial2` exactly

OpenCV's 8-, 12- and 14-coefficient vectors add the rational (k4-k6), thin-prism (s1-s4) and tilt
(tauX, tauY) terms; we accept them only when those extra terms are zero, and refuse fisheye (and other
non-pinhole) files, because our model (and Blender's) cannot represent them.
Our `brown4` k4 is an r^8 term that OpenCV has no slot for: exporting it non-zero is refused.
"""
from __future__ import annotations

import math
import os
from pathlib import Path

import cv2
import numpy as np

from ..core.lens.distortion import ANAMORPHIC, FAMILIES, FULL_ORDER, MODELS, POLYNOMIAL, as_dict, full_vector
from ..core.errors import InputError
from ..core.files import atomic_path
from ..core.types import Board, Calibration
from ..core.validation import check_calibration

#: The OpenCV coefficient names, in its vector order, for the lengths it uses.
OPENCV_NAMES = ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6", "s1", "s2", "s3", "s4", "tauX", "tauY")
_LENGTHS = (4, 5, 8, 12, 14)
#: Extra OpenCV terms by family, for the refusal message.
_FAMILY = {"k4": "rational", "k5": "rational", "k6": "rational", "s1": "thin-prism", "s2": "thin-prism",
           "s3": "thin-prism", "s4": "thin-prism", "tauX": "tilted-sensor", "tauY": "tilted-sensor"}
#: Model names (ROS camera_info, our files, others) that are not the pinhole + Brown model.
_FOREIGN_MODELS = ("fisheye", "equidistant", "kannala", "rational", "omni", "mei", "division", "atan",
                   "fov", "cata", "double_sphere", "ucm", "thin_prism")
_CAMERA_KEYS = ("camera_matrix", "cameraMatrix", "K")
_DIST_KEYS = ("distortion_coefficients", "distortion_coeffs", "dist_coeffs", "distCoeffs", "D")
_MODEL_KEYS = ("zhang_calib_model", "distortion_model", "model", "camera_model")


def calibration_from_intrinsics(
    K: np.ndarray, image_size: tuple[int, int], model: str, distortion: dict[str, float], rms_px: float = float("nan")
) -> Calibration:
    """A Calibration holding intrinsics only (no board, no views), e.g. one imported from another tool.

    Args:
        K: (3, 3) camera matrix, pixels.
        image_size: (W, H) pixels.
        model: one of distortion.MODELS.
        distortion: {name: value} of that model's coefficients (missing ones are 0).
        rms_px: the reprojection RMS if the file knew it, pixels.
    """
    full = full_vector(model, distortion)
    K = np.asarray(K, dtype=float)
    cal = Calibration(
        image_size=(int(image_size[0]), int(image_size[1])),
        model=model,
        K=K,
        distortion=as_dict(model, full),
        board=Board(np.zeros((0, 2))),
        rms_px=float(rms_px),
        std={},
        views=[],
        closed_form={"K": K.copy(), "distortion": {}},
        warnings=[],
        options={"imported": True},
    )
    check_calibration(cal)
    return cal


def opencv_vector(cal: Calibration) -> np.ndarray:
    """(5, 1) k1 k2 p1 p2 k3 in OpenCV's order, or an InputError for a lens OpenCV's pinhole model cannot hold."""
    if FAMILIES[cal.model] == ANAMORPHIC:
        raise InputError(
            f"OpenCV's calibration file cannot hold an anamorphic lens ({cal.model!r}): its distortion has one "
            "centre-symmetric radial term for both axes; export it exactly as 3de-anamorphic4, as ST maps "
            "(stmap), or to Nuke (nuke)")
    if FAMILIES[cal.model] != POLYNOMIAL:
        raise InputError(
            f"OpenCV's calibration file holds the pinhole model, not this {cal.model!r} lens; export a fisheye "
            "as COLMAP's OPENCV_FISHEYE (export --format colmap), which cv2.fisheye reads the same")
    full = full_vector(cal.model, cal.distortion)
    k4 = full[FULL_ORDER.index("k4")]
    if k4 != 0.0:
        raise InputError(
            f"this calibration has an r^8 term (k4 = {k4:g}, model {cal.model!r}), which OpenCV's "
            "pinhole model cannot hold (its k4 is a rational term); recalibrate with --model brown to "
            "export to OpenCV"
        )
    return np.array([full[FULL_ORDER.index(n)] for n in ("k1", "k2", "p1", "p2", "k3")]).reshape(5, 1)


def _format_for(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix in (".yaml", ".yml"):
        return "yaml"
    if suffix == ".json":
        return "json"
    if suffix == ".xml":
        return "xml"
    raise InputError(f"{path}: an OpenCV calibration file ends in .yaml, .yml, .json or .xml")


def write_opencv(cal: Calibration, path: str | os.PathLike) -> None:
    """Write `cal` as an OpenCV FileStorage file; the suffix (.yaml/.yml, .json, .xml) picks the format.

    Written to a temporary name and moved into place, so a failure leaves any old file intact.
    Raises:
        InputError: the model has a term OpenCV cannot hold, or the suffix is not one OpenCV knows.
    """
    path = Path(path)
    fmt = _format_for(path)
    vector = opencv_vector(cal)
    with atomic_path(path) as tmp:
        fs = cv2.FileStorage(str(tmp), cv2.FILE_STORAGE_WRITE)
        if not fs.isOpened():
            raise InputError(f"cannot write {path}: OpenCV could not open the file")
        try:
            if fmt != "json":  # FileStorage would write a // comment, which strict JSON readers refuse
                fs.writeComment("Written by zhang_calib (Zhang 2000 planar calibration); OpenCV pinhole model.")
            fs.write("image_width", int(cal.image_size[0]))
            fs.write("image_height", int(cal.image_size[1]))
            fs.write("camera_matrix", np.asarray(cal.K, dtype=np.float64))
            fs.write("distortion_coefficients", vector.astype(np.float64))
            if math.isfinite(cal.rms_px):
                fs.write("avg_reprojection_error", float(cal.rms_px))
            fs.write("zhang_calib_model", cal.model)
        finally:
            fs.release()


def _node(fs, keys):
    for key in keys:
        node = fs.getNode(key)
        if not node.empty() and not node.isNone():
            return key, node
    return None, None


def _read_number(fs, key, path):
    node = fs.getNode(key)
    if node.empty() or node.isNone():
        return None
    if not node.isReal() and not node.isInt():
        raise InputError(f"{path}: {key} must be a number")
    return node.real()


def _as_matrix(node, key, path) -> np.ndarray:
    if node.isMap():
        mat = node.mat()
    elif node.isSeq():
        mat = np.array([node.at(i).real() for i in range(node.size())], dtype=float)
    else:
        mat = None
    if mat is None:
        raise InputError(f"{path}: {key} is not a matrix")
    return np.asarray(mat, dtype=float)


def read_opencv(path: str | os.PathLike) -> Calibration:
    """Read an OpenCV FileStorage calibration (YAML, JSON or XML) with cv2.FileStorage.

    Returns:
        A Calibration with intrinsics only (`calibration_from_intrinsics`).
    Raises:
        InputError: unreadable file, missing keys, a camera matrix that is not a pinhole K, or a
            distortion model we cannot represent (fisheye, rational, thin-prism, tilted).
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"cannot read {path}: no such file")
    try:
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    except (cv2.error, SystemError) as error:
        # A parse error surfaces as cv2.error, or as SystemError wrapping it from the constructor.
        cause = error.__cause__ or error.__context__ or error
        detail = str(cause).strip().splitlines()[-1] if str(cause).strip() else type(cause).__name__
        raise InputError(f"{path} is not an OpenCV FileStorage file ({detail})") from None
    if not fs.isOpened():
        raise InputError(f"{path} is not an OpenCV FileStorage file")
    try:
        _, model_node = _node(fs, _MODEL_KEYS)
        declared = model_node.string() if model_node is not None and model_node.isString() else ""
        lowered = declared.lower()
        if any(word in lowered for word in _FOREIGN_MODELS) or not fs.getNode("xi").empty():
            raise InputError(
                f"{path} uses the {declared or 'omnidirectional'!r} camera model; we can only use the "
                "pinhole model with OpenCV's k1 k2 p1 p2 k3 distortion (Blender's movie clip has no "
                "fisheye or rational model either)"
            )
        key, node = _node(fs, _CAMERA_KEYS)
        if node is None:
            raise InputError(f"{path} has no camera_matrix")
        K = _as_matrix(node, key, path)
        if K.size != 9:
            raise InputError(f"{path}: {key} must be 3x3, not {K.size} numbers")
        K = K.reshape(3, 3)
        dkey, dnode = _node(fs, _DIST_KEYS)
        coeffs = np.zeros(0) if dnode is None else _as_matrix(dnode, dkey, path).reshape(-1)
        width = _read_number(fs, "image_width", path)
        height = _read_number(fs, "image_height", path)
        rms = _read_number(fs, "avg_reprojection_error", path)
    finally:
        fs.release()

    if width is None or height is None:
        raise InputError(f"{path} needs image_width and image_height (the calibrated image size, pixels)")
    if width != int(width) or height != int(height) or width < 1 or height < 1:
        raise InputError(f"{path}: image_width and image_height must be positive whole pixels")
    if not np.all(np.isfinite(K)) or K[1, 0] != 0 or K[2, 0] != 0 or K[2, 1] != 0 or K[2, 2] != 1:
        raise InputError(f"{path}: camera_matrix must be [[fx, skew, cx], [0, fy, cy], [0, 0, 1]]")
    if K[0, 0] <= 0 or K[1, 1] <= 0:
        raise InputError(f"{path}: camera_matrix has a non-positive focal length (fx, fy must be > 0)")
    if len(coeffs) and len(coeffs) not in _LENGTHS:
        raise InputError(
            f"{path}: {len(coeffs)} distortion coefficients; OpenCV's pinhole model has 4, 5, 8, 12 or 14"
        )
    if not np.all(np.isfinite(coeffs)):
        raise InputError(f"{path}: the distortion coefficients must be finite numbers")
    named = dict(zip(OPENCV_NAMES, (float(c) for c in coeffs)))
    extra = [n for n in OPENCV_NAMES[5:] if named.get(n, 0.0) != 0.0]
    if extra:
        families = sorted({_FAMILY[n] for n in extra})
        raise InputError(
            f"{path} uses OpenCV's {' and '.join(families)} distortion terms ({', '.join(extra)}), which "
            "we cannot represent (nor can Blender); recalibrate without CALIB_RATIONAL_MODEL / "
            "CALIB_THIN_PRISM_MODEL / CALIB_TILTED_MODEL"
        )
    model = declared if declared in MODELS else "brown"
    wanted = set(MODELS[model])
    dropped = [n for n in ("k1", "k2", "p1", "p2", "k3") if n not in wanted and named.get(n, 0.0) != 0.0]
    if dropped:
        raise InputError(f"{path}: model {model!r} has no {', '.join(dropped)}, but the file sets them")
    distortion = {n: named.get(n, 0.0) for n in MODELS[model]}
    return calibration_from_intrinsics(K, (int(width), int(height)), model, distortion,
                                       float("nan") if rms is None else rms)
