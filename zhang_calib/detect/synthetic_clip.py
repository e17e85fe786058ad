"""Synthetic video clips of a board along a smooth camera path, with the truth known per frame.

For tests and benchmarks: a 9 x 6 chessboard seen through a distorting lens (the brown model) while
the camera sweeps the frame, comes closer and backs off, tilts and rolls, at a speed that changes
over the clip, so some stretches are sharp and nearly still and others are motion-blurred.

Each frame is made the way a camera makes it:
- **motion blur**: the average of sub-frame renders spread over the shutter (half a frame, a 180
  degree shutter), as many as the corners move in pixels during it, up to ``MAX_SUBFRAMES``;
- **lens distortion**: every output pixel's ray is undistorted once per clip; each sub-frame
  intersects those rays with the board plane and samples the board raster there (``cv2.remap``);
- **no aliasing**: the raster is the level of a 2:1 area-averaged pyramid whose squares are at
  least as large as they appear in the frame, and the frame is rendered at ``supersample`` times its
  size and area-averaged down;
- **lens blur and noise**: a Gaussian of ``LENS_BLUR_PX`` and ``NOISE_GREY`` grey levels of noise;
- **compression**: the frames go through ``cv2.VideoWriter`` (MPEG-4 part 2 in .mp4/.mov/.mkv,
  Motion JPEG in .avi), the codecs OpenCV's bundled FFmpeg can write.

The truth of frame k is the board's pose at the middle of its exposure, T_cam_board (rvec, tvec);
its points are ``project(K, full, rvec, tvec, spec.object_points())`` (docs/conventions.md).
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any, Callable

import cv2
import numpy as np

from ..core.lens.distortion import FULL_ORDER, POLYNOMIAL_ORDER
from ..core.errors import InputError
from ..core.files import atomic_path, write_json
from ..core.patterns import BoardSpec
from ..core.lens.projection import project
from ..core.rotation import matrix_to_rodrigues, rodrigues_to_matrix
from ..targets import render_pattern

TRUTH_FORMAT = "zhang_calib.synthetic_clip/1"
SPEC = BoardSpec("chessboard", 9, 6, "25mm")
#: the fraction of a frame interval the shutter is open (180 degrees).
SHUTTER = 0.5
MAX_SUBFRAMES = 12
LENS_BLUR_PX = 0.6
NOISE_GREY = 1.5
BACKGROUND_GREY = 96
#: the pyramid's finest level: pixels per board square.
FINEST_PX_PER_SQUARE = 256
#: the codec each container is written with.
FOURCC = {".mp4": "mp4v", ".mov": "mp4v", ".mkv": "mp4v", ".avi": "MJPG"}


@dataclass
class ClipCamera:
    """The camera that films the clip.

    Attributes:
        image_size: (W, H) pixels.
        K: (3, 3) camera matrix, pixels.
        full: (6,) distortion in FULL_ORDER (k1, k2, p1, p2, k3, k4).
        fps: frames per second.
    """

    image_size: tuple[int, int]
    K: np.ndarray
    full: np.ndarray
    fps: float = 30.0

    @classmethod
    def typical(cls, image_size: tuple[int, int], fps: float = 30.0) -> "ClipCamera":
        """A 50-degree lens with visible barrel distortion, its principal point a little off centre."""
        width, height = image_size
        f = 0.73 * width
        K = np.array([[f, 0.0, (width - 1) / 2 + 0.011 * width], [0.0, f * 1.001, (height - 1) / 2 - 0.008 * height],
                      [0.0, 0.0, 1.0]])
        return cls((int(width), int(height)), K, np.array([-0.14, 0.07, 4e-4, -3e-4, 0.0, 0.0]), fps)


def board_pose(tau: float, camera: ClipCamera, cycles: float, spec: BoardSpec = SPEC) -> tuple[np.ndarray, np.ndarray]:
    """T_cam_board at clip time tau (0 to 1 over the clip, defined beyond): (R (3, 3), t (3,) metres).

    A Lissajous sweep of the board's centre over the frame (so it visits the corners and edges),
    the distance, two tilts and a roll, all smooth; a time warp makes the speed vary from a quarter
    to 1.75 times its mean. ``cycles`` scales every frequency (how busy the clip is).
    """
    s = tau + 0.75 * np.sin(2 * np.pi * 2 * tau) / (2 * np.pi * 2)
    width, height = camera.image_size
    K = camera.K
    u = K[0, 2] + 0.60 * (width / 2) * np.sin(2 * np.pi * 3 * cycles * s)
    v = K[1, 2] + 0.55 * (height / 2) * np.sin(2 * np.pi * 4 * cycles * s + 0.7)
    board_size = float(np.ptp(spec.object_points(), axis=0).max()) + 2 * spec.square
    distance = board_size * K[0, 0] / (0.42 * width) * (1 + 0.25 * np.sin(2 * np.pi * 2 * cycles * s + 1.3))
    tilt_x = np.radians(38) * np.sin(2 * np.pi * 2.5 * cycles * s)
    tilt_y = np.radians(38) * np.sin(2 * np.pi * 1.75 * cycles * s + 0.4)
    roll = np.radians(25) * np.sin(2 * np.pi * 1.25 * cycles * s + 2.0)
    R = (rodrigues_to_matrix(np.array([0.0, 0.0, roll])) @ rodrigues_to_matrix(np.array([tilt_x, 0.0, 0.0]))
         @ rodrigues_to_matrix(np.array([0.0, tilt_y, 0.0])))
    ray = cv2.undistortPoints(np.array([[[u, v]]], np.float64), K, camera.full[:5]).reshape(2)
    centre = spec.object_points().mean(axis=0)
    t = distance * np.array([ray[0], ray[1], 1.0]) - R @ np.array([centre[0], centre[1], 0.0])
    return R, t


class BoardRaster:
    """The board as a pyramid of rasters, each level half the last (area-averaged)."""

    def __init__(self, spec: BoardSpec):
        image, px_per_m, origin = render_pattern(spec, FINEST_PX_PER_SQUARE)
        self.levels = [(image.astype(np.float32), px_per_m)]
        self.origin = np.asarray(origin, float)
        self.square = spec.square
        height, width = image.shape
        #: the raster's board coordinates, metres: ((left, top), (right, bottom)).
        self.extent = (tuple(self.origin), tuple(self.origin + np.array([width, height]) / px_per_m))
        while self.levels[-1][0].shape[1] > 64:
            fine, ppm = self.levels[-1]
            coarse = cv2.resize(fine, (fine.shape[1] // 2, fine.shape[0] // 2), interpolation=cv2.INTER_AREA)
            # INTER_AREA 2:1 keeps the pixel-edge convention: coarse pixel i covers fine pixels 2i, 2i + 1.
            self.levels.append((coarse, ppm * coarse.shape[1] / fine.shape[1]))

    def level_for(self, square_px: float) -> tuple[np.ndarray, np.ndarray]:
        """The coarsest level whose squares are at least ``square_px`` pixels, and its (3, 3)
        board-metres-to-raster-pixel matrix (pixel centres at integers)."""
        chosen = self.levels[0]
        for level in self.levels:
            if level[1] * self.square >= square_px:
                chosen = level
        image, ppm = chosen
        A = np.array([[ppm, 0, -self.origin[0] * ppm - 0.5], [0, ppm, -self.origin[1] * ppm - 0.5], [0, 0, 1.0]])
        return image, A


class ClipRenderer:
    """Renders frames of one camera: the undistorted ray of every (supersampled) pixel, made once."""

    def __init__(self, camera: ClipCamera, spec: BoardSpec = SPEC, supersample: int = 1):
        self.camera, self.spec, self.s = camera, spec, int(supersample)
        width, height = camera.image_size
        s = self.s
        # Fine pixel j's centre lies at (j - (s - 1) / 2) / s on the final pixel grid.
        xs = (np.arange(width * s, dtype=np.float64) - (s - 1) / 2) / s
        ys = (np.arange(height * s, dtype=np.float64) - (s - 1) / 2) / s
        grid = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 1, 2)
        rays = cv2.undistortPointsIter(grid, camera.K, camera.full[:5], None, None,
                                       (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-10))
        self.rays = rays.reshape(height * s, width * s, 2).astype(np.float32)
        self.raster = BoardRaster(spec)

    def points(self, R: np.ndarray, t: np.ndarray) -> np.ndarray:
        """(N, 2) pixels of the board's points at pose (R, t)."""
        return project(self.camera.K, self.camera.full, matrix_to_rodrigues(R), t, self.spec.object_points())

    def _board_box(self, R: np.ndarray, t: np.ndarray) -> tuple[slice, slice] | None:
        """The (rows, columns) of the supersampled frame the board's raster can cover, or None when
        part of it is behind the camera (then the whole frame is rendered)."""
        (x0, y0), (x1, y1) = self.raster.extent
        edge = np.linspace(0.0, 1.0, 64)
        outline = np.concatenate([np.column_stack([x0 + (x1 - x0) * edge, np.full(64, y)]) for y in (y0, y1)]
                                 + [np.column_stack([np.full(64, x), y0 + (y1 - y0) * edge]) for x in (x0, x1)])
        depth = outline @ R[2, :2] + t[2]
        if depth.min() <= 1e-6:
            return None
        uv = project(self.camera.K, self.camera.full, matrix_to_rodrigues(R), t, outline) * self.s
        height, width = self.rays.shape[:2]
        pad = 4 * self.s
        left, top = (int(max(np.floor(v) - pad, 0)) for v in uv.min(axis=0))
        right = int(min(np.ceil(uv[:, 0].max()) + pad + 1, width))
        bottom = int(min(np.ceil(uv[:, 1].max()) + pad + 1, height))
        return slice(top, max(top, bottom)), slice(left, max(left, right))

    def render(self, R: np.ndarray, t: np.ndarray) -> np.ndarray:
        """One instant at the supersampled size: (H s, W s) float32 grey."""
        pts = self.points(R, t).reshape(self.spec.rows, self.spec.cols, 2)
        square_px = max(np.linalg.norm(np.diff(pts, axis=0), axis=2).max(),
                        np.linalg.norm(np.diff(pts, axis=1), axis=2).max()) * self.s
        image, A = self.raster.level_for(square_px)
        M = A @ np.linalg.inv(np.column_stack([R[:, 0], R[:, 1], t]))
        out = np.full(self.rays.shape[:2], BACKGROUND_GREY, np.float32)
        box = self._board_box(R, t)
        rays = self.rays if box is None else self.rays[box]
        if rays.size == 0:
            return out
        maps = cv2.perspectiveTransform(np.ascontiguousarray(rays), M)
        if box is None:  # a ray may meet the board's plane behind the camera
            maps[rays[..., 0] * M[2, 0] + rays[..., 1] * M[2, 1] + M[2, 2] <= 0] = -1e6
        patch = cv2.remap(image, maps, None, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                          borderValue=BACKGROUND_GREY)
        if box is None:
            return patch
        out[box] = patch
        return out

    def frame(self, poses: list[tuple[np.ndarray, np.ndarray]], seed: int) -> np.ndarray:
        """The frame exposed over the sub-frame poses: (H, W) uint8, blurred, noisy."""
        fine = sum(self.render(R, t) for R, t in poses) / len(poses)
        width, height = self.camera.image_size
        if self.s > 1:
            fine = cv2.resize(fine, (width, height), interpolation=cv2.INTER_AREA)
        out = cv2.GaussianBlur(fine, (0, 0), LENS_BLUR_PX)
        noise = np.empty_like(out)
        cv2.setRNGSeed(int(seed))
        cv2.randn(noise, 0.0, NOISE_GREY)
        out += noise
        return np.clip(out + 0.5, 0, 255).astype(np.uint8)


