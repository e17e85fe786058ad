"""Seeded synthetic rigs, for tests and benchmarks: cameras fixed to each other, a board moved in front
of them, each camera's view of it where the whole board is in its frame.

Each instant places the board in front of one camera (the cameras take turns), tilted within
`tilt_deg` (10 to 45 degrees unless told), at a random distance within `distance_m`; the others see it
when every corner lands in their frame (and, for a fisheye, within its field of view), so cameras that
look different ways share only some instants and a ring of cameras is tied together through its
neighbours.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..lens.distortion import FISHEYE, family
from ..lens.projection import project
from ..rotation import matrix_to_rodrigues, rodrigues_to_matrix
from ..synthetic import grid
from ..types import Board, Observations, View
from .record import pose_matrix, pose_vectors


#: A shoot that holds a rig's relative poses to 0.05 degrees and 0.5 mm (bench/rig.py --accuracy): a
#: chessboard of 27 x 19 inner corners, 28 mm squares (28 x 20 squares, 0.784 x 0.56 m: it fits on A1),
#: 0.8 to 1.8 m from the camera it faces, tilted 10 to 60 degrees, its centre anywhere within 80% of that
#: camera's frame, every other instant midway between two neighbouring cameras, RICH_INSTANTS instants
#: (a minute or two of video at a few frames a second). Keyword arguments of rig_scene.
RICH_SHOOT = {"cols": 27, "rows": 19, "pitch": 0.028, "distance_m": (0.8, 1.8), "spread": 0.8, "tilt_deg": (10.0, 60.0),
              "overlap": 0.5}
RICH_INSTANTS = 300


@dataclass
class TrueCamera:
    """A camera of a synthetic rig: name, lens model, image size (W, H), K (3, 3), full (6,) FULL_ORDER
    coefficients, and T_cam_ref as (rvec, tvec) (radians, metres)."""

    name: str
    model: str
    image_size: tuple[int, int]
    K: np.ndarray
    full: np.ndarray
    rvec: np.ndarray
    tvec: np.ndarray


def pinhole(name: str, image_size=(1280, 960), f: float = 1000.0, rvec=(0.0, 0.0, 0.0), tvec=(0.0, 0.0, 0.0),
            full=(-0.12, 0.08, 4e-4, -3e-4, -0.02, 0.0), model: str = "brown") -> TrueCamera:
    """A pinhole camera with Brown distortion, its principal point a little off centre."""
    W, H = image_size
    K = np.array([[f, 0.0, (W - 1) / 2 + 0.006 * W], [0.0, f * 1.002, (H - 1) / 2 - 0.004 * H], [0.0, 0.0, 1.0]])
    return TrueCamera(name, model, tuple(image_size), K, np.array(full, float), np.array(rvec, float),
                      np.array(tvec, float))


def fisheye(name: str, image_size=(1280, 960), fov_deg: float = 180.0, rvec=(0.0, 0.0, 0.0), tvec=(0.0, 0.0, 0.0),
            k=(0.02, -0.004, 0.0006, -0.00005)) -> TrueCamera:
    """A fisheye (Kannala-Brandt, OpenCV's fisheye model) that sees `fov_deg` across its diagonal."""
    from ..lens.distortion import FISHEYE_SLOTS
    from ..synthetic import fisheye_focal

    W, H = image_size
    f = fisheye_focal(fov_deg, image_size, k)
    K = np.array([[f, 0.0, (W - 1) / 2 + 6.2], [0.0, f * 1.001, (H - 1) / 2 - 3.7], [0.0, 0.0, 1.0]])
    full = np.zeros(6)
    full[list(FISHEYE_SLOTS)] = k
    return TrueCamera(name, "fisheye", tuple(image_size), K, full, np.array(rvec, float), np.array(tvec, float))


def webcam_pair() -> list[TrueCamera]:
    """A stereo pair of 640 x 480 webcams (f = 500 px) 12 cm apart, the right one turned 3 degrees in."""
    return [pinhole("left", image_size=(640, 480), f=500.0),
            pinhole("right", image_size=(640, 480), f=500.0, rvec=(0.0, -0.05, 0.0), tvec=(-0.12, 0.0, 0.0))]


def _visible(camera: TrueCamera, T_cam_board: np.ndarray, board: np.ndarray, margin: float = 5.0):
    rvec, tvec = pose_vectors(T_cam_board)
    points = board @ T_cam_board[:3, :2].T + T_cam_board[:3, 3]
    if family(camera.model) == FISHEYE:
        angles = np.arctan2(np.hypot(points[:, 0], points[:, 1]), points[:, 2])
        if angles.max() > np.radians(85.0):
            return None
    elif points[:, 2].min() <= 0.05:
        return None
    uv = project(camera.K, camera.full, rvec, tvec, board, model=camera.model)
    W, H = camera.image_size
    if not np.all(np.isfinite(uv)) or uv.min() < margin or uv[:, 0].max() > W - 1 - margin \
            or uv[:, 1].max() > H - 1 - margin:
        return None
    return uv


def rig_scene(cameras: list[TrueCamera], n_instants: int, rng: np.random.Generator, noise_px: float = 0.3,
              cols: int = 9, rows: int = 6, pitch: float = 0.03, distance_m=(0.5, 1.0), spread: float = 0.2,
              tilt_deg=(10.0, 45.0), overlap: float = 0.0, max_tries: int = 200_000):
    """Views of one board by a rig of `cameras` at `n_instants` instants (module docstring).

    Args:
        cameras: the rig, the reference camera first (its pose is the identity).
        distance_m: the board's distance from the camera it is placed in front of, metres (low, high).
        spread: how far from that camera's axis the board's centre may go, as a share of the frame.
        tilt_deg: the board's tilt away from facing that camera, degrees (low, high), uniform.
        overlap: the share of instants placed midway between two neighbouring cameras of the list (in
            turn) instead of in front of one, kept only where both see the board: how one shoots the
            views that tie the cameras together.
    Returns:
        ([(name, Observations)], {"instants": [T_ref_board (4, 4)], "names": [instant names]}): every
        camera's views named `<camera>_<NN>.png` by instant number.
    """
    board = grid(cols, rows, pitch)
    centre = np.array([*board.mean(axis=0), 0.0])
    views = {c.name: [] for c in cameras}
    truths, names = [], []
    tries = 0
    middles = [_midway(a, b) for a, b in zip(cameras, cameras[1:])]
    while len(truths) < n_instants:
        tries += 1
        if tries > max_tries:
            raise RuntimeError("could not place the board where a camera sees it; widen distance_m or spread")
        i = len(truths)
        between = bool(middles) and int((i + 1) * overlap) > int(i * overlap)
        if between:
            k = int(i * overlap) % len(middles)
            target, needed = middles[k], [cameras[k].name, cameras[k + 1].name]
        else:
            target = cameras[(i - int(i * overlap)) % len(cameras)]
            needed = [target.name]
        W, H = target.image_size
        tilt_axis = rng.normal(size=2)
        tilt_axis /= np.linalg.norm(tilt_axis)
        R = (rodrigues_to_matrix(np.array([tilt_axis[0], tilt_axis[1], 0.0]) * np.radians(rng.uniform(*tilt_deg)))
             @ rodrigues_to_matrix(np.array([0.0, 0.0, rng.uniform(-np.pi, np.pi)])))
        distance = rng.uniform(*distance_m)
        reach = distance * min(1.0, 0.5 * W / target.K[0, 0])
        where = np.array([rng.uniform(-spread, spread) * reach, rng.uniform(-spread, spread) * reach * H / W, distance])
        T_target_board = np.eye(4)
        T_target_board[:3, :3] = R
        T_target_board[:3, 3] = where - R @ centre
        T_ref_board = np.linalg.inv(pose_matrix(target.rvec, target.tvec)) @ T_target_board
        seen = {}
        for camera in cameras:
            uv = _visible(camera, pose_matrix(camera.rvec, camera.tvec) @ T_ref_board, board)
            if uv is not None:
                seen[camera.name] = uv
        if any(name not in seen for name in needed):
            continue
        number = len(truths) + 1
        for name, uv in seen.items():
            noisy = uv + rng.normal(0.0, noise_px, uv.shape)
            views[name].append(View(f"{name}_{number:02d}.png", noisy, np.arange(len(board))))
        truths.append(T_ref_board)
        names.append(f"{number:02d}")
    out = [(c.name, Observations(c.image_size, Board(board), views[c.name])) for c in cameras]
    return out, {"instants": truths, "names": names}


def _midway(a: TrueCamera, b: TrueCamera) -> TrueCamera:
    """A camera like `a` halfway between a and b: its centre midway, its rotation half of the turn from a to b."""
    Ra, Rb = rodrigues_to_matrix(a.rvec), rodrigues_to_matrix(b.rvec)
    R = rodrigues_to_matrix(0.5 * matrix_to_rodrigues(Rb @ Ra.T)) @ Ra
    centre = -0.5 * (Ra.T @ a.tvec + Rb.T @ b.tvec)
    return TrueCamera(f"{a.name}|{b.name}", a.model, a.image_size, a.K, a.full, matrix_to_rodrigues(R), -R @ centre)


def relative_error(estimated_rvec, estimated_tvec, camera: TrueCamera) -> tuple[float, float]:
    """(rotation error, degrees; translation error, metres) of an estimated T_cam_ref against the truth."""
    R = rodrigues_to_matrix(np.asarray(estimated_rvec, float)) @ rodrigues_to_matrix(camera.rvec).T
    angle = float(np.degrees(np.linalg.norm(matrix_to_rodrigues(R))))
    return angle, float(np.linalg.norm(np.asarray(estimated_tvec, float) - camera.tvec))
