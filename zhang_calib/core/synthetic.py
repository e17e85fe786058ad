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
):
    """Many views of a cols x rows board (3 cm pitch) from random poses that keep every corner in frame.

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
        uv = project(K, full, rvec, t, board)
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