def _exposure(renderer: ClipRenderer, frame: int, count: int, cycles: float):
    """The sub-frame poses of one frame, the mid-exposure pose and how far (px) the corners move."""
    camera = renderer.camera
    duration = count / camera.fps

    def pose(offset: float):
        # Not clamped to [0, 1]: the first and last frames' shutters open before and close after the clip.
        return board_pose((frame + offset) / camera.fps / duration, camera, cycles, renderer.spec)

    first, last = pose(-SHUTTER / 2), pose(SHUTTER / 2)
    smear = float(np.linalg.norm(renderer.points(*last) - renderer.points(*first), axis=1).max())
    n = int(np.clip(np.ceil(smear / 1.0), 1, MAX_SUBFRAMES))
    offsets = [0.0] if n == 1 else list(np.linspace(-SHUTTER / 2, SHUTTER / 2, n))
    return [pose(o) for o in offsets], pose(0.0), smear


def write_clip(path: str | os.PathLike, seconds: float, image_size: tuple[int, int] = (640, 480), fps: float = 30.0,
               cycles: float = 0.35, supersample: int = 1, seed: int = 0,
               progress: Callable[[int, int], Any] | None = None) -> dict[str, Any]:
    """Write a synthetic clip and return its truth (the dict ``write_truth`` saves).

    Args:
        path: .mp4, .mov, .mkv or .avi; written atomically.
        seconds: length; image_size: (W, H) pixels; fps: frames per second.
        cycles: how busy the camera path is (1 = three sweeps across the frame per clip).
        supersample: render at this many times the size and area-average down (2 for test clips).
        progress: called as progress(done, total) after each frame.
    Returns:
        the truth: {"format", "image_size", "fps", "K", "distortion", "board", "shutter",
        "frames": [{"frame", "rvec", "tvec", "smear_px"}]}.
    """
    suffix = os.path.splitext(str(path))[1].lower()
    if suffix not in FOURCC:
        raise InputError(f"cannot write a clip as {suffix or 'a file without an extension'}; use {', '.join(FOURCC)}")
    camera = ClipCamera.typical(image_size, fps)
    renderer = ClipRenderer(camera, SPEC, supersample)
    count = int(round(seconds * fps))
    frames = []
    with atomic_path(path) as tmp:
        writer = cv2.VideoWriter(str(tmp), cv2.CAP_FFMPEG, cv2.VideoWriter_fourcc(*FOURCC[suffix]), fps,
                                 camera.image_size, True)
        if not writer.isOpened():
            raise InputError(f"OpenCV's FFmpeg cannot write {FOURCC[suffix]} into {suffix}")
        try:
            for k in range(count):
                poses, (R, t), smear = _exposure(renderer, k, count, cycles)
                gray = renderer.frame(poses, seed * 100003 + k)
                writer.write(cv2.cvtColor(gray, cv2.COLOR_GRAY2BGR))
                frames.append({"frame": k, "rvec": matrix_to_rodrigues(R).tolist(), "tvec": list(map(float, t)),
                               "smear_px": round(smear, 3)})
                if progress is not None:
                    progress(k + 1, count)
        finally:
            writer.release()
    return {
        "format": TRUTH_FORMAT, "image_size": list(camera.image_size), "fps": fps, "K": camera.K.tolist(),
        "distortion": {n: float(v) for n, v in zip(FULL_ORDER, camera.full)}, "board": SPEC.to_json(),
        "shutter": SHUTTER, "frames": frames,
    }


def write_truth(path: str | os.PathLike, truth: dict[str, Any]) -> None:
    write_json(path, truth)


def truth_points(truth: dict[str, Any], frame: int) -> np.ndarray:
    """(54, 2) pixels of the board's points at the middle of frame ``frame``'s exposure."""
    K = np.asarray(truth["K"], float)
    full = np.array([truth["distortion"][n] for n in POLYNOMIAL_ORDER])
    entry = truth["frames"][frame]
    spec = BoardSpec.from_json(truth["board"])
    return project(K, full, np.asarray(entry["rvec"]), np.asarray(entry["tvec"]), spec.object_points())
