"""The one place where a calibration becomes Blender camera and movie-clip settings, and back.

Pure Python and numpy: no bpy, so every formula here is tested without Blender. The formulas are the
ones in blender-facts.md (BlenderProc's set_intrinsics_from_K_matrix / get_intrinsics_as_K_matrix) and
docs/conventions.md:

- OpenCV pixels: centres at integer coordinates, y down; the image centre is ((W-1)/2, (H-1)/2).
- Blender's shift is measured from the frame centre in units of the fitted frame side.
- The board lies on the world's XY plane face up, the cameras above it: T_WORLD_BOARD turns board
  coordinates into world coordinates (board_to_world).
- The movie clip counts pixels from the bottom-left corner, y up, and libmv's Brown model writes the
  tangential terms in the other order and in that y-up frame, hence the p1/p2 swap and sign.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..errors import InputError
from ..rotation import matrix_to_rodrigues, rodrigues_to_matrix
from ..lens.projection import has_skew
from ..validation import check_camera_without_skew, pixel_size

#: OpenCV's camera axes (x right, y down, z forward) to Blender's (x right, y up, looking down -z).
CV_TO_BLENDER_CAMERA = np.diag([1.0, -1.0, -1.0, 1.0])

#: T_world_board: board coordinates into Blender's world, a half turn about X, (X, Y, Z) -> (X, -Y, -Z).
#: OpenCV's board +Z points away from the cameras, so in board coordinates every camera is at Z < 0,
#: under the ground of Blender's Z-up viewport. Turned over, the board lies on the world XY plane at the
#: origin, its printed face up and readable from above (board +X = world +X, the rows run towards
#: world -Y), and the cameras are above it. Same numbers as CV_TO_BLENDER_CAMERA, a different meaning.
T_WORLD_BOARD = np.diag([1.0, -1.0, -1.0, 1.0])

SENSOR_FITS = ("AUTO", "HORIZONTAL", "VERTICAL")


@dataclass
class BlenderCameraSettings:
    """What a Blender camera and its scene's render settings need to reproduce K.

    Attributes:
        lens: focal length, millimetres.
        sensor_width, sensor_height: millimetres. Blender reads sensor_width under AUTO and HORIZONTAL
            fits and sensor_height under VERTICAL; the other one is set to the matching physical size so
            the UI shows a coherent sensor.
        sensor_fit: 'AUTO', 'HORIZONTAL' or 'VERTICAL', as given (not resolved).
        shift_x, shift_y: Blender's lens shift, in units of the fitted frame side.
        resolution_x, resolution_y: render size in pixels (W, H); resolution_percentage must be 100.
        pixel_aspect_x, pixel_aspect_y: Blender's pixel aspect; one of them is 1.
    """

    lens: float
    sensor_width: float
    sensor_height: float
    sensor_fit: str
    shift_x: float
    shift_y: float
    resolution_x: int
    resolution_y: int
    pixel_aspect_x: float
    pixel_aspect_y: float

    def as_dict(self) -> dict:
        return asdict(self)


def resolved_fit(fit: str, width: int, height: int, pixel_aspect_x: float, pixel_aspect_y: float) -> str:
    """'HORIZONTAL' or 'VERTICAL': what Blender does with `fit`, AUTO resolved as Blender resolves it."""
    if fit not in SENSOR_FITS:
        raise InputError(f"sensor fit must be one of {', '.join(SENSOR_FITS)}, not {fit!r}")
    if fit != "AUTO":
        return fit
    return "HORIZONTAL" if pixel_aspect_x * width >= pixel_aspect_y * height else "VERTICAL"


def _view_side(fit: str, width: int, height: int, par: float) -> float:
    """The fitted frame side, in horizontal pixel units: W, or par * H under a vertical fit."""
    return float(width) if fit == "HORIZONTAL" else par * height


def camera_from_intrinsics(
    K: np.ndarray, image_size, sensor_mm: float = 36.0, fit: str = "AUTO"
) -> BlenderCameraSettings:
    """Blender camera settings that reproduce the pinhole K exactly (distortion is not a camera setting).

    Args:
        K: (3, 3) camera matrix, pixels. Its skew must be 0: Blender cameras have none.
        image_size: (W, H) pixels.
        sensor_mm: the sensor size along the fitted side, millimetres (sensor_width under AUTO and
            HORIZONTAL, sensor_height under VERTICAL). 36 is a full-frame sensor's long side, which is
            what AUTO fits.
        fit: Blender's sensor_fit.
    Returns:
        The settings; `intrinsics_from_camera` inverts them exactly.
    Raises:
        InputError: skew, non-positive focal lengths or sensor, an unknown fit.
    """
    K = np.asarray(K, dtype=float)
    width, height = check_camera_without_skew(K, image_size, sensor_mm, "a Blender camera")
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]

    # Non-square pixels: a pixel is fx/fy times taller than wide, so Blender stretches y (or x).
    pixel_aspect_x, pixel_aspect_y = (1.0, fx / fy) if fx >= fy else (fy / fx, 1.0)
    par = pixel_aspect_y / pixel_aspect_x  # == fx / fy
    side = resolved_fit(fit, width, height, pixel_aspect_x, pixel_aspect_y)
    view = _view_side(side, width, height, par)
    lens = fx * sensor_mm / view
    shift_x = -(cx - (width - 1) / 2.0) / view
    shift_y = (cy - (height - 1) / 2.0) / view * par

    # The physical size of the frame's two sides: one is sensor_mm, the other follows from the shape.
    mm_per_x_pixel = sensor_mm / view
    frame_w_mm, frame_h_mm = width * mm_per_x_pixel, par * height * mm_per_x_pixel
    if fit == "VERTICAL":
        sensor_width, sensor_height = frame_w_mm, sensor_mm
    elif fit == "HORIZONTAL" or side == "HORIZONTAL":
        sensor_width, sensor_height = sensor_mm, frame_h_mm
    else:  # AUTO on a portrait frame: sensor_width is the long (vertical) side
        sensor_width, sensor_height = sensor_mm, frame_w_mm
    return BlenderCameraSettings(
        lens=float(lens),
        sensor_width=float(sensor_width),
        sensor_height=float(sensor_height),
        sensor_fit=fit,
        shift_x=float(shift_x),
        shift_y=float(shift_y),
        resolution_x=width,
        resolution_y=height,
        pixel_aspect_x=float(pixel_aspect_x),
        pixel_aspect_y=float(pixel_aspect_y),
    )


def intrinsics_from_camera(cam: BlenderCameraSettings) -> np.ndarray:
    """The (3, 3) K, pixels, of Blender camera settings: the exact inverse of camera_from_intrinsics.

    Works for any Blender camera (either pixel aspect may differ from 1), at resolution_percentage 100.
    """
    width, height = pixel_size((cam.resolution_x, cam.resolution_y))
    par = cam.pixel_aspect_y / cam.pixel_aspect_x
    side = resolved_fit(cam.sensor_fit, width, height, cam.pixel_aspect_x, cam.pixel_aspect_y)
    sensor = cam.sensor_height if cam.sensor_fit == "VERTICAL" else cam.sensor_width
    view = _view_side(side, width, height, par)
    fx = cam.lens / sensor * view
    fy = fx / par
    cx = (width - 1) / 2.0 - cam.shift_x * view
    cy = (height - 1) / 2.0 + cam.shift_y * view / par
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


def board_to_world(points: np.ndarray) -> np.ndarray:
    """(N, 3) Blender world coordinates, metres, of board points: T_world_board applied.

    Args:
        points: (N, 2) points on the board's Z = 0 plane or (N, 3) board coordinates, metres.
    """
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] not in (2, 3):
        raise InputError(f"board points must be an (N, 2) or (N, 3) array in metres, not shape {p.shape}")
    if p.shape[1] == 2:
        p = np.column_stack([p, np.zeros(len(p))])
    return p @ T_WORLD_BOARD[:3, :3].T + T_WORLD_BOARD[:3, 3]


def matrix_world_from_pose(rvec: np.ndarray, tvec: np.ndarray) -> np.ndarray:
    """The camera object's (4, 4) matrix_world for a view's T_cam_board.

    matrix_world = T_world_board [R^T | -R^T t] diag(1, -1, -1, 1): the camera's centre and OpenCV
    axes in board coordinates, carried into the world (board on the ground, cameras above it), then
    OpenCV's camera axes turned into Blender's (y up, looking down -z).

    Args:
        rvec: (3,) Rodrigues vector of R, radians.
        tvec: (3,) metres.
    """
    R = rodrigues_to_matrix(np.asarray(rvec, dtype=float).reshape(3))
    t = np.asarray(tvec, dtype=float).reshape(3)
    T_board_cam = np.eye(4)
    T_board_cam[:3, :3] = R.T
    T_board_cam[:3, 3] = -R.T @ t
    return T_WORLD_BOARD @ T_board_cam @ CV_TO_BLENDER_CAMERA


def pose_from_matrix_world(matrix_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(rvec (3,), tvec (3,) metres) of T_cam_board from a camera's (4, 4) matrix_world.

    The inverse of matrix_world_from_pose (both T_WORLD_BOARD and CV_TO_BLENDER_CAMERA are their own
    inverses). The rotation part must be orthonormal (no scale on the camera object).
    """
    M = T_WORLD_BOARD @ np.asarray(matrix_world, dtype=float).reshape(4, 4) @ CV_TO_BLENDER_CAMERA
    R_board_cam = M[:3, :3]
    if not np.allclose(R_board_cam.T @ R_board_cam, np.eye(3), atol=1e-6):
        raise InputError("the camera's matrix_world is scaled or sheared; apply or clear its scale first")
    R = R_board_cam.T
    t = -R @ M[:3, 3]
    return matrix_to_rodrigues(R), t


