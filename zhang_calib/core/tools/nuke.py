"""Nuke's camera: K to the Camera node's knobs and back, and a view's pose to Nuke's translate/rotate.

Nuke's conventions (Foundry's Camera node and .chan documentation, docs/conventions.md):
- **Pixels** count from the bottom-left corner of the format, y up, and the centre of the bottom-left
  pixel is (0.5, 0.5). Our pixel (u, v) (integer centres, y down) is Nuke's (u + 0.5, H - v - 0.5).
- **Projection.** A camera-space point (X, Y, Z), the camera looking down -Z with y up, lands at the
  screen-window coordinate  2 focal / haperture * (X / -Z) + win_translate.u  horizontally, the window
  spanning -1 .. 1 across the format's width; vertically the same scale holds in *width* units, so the
  window spans -H / (W pa) .. H / (W pa), pa the format's pixel aspect (pixel width over height):
  one window unit is W/2 pixel widths, which is W pa / 2 pixel heights. So:
      fx = focal / haperture * W,   fy = fx * pa,
      Nuke's principal point = (W/2 (1 + win_translate.u), H/2 + win_translate.v W pa / 2).
  vaperture does not enter the projection; it is written as haperture H / (W pa) so the aperture's
  shape matches the frame.
- **Poses**: a Y-up world, the camera's local axes x right, y up, looking down -Z; rotations in degrees
  with rot_order ZXY (the rotation about Z applied first, then X, then Y: R = Ry Rx Rz), translate
  then rotate (Nuke's default SRT: M = T R). The board lies on Nuke's ground plane (XZ) face up, the
  cameras above it: board (X, Y, Z) -> Nuke (X, -Z, Y), which is Blender's world (core/tools/blender_camera.py)
  with its Z up turned into Y up.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..errors import InputError
from ..rotation import matrix_to_rodrigues, rodrigues_to_matrix
from ..validation import check_camera_without_skew, pixel_size

#: Board coordinates to Nuke's world: (X, Y, Z) -> (X, -Z, Y).
R_NUKE_BOARD = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
#: OpenCV camera axes (y down, looking down +z) to Nuke's (y up, looking down -z).
CV_TO_NUKE_CAMERA = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class NukeCamera:
    """A Nuke Camera node's projection knobs and the format it renders.

    Attributes:
        focal: focal length, millimetres.
        haperture, vaperture: apertures, millimetres.
        win_translate: (u, v), screen-window units (half the format's width).
        format_size: (W, H) pixels.
        pixel_aspect: the format's pixel aspect, pixel width over height (fy / fx).
    """

    focal: float
    haperture: float
    vaperture: float
    win_translate: tuple[float, float]
    format_size: tuple[int, int]
    pixel_aspect: float

    def as_dict(self) -> dict:
        return asdict(self)


def nuke_camera_from_intrinsics(K: np.ndarray, image_size, haperture_mm: float = 36.0) -> NukeCamera:
    """The Nuke camera reproducing K (module docstring); `intrinsics_from_nuke_camera` inverts it.

    Args:
        K: (3, 3) pixels, skew 0.
        image_size: (W, H) pixels.
        haperture_mm: the horizontal aperture, millimetres (36 = full frame).
    Raises:
        InputError: skew, non-positive focal lengths or aperture.
    """
    K = np.asarray(K, dtype=float)
    w, h = check_camera_without_skew(K, image_size, haperture_mm, "a Nuke camera")
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    pa = fy / fx
    px, py = cx + 0.5, h - cy - 0.5  # Nuke's pixels: from the bottom-left corner, y up
    return NukeCamera(
        focal=float(fx * haperture_mm / w),
        haperture=float(haperture_mm),
        vaperture=float(haperture_mm * h / (w * pa)),
        win_translate=(float(2.0 * px / w - 1.0), float(2.0 * (py - h / 2.0) / (w * pa))),
        format_size=(w, h),
        pixel_aspect=float(pa),
    )


def intrinsics_from_nuke_camera(cam: NukeCamera) -> np.ndarray:
    """The (3, 3) K, pixels, of a Nuke camera and format: the inverse of `nuke_camera_from_intrinsics`."""
    w, h = pixel_size(cam.format_size)
    if not (cam.focal > 0 and cam.haperture > 0 and cam.pixel_aspect > 0):
        raise InputError("a Nuke camera needs a positive focal, haperture and pixel aspect")
    fx = cam.focal / cam.haperture * w
    fy = fx * cam.pixel_aspect
    px = w / 2.0 * (1.0 + cam.win_translate[0])
    py = h / 2.0 + cam.win_translate[1] * w * cam.pixel_aspect / 2.0
    return np.array([[fx, 0.0, px - 0.5], [0.0, fy, h - py - 0.5], [0.0, 0.0, 1.0]])


def euler_zxy_degrees(R: np.ndarray) -> tuple[float, float, float]:
    """(rx, ry, rz) degrees with R = Ry(ry) Rx(rx) Rz(rz): Nuke's rot_order ZXY."""
    R = np.asarray(R, dtype=float)
    rx = math.asin(max(-1.0, min(1.0, -R[1, 2])))
    if abs(R[1, 2]) < 1.0 - 1e-12:
        ry = math.atan2(R[0, 2], R[2, 2])
        rz = math.atan2(R[1, 0], R[1, 1])
    else:  # gimbal lock (looking straight up or down): put the whole turn into ry
        ry = math.atan2(-R[2, 0], R[0, 0])
        rz = 0.0
    return math.degrees(rx), math.degrees(ry), math.degrees(rz)


def matrix_from_euler_zxy(rx: float, ry: float, rz: float) -> np.ndarray:
    """(3, 3) Ry(ry) Rx(rx) Rz(rz) from degrees: the inverse of `euler_zxy_degrees`."""
    a, b, c = (math.radians(x) for x in (rx, ry, rz))
    Rx = np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
    Ry = np.array([[math.cos(b), 0, math.sin(b)], [0, 1, 0], [-math.sin(b), 0, math.cos(b)]])
    Rz = np.array([[math.cos(c), -math.sin(c), 0], [math.sin(c), math.cos(c), 0], [0, 0, 1]])
    return Ry @ Rx @ Rz


def nuke_pose(rvec: np.ndarray, tvec: np.ndarray) -> tuple[np.ndarray, tuple[float, float, float]]:
    """Nuke's camera (translate (3,), rotate (rx, ry, rz) degrees, ZXY) for a view's T_cam_board.

    Args:
        rvec: (3,) Rodrigues vector of R, radians; tvec: (3,) metres.
    Returns:
        translate in metres in Nuke's world (module docstring), and the rotation angles.
    """
    R = rodrigues_to_matrix(np.asarray(rvec, dtype=float).reshape(3))
    t = np.asarray(tvec, dtype=float).reshape(3)
    R_world_cam = R_NUKE_BOARD @ R.T @ CV_TO_NUKE_CAMERA
    translate = R_NUKE_BOARD @ (-R.T @ t)
    return translate, euler_zxy_degrees(R_world_cam)


def pose_from_nuke(translate, rotate_deg) -> tuple[np.ndarray, np.ndarray]:
    """(rvec (3,), tvec (3,) metres) of T_cam_board from Nuke's translate and ZXY rotate: the inverse of
    `nuke_pose`."""
    R_world_cam = matrix_from_euler_zxy(*rotate_deg)
    R = (R_NUKE_BOARD.T @ R_world_cam @ CV_TO_NUKE_CAMERA).T
    centre = R_NUKE_BOARD.T @ np.asarray(translate, dtype=float).reshape(3)
    return matrix_to_rodrigues(R), -R @ centre
