"""The typed values that flow through a calibration: board, views, observations, result.

Conventions (docs/conventions.md): pixel centres at integer coordinates (OpenCV's), y down; board points
in metres on the board's Z = 0 plane; a view's pose is T_cam_board, x_cam = R(rvec) X_board + tvec.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass
class Board:
    """A planar calibration target.

    Attributes:
        object_points: (N, 2) float, metres, on the board's Z = 0 plane.
        spec: the pattern's settings (type, counts, square size ...), when known; the Blender layer uses
            it to draw the board texture. None for bare point lists such as Zhang's data.
    """

    object_points: np.ndarray
    spec: dict[str, Any] | None = None

    def __post_init__(self):
        self.object_points = np.asarray(self.object_points, dtype=float).reshape(-1, 2)


@dataclass
class View:
    """One photo's detected points.

    Attributes:
        name: the photo's file name, e.g. ``left01.jpg``.
        image_points: (M, 2) float, pixels, OpenCV's integer-centre convention.
        point_ids: (M,) int indices into ``Board.object_points``.
        point_std_px: (M,) each point's estimated precision, one standard deviation per coordinate,
            pixels (detect/corner_symmetry.py); None when the detector does not know it. The solve
            weighs points by it (core/solve/point_weights.py).
    """

    name: str
    image_points: np.ndarray
    point_ids: np.ndarray
    point_std_px: np.ndarray | None = None

    def __post_init__(self):
        self.image_points = np.asarray(self.image_points, dtype=float).reshape(-1, 2)
        self.point_ids = np.asarray(self.point_ids, dtype=int).reshape(-1)
        if self.point_std_px is not None:
            self.point_std_px = np.asarray(self.point_std_px, dtype=float).reshape(-1)


@dataclass
class Observations:
    """What detection hands to calibration.

    Attributes:
        image_size: (W, H) in pixels, shared by every view.
        board: the target.
        views: the views, in photo order.
        photos: {view name: photo file} where detection knew it (the report and Build Scene look
            there first); empty for hand-made observations.
        image_circle: the part of the frame the lens lights, {"centre_px": [x, y], "radius_px": r},
            where the photos show a dark border (core/lens/image_circle.py); None otherwise.
    """

    image_size: tuple[int, int]
    board: Board
    views: list[View]
    photos: dict[str, str] = field(default_factory=dict)
    image_circle: dict[str, Any] | None = None


@dataclass
class ViewResult:
    """A calibrated view.

    Attributes:
        name: the photo's file name.
        rvec: (3,) Rodrigues vector of R in T_cam_board.
        tvec: (3,) translation of T_cam_board, metres.
        rms_px: RMS reprojection error over this view's inlier points, pixels.
        point_ids: (M,) ids of the points this view observed.
        residuals: (M, 2) observed minus projected, pixels (outliers included).
        inlier: (M,) bool, False for points rejected as outliers.
        pose_std: (6,) one standard deviation of (rvec [rad], tvec [m]), or None when unknown.
    """

    name: str
    rvec: np.ndarray
    tvec: np.ndarray
    rms_px: float
    point_ids: np.ndarray
    residuals: np.ndarray
    inlier: np.ndarray
    pose_std: np.ndarray | None = None


@dataclass
class Calibration:
    """The result of a calibration, everything a scene or a map needs.

    Attributes:
        image_size: (W, H) pixels.
        model: the distortion model name (see distortion.MODELS).
        K: (3, 3) camera matrix [[fx, skew, cx], [0, fy, cy], [0, 0, 1]], pixels.
        distortion: {name: value} for the model's coefficients.
        board: the target the views saw.
        rms_px: sqrt(mean over inlier points of ||e||^2), OpenCV's definition, pixels.
        std: one standard deviation of every estimated parameter ({name: value}); fixed ones are absent.
        views: per-view results, in photo order.
        closed_form: {"K": (3, 3), "distortion": {name: value}}: the values before the ML refinement.
        theta_deg: the angle between the image axes when the skew is free, else None.
        iterations: Levenberg-Marquardt iterations of the final refinement.
        termination: why the refinement stopped.
        rejected: [(view name, point id)] of points dropped as outliers.
        warnings: sentences about weak geometry and the like, for the user.
        options: the options the calibration ran with.
        rms_px_all: the RMS over every point, outliers included (None when unknown).
        quality: where the lens is known (core/trust/quality.py; docs/formats.md): projection uncertainty
            maps, coverage, the trusted region, model choice, outliers, advice. None when unknown (a
            file written before it existed, or one imported from another tool).
        photos: {view name: photo file} the views were detected in, when known.
    """

    image_size: tuple[int, int]
    model: str
    K: np.ndarray
    distortion: dict[str, float]
    board: Board
    rms_px: float
    std: dict[str, float]
    views: list[ViewResult]
    closed_form: dict[str, Any]
    theta_deg: float | None = None
    iterations: int = 0
    termination: str = ""
    rejected: list[tuple[str, int]] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    options: dict[str, Any] = field(default_factory=dict)
    rms_px_all: float | None = None
    quality: dict[str, Any] | None = None
    photos: dict[str, str] = field(default_factory=dict)

    @property
    def fx(self) -> float:
        return float(self.K[0, 0])

    @property
    def fy(self) -> float:
        return float(self.K[1, 1])

    @property
    def cx(self) -> float:
        return float(self.K[0, 2])

    @property
    def cy(self) -> float:
        return float(self.K[1, 2])

    @property
    def skew(self) -> float:
        return float(self.K[0, 1])