@dataclass
class ClipCameraSettings:
    """A movie clip's tracking camera (MovieTrackingCamera) for a calibration.

    Attributes:
        focal_length_pixels: fx, pixels.
        principal_point_pixels: (x, y), pixels from the clip's bottom-left corner, y up.
        pixel_aspect: fy / fx.
        sensor_width: millimetres (sets the mm focal length Blender shows).
        distortion_model: 'POLYNOMIAL' or 'BROWN'.
        coefficients: {MovieTrackingCamera property name: value}, e.g. {'brown_k1': ..., 'brown_p1': ...}.
    """

    focal_length_pixels: float
    principal_point_pixels: tuple[float, float]
    pixel_aspect: float
    sensor_width: float
    distortion_model: str
    coefficients: dict[str, float]

    def as_dict(self) -> dict:
        return asdict(self)


#: Our model -> Blender's distortion_model. brown4's k4 is an r^8 term, which is exactly Blender's.
CLIP_MODELS = {
    "none": "POLYNOMIAL",
    "radial2": "POLYNOMIAL",
    "radial3": "POLYNOMIAL",
    "brown": "BROWN",
    "brown4": "BROWN",
}


def clip_camera_from_calibration(
    K: np.ndarray, image_size, model: str, distortion: dict[str, float], sensor_mm: float = 36.0
) -> ClipCameraSettings:
    """The movie-clip tracking camera that reproduces K and our distortion model exactly.

    Args:
        K: (3, 3) pixels, skew 0.
        image_size: (W, H) pixels.
        model: our distortion model name (none, radial2, radial3, brown, brown4).
        distortion: {name: value} coefficients of `model` (missing ones are 0).
        sensor_mm: the clip's sensor width, millimetres.
    """
    K = np.asarray(K, dtype=float)
    width, height = pixel_size(image_size)
    if model not in CLIP_MODELS:
        raise InputError(f"unknown distortion model {model!r}; choose one of {', '.join(CLIP_MODELS)}")
    if has_skew(K):
        raise InputError("K has skew, which Blender's movie clip cannot show; calibrate with skew fixed to 0")
    c = {name: float(distortion.get(name, 0.0)) for name in ("k1", "k2", "k3", "k4", "p1", "p2")}
    if model in ("none", "radial2", "radial3"):
        coefficients = {"k1": c["k1"], "k2": c["k2"], "k3": c["k3"] if model == "radial3" else 0.0}
    else:
        # libmv writes x_d = x radial + p1 (r2 + 2x^2) + 2 p2 x y in y-up pixels: OpenCV's (p1, p2)
        # is libmv's (-p2', p1') there, i.e. brown_p1 = p2 and brown_p2 = -p1 (checked in the node).
        coefficients = {
            "brown_k1": c["k1"],
            "brown_k2": c["k2"],
            "brown_k3": c["k3"],
            "brown_k4": c["k4"] if model == "brown4" else 0.0,
            "brown_p1": c["p2"],
            "brown_p2": -c["p1"],
        }
    return ClipCameraSettings(
        focal_length_pixels=float(K[0, 0]),
        # Integer-centre, y-down pixel (cx, cy) is the point (cx + 0.5, H - cy - 0.5) from the
        # bottom-left corner of the frame.
        principal_point_pixels=(float(K[0, 2] + 0.5), float(height - K[1, 2] - 0.5)),
        pixel_aspect=float(K[1, 1] / K[0, 0]),
        sensor_width=float(sensor_mm),
        distortion_model=CLIP_MODELS[model],
        coefficients=coefficients,
    )


