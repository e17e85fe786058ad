"""Seeded synthetic calibration scenes, for tests and benchmarks.

Two set-ups:
- `zhang_simulation`: the computer simulation of Zhang 2000, section 5.1 (alpha = 1250, beta = 900,
  gamma = 1.09083, u0 = v0 = 255, 512 x 512 images, a 10 x 14 corner pattern 18 cm x 25 cm, the three
  plane orientations of the paper, Gaussian noise);
- `random_scene`: many views of a board from random, varied, fully visible poses, for speed.
"""
from __future__ import annotations

import numpy as np

from .projection import project
from .rotation import matrix_to_rodrigues, rodrigues_to_matrix
from .types import Board, Observations, View


def grid(cols: int, rows: int, pitch: float) -> np.ndarray:
    """(cols*rows, 2) board points in metres, row by row (x fastest)."""
    xs, ys = np.meshgrid(np.arange(cols) * pitch, np.arange(rows) * pitch)
    return np.column_stack([xs.ravel(), ys.ravel()])


def zhang_simulation(noise_px: float, rng: np.random.Generator, n_views: int = 3):
    """Zhang's simulated camera and planes (section 5.1) with Gaussian pixel noise.

    Returns:
        observations, K (3, 3) truth, poses [(rvec, tvec)] truth (metres).
    """
    K = np.array([[1250.0, 1.09083, 255.0], [0.0, 900.0, 255.0], [0.0, 0.0, 1.0]])
    # 10 x 14 = 140 corners over 18 cm x 25 cm: a pitch of 18/9 = 2 cm one way, 25/13 cm the other.
    xs, ys = np.meshgrid(np.linspace(0.0, 0.18, 10), np.linspace(0.0, 0.25, 14))
    board = np.column_stack([xs.ravel(), ys.ravel()])
    deg = np.pi / 180.0
    rotations = [
        np.array([20.0, 0.0, 0.0]) * deg,
        np.array([0.0, 20.0, 0.0]) * deg,
        np.array([-30.0, -30.0, -15.0]) * deg / np.sqrt(5.0),
    ]
    while len(rotations) < n_views:  # more views: the paper's orientations, turned about the optical axis
        base = rotations[len(rotations) % 3]
        turn = rodrigues_to_matrix(np.array([0.0, 0.0, 0.3 * len(rotations)]))
        rotations.append(matrix_to_rodrigues(turn @ rodrigues_to_matrix(base)))
    # The paper gives t = [-9, -12.5, 500]: the x, y parts centre the 18 x 25 cm board on the axis; at
    # 5 m the board would span 45 px of the 512 px frame, so it stands at 0.5 m here and fills it.
    tvec = np.array([-0.09, -0.125, 0.5])
    views = []
    poses = []
    for i, rvec in enumerate(rotations[:n_views]):
        uv = project(K, np.zeros(6), rvec, tvec, board)
        uv = uv + rng.normal(0.0, noise_px, uv.shape)
        views.append(View(f"plane{i + 1}", uv, np.arange(len(board))))
        poses.append((rvec, tvec))
    return Observations((512, 512), Board(board), views), K, poses


def random_scene(
    n_views: int,
    cols: int,
    rows: int,
    rng: np.random.Generator,
    noise_px: float = 0.2,
    image_size: tuple[int, int] = (1280, 960),
    K: np.ndarray | None = None,
    full: np.ndarray | None = None,
    model: str = "brown",
):
    """Many views of a cols x rows board (3 cm pitch) from random poses that keep every corner in frame.

    `full` holds the coefficients of `model` (core/distortion.py), default brown's.

    Returns:
        observations, K (3, 3) truth, full (6,) distortion truth (FULL_ORDER).
    """
    W, H = image_size
    if K is None:
        K = np.array([[1000.0, 0.0, W / 2 + 7.3], [0.0, 1002.0, H / 2 - 4.1], [0.0, 0.0, 1.0]])
    if full is None:
        full = np.array([-0.12, 0.08, 4e-4, -3e-4, -0.02, 0.0])
    board = grid(cols, rows, 0.03)
    centre = board.mean(axis=0)
    size = np.ptp(board, axis=0).max()
    views = []
    while len(views) < n_views:
        tilt_axis = rng.normal(size=2)
        tilt_axis /= np.linalg.norm(tilt_axis)
        tilt = np.radians(rng.uniform(10, 45))
        R_tilt = rodrigues_to_matrix(np.array([tilt_axis[0], tilt_axis[1], 0.0]) * tilt)
        R_spin = rodrigues_to_matrix(np.array([0.0, 0.0, rng.uniform(-np.pi, np.pi)]))
        R = R_tilt @ R_spin
        distance = size * K[0, 0] / (0.6 * min(W, H)) * rng.uniform(0.9, 1.5)
        target = np.array([rng.uniform(-0.25, 0.25) * distance * W / K[0, 0],
                           rng.uniform(-0.25, 0.25) * distance * H / K[1, 1], distance])
        t = target - R @ np.array([centre[0], centre[1], 0.0])
        rvec = matrix_to_rodrigues(R)
        uv = project(K, full, rvec, t, board, model=model)
        if uv.min() < 5 or uv[:, 0].max() > W - 6 or uv[:, 1].max() > H - 6:
            continue
        uv = uv + rng.normal(0.0, noise_px, uv.shape)
        views.append(View(f"view{len(views):04d}", uv, np.arange(len(board))))
    return Observations(image_size, Board(board), views), K, full


