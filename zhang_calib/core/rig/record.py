"""The rig record: cameras fixed to each other, each a complete single-camera calibration, and where
each sits relative to the reference camera.

Conventions (docs/conventions.md, docs/rigs.md): a camera's pose in the rig is T_cam_ref,
x_cam = R(rvec) x_ref + tvec, in metres, with the reference camera (the first) at the identity; an
instant's pose is the board's in the reference camera, T_ref_board. A camera's view of an instant then
has T_cam_board = T_cam_ref T_ref_board, which is what its calibration's view holds.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import InputError
from ..rotation import matrix_to_rodrigues, rodrigues_to_matrix
from ..types import Calibration


def pose_matrix(rvec: np.ndarray, tvec: np.ndarray) -> np.ndarray:
    """(4, 4) [R | t] of a (rvec, tvec) pose."""
    T = np.eye(4)
    T[:3, :3] = rodrigues_to_matrix(np.asarray(rvec, float).reshape(3))
    T[:3, 3] = np.asarray(tvec, float).reshape(3)
    return T


def pose_vectors(T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(rvec (3,), tvec (3,)) of a (4, 4) rigid transform."""
    return matrix_to_rodrigues(T[:3, :3]), np.array(T[:3, 3], dtype=float)


def compose(rvec_a, tvec_a, rvec_b, tvec_b) -> tuple[np.ndarray, np.ndarray]:
    """T_a T_b as (rvec, tvec): the pose that applies b, then a."""
    return pose_vectors(pose_matrix(rvec_a, tvec_a) @ pose_matrix(rvec_b, tvec_b))


@dataclass
class RigCamera:
    """One camera of a rig.

    Attributes:
        name: the camera's name (its folder's, unless given).
        calibration: the camera's complete calibration, refined with the rig: K, distortion, std,
            quality, and one view per instant it saw (T_cam_board).
        rvec, tvec: (3,) T_cam_ref, the reference camera's frame to this camera's, radians and metres;
            zero for the reference camera.
        pose_std: (6,) one standard deviation of (rvec [rad], tvec [m]); None for the reference camera.
    """

    name: str
    calibration: Calibration
    rvec: np.ndarray
    tvec: np.ndarray
    pose_std: np.ndarray | None = None

    def __post_init__(self):
        self.rvec = np.asarray(self.rvec, dtype=float).reshape(3)
        self.tvec = np.asarray(self.tvec, dtype=float).reshape(3)

    @property
    def centre(self) -> np.ndarray:
        """(3,) this camera's centre in the reference camera's frame, metres: -R^T t."""
        return -rodrigues_to_matrix(self.rvec).T @ self.tvec

    @property
    def baseline_m(self) -> float:
        """The distance from the reference camera's centre to this one's, metres."""
        return float(np.linalg.norm(self.tvec))

    @property
    def baseline_std_m(self) -> float | None:
        """One standard deviation of the baseline, metres (the translation's std along it); None unknown."""
        if self.pose_std is None or self.baseline_m == 0.0:
            return None
        direction = self.tvec / self.baseline_m
        return float(np.sqrt(np.sum((direction * self.pose_std[3:]) ** 2)))


@dataclass
class Instant:
    """The views the rig's cameras took at one moment, and where the board was then.

    Attributes:
        name: the instant's key by the pairing rule (e.g. "07" for left07.jpg and right07.jpg).
        views: {camera name: view name} of the cameras that saw the board then.
        rvec, tvec: (3,) T_ref_board, the board in the reference camera's frame.
        pose_std: (6,) one standard deviation of (rvec [rad], tvec [m]), or None.
    """

    name: str
    views: dict[str, str]
    rvec: np.ndarray = field(default_factory=lambda: np.zeros(3))
    tvec: np.ndarray = field(default_factory=lambda: np.zeros(3))
    pose_std: np.ndarray | None = None

    def __post_init__(self):
        self.rvec = np.asarray(self.rvec, dtype=float).reshape(3)
        self.tvec = np.asarray(self.tvec, dtype=float).reshape(3)


@dataclass
class Rig:
    """Cameras calibrated together.

    Attributes:
        cameras: the rig's cameras, the reference (identity pose) first.
        instants: every instant any camera saw the board, in pairing order.
        pairing: how views were paired into instants: {"rule": "number" | "stem" | "timestamp", ...}.
        rms_px: the reprojection RMS over every camera's inlier points, pixels.
        epipolar: one row per pair of cameras that saw the board at a shared instant:
            {"cameras": [a, b], "rms_px", "instants", "points"} (core/solve/rig.py: epipolar_errors).
        iterations, termination: how the joint refinement ended.
        warnings: sentences for the user.
    """

    cameras: list[RigCamera]
    instants: list[Instant]
    pairing: dict[str, Any]
    rms_px: float = float("nan")
    epipolar: list[dict] = field(default_factory=list)
    iterations: int = 0
    termination: str = ""
    warnings: list[str] = field(default_factory=list)

    @property
    def reference(self) -> RigCamera:
        return self.cameras[0]

    @property
    def names(self) -> list[str]:
        return [c.name for c in self.cameras]

    def camera(self, name: str) -> RigCamera:
        """The camera called `name`, or an InputError naming the rig's cameras."""
        for camera in self.cameras:
            if camera.name == name:
                return camera
        raise InputError(f"the rig has no camera {name!r}; its cameras are {', '.join(self.names)}")