def calibration_from_clip_camera(
    clip: ClipCameraSettings, image_size
) -> tuple[np.ndarray, str, dict[str, float]]:
    """(K (3, 3), model, {name: value}) from clip settings: the inverse of clip_camera_from_calibration.

    POLYNOMIAL comes back as radial3 and BROWN as brown4 (the models that hold every coefficient).
    """
    width, height = pixel_size(image_size)
    fx = clip.focal_length_pixels
    fy = fx * clip.pixel_aspect
    cx = clip.principal_point_pixels[0] - 0.5
    cy = height - clip.principal_point_pixels[1] - 0.5
    K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    c = clip.coefficients
    if clip.distortion_model == "POLYNOMIAL":
        return K, "radial3", {"k1": c.get("k1", 0.0), "k2": c.get("k2", 0.0), "k3": c.get("k3", 0.0)}
    if clip.distortion_model == "BROWN":
        return K, "brown4", {
            "k1": c.get("brown_k1", 0.0),
            "k2": c.get("brown_k2", 0.0),
            "p1": -c.get("brown_p2", 0.0),
            "p2": c.get("brown_p1", 0.0),
            "k3": c.get("brown_k3", 0.0),
            "k4": c.get("brown_k4", 0.0),
        }
    raise InputError(
        f"Blender's {clip.distortion_model} distortion model has no equivalent here; use POLYNOMIAL or BROWN"
    )