def zhang_monte_carlo(trials: int, noise_px: float, seed: int):
    """Calibrate `trials` noisy draws of Zhang's simulation (model none, skew free).

    Returns:
        estimates (trials, 5) and reported std (trials, 5) of (fx, fy, skew, cx, cy), and the truth (5,).
    """
    from .calibrate import CalibrationOptions, calibrate  # calibrate imports nothing from here

    names = ("fx", "fy", "skew", "cx", "cy")
    rng = np.random.default_rng(seed)
    estimates, reported = [], []
    for _ in range(trials):
        obs, K, _ = zhang_simulation(noise_px, rng)
        cal = calibrate(obs, CalibrationOptions(model="none", free_skew=True))
        estimates.append([cal.fx, cal.fy, cal.skew, cal.cx, cal.cy])
        reported.append([cal.std[n] for n in names])
    truth = np.array([K[0, 0], K[1, 1], K[0, 1], K[0, 2], K[1, 2]])
    return np.array(estimates), np.array(reported), truth


def fisheye_focal(fov_deg: float, image_size: tuple[int, int], k=(0.0, 0.0, 0.0, 0.0)) -> float:
    """fx (pixels per unit of theta_d) of a fisheye that sees `fov_deg` across the frame diagonal."""
    from .fisheye import theta_d

    half_diagonal = 0.5 * np.hypot(*image_size)
    return float(half_diagonal / theta_d(np.radians(fov_deg) / 2.0, np.asarray(k, float)))


def fisheye_scene(
    n_views: int,
    cols: int,
    rows: int,
    rng: np.random.Generator,
    fov_deg: float = 180.0,
    noise_px: float = 0.3,
    image_size: tuple[int, int] = (1280, 960),
    k=(0.02, -0.004, 0.0006, -0.00005),
    pitch: float = 0.03,
    edge_share: float = 0.5,
):
    """Views of a cols x rows board through a fisheye of `fov_deg` across the frame diagonal.

    The boards face the camera, tilted up to 50 degrees from the ray to their centre, and span 25 to 60
    degrees of the view. About `edge_share` of them lie far out in the field (past 70% of the half
    field of view, where the frame's corners are and where fisheye users shoot least), the others
    anywhere. Every corner is inside the frame, 5 px from its edge.

    Returns:
        observations, K (3, 3) truth (square pixels, the principal point off centre), k (4,) truth.
    """
    W, H = image_size
    k = np.asarray(k, dtype=float)
    f = fisheye_focal(fov_deg, image_size, k)
    K = np.array([[f, 0.0, (W - 1) / 2 + 6.2], [0.0, f * 1.001, (H - 1) / 2 - 3.7], [0.0, 0.0, 1.0]])
    board = grid(cols, rows, pitch)
    centre = board.mean(axis=0)
    size = np.ptp(board, axis=0).max()
    half_fov = np.radians(fov_deg) / 2
    views = []
    while len(views) < n_views:
        far = rng.uniform() < edge_share
        theta = rng.uniform(0.7, 0.98) * half_fov if far else rng.uniform(0.0, 0.98) * half_fov
        phi = rng.uniform(-np.pi, np.pi)
        direction = np.array([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)])
        span = np.radians(rng.uniform(25, 60))
        distance = 0.5 * size / np.tan(span / 2)
        # The board faces back along the ray, then tilts and spins about its own centre.
        z_axis = direction  # board +Z points away from the camera
        x_axis = np.cross([0.0, 1.0, 0.0] if abs(direction[1]) < 0.9 else [1.0, 0.0, 0.0], z_axis)
        x_axis /= np.linalg.norm(x_axis)
        R_face = np.column_stack([x_axis, np.cross(z_axis, x_axis), z_axis])
        tilt_axis = rng.normal(size=2)
        tilt_axis /= np.linalg.norm(tilt_axis)
        R_tilt = rodrigues_to_matrix(np.array([tilt_axis[0], tilt_axis[1], 0.0]) * np.radians(rng.uniform(0, 50)))
        R_spin = rodrigues_to_matrix(np.array([0.0, 0.0, rng.uniform(-np.pi, np.pi)]))
        R = R_face @ R_tilt @ R_spin
        t = distance * direction - R @ np.array([centre[0], centre[1], 0.0])
        rvec = matrix_to_rodrigues(R)
        uv = project(K, _fisheye_full(k), rvec, t, board, model="fisheye")
        camera = board @ R[:, :2].T + t
        angles = np.arctan2(np.hypot(camera[:, 0], camera[:, 1]), camera[:, 2])
        if angles.max() > half_fov or not np.all(np.isfinite(uv)):
            continue
        if uv.min() < 5 or uv[:, 0].max() > W - 6 or uv[:, 1].max() > H - 6:
            continue
        uv = uv + rng.normal(0.0, noise_px, uv.shape)
        views.append(View(f"view{len(views):04d}", uv, np.arange(len(board))))
    return Observations(image_size, Board(board), views), K, k


def _fisheye_full(k: np.ndarray) -> np.ndarray:
    """The (6,) FULL_ORDER vector holding fisheye coefficients k (4,)."""
    from .distortion import FISHEYE_SLOTS

    full = np.zeros(6)
    full[list(FISHEYE_SLOTS)] = k
    return full
