"""Seeded synthetic calibration scenes, for tests and benchmarks.

Two set-ups:
- `zhang_simulation`: the computer simulation of Zhang 2000, section 5.1 (alpha = 1250, beta = 900,
  gamma = 1.09083, u0 = v0 = 255, 512 x 512 images, a 10 x 14 corner pattern 18 cm x 25 cm, the three
  plane orientations of the paper, Gaussian noise);
- `random_scene`: many views of a board from random, varied, fully visible poses, for speed.
"""
from __future__ import annotations

import numpy as np

from .lens.projection import project
from .rotation import matrix_to_rodrigues, rodrigues_to_matrix
from .types import Board, Observations, View


def grid(cols: int, rows: int, pitch: float) -> np.ndarray:
    """(cols*rows, 2) board points in metres, row by row (x fastest)."""
    xs, ys = np.meshgrid(np.arange(cols) * pitch, np.arange(rows) * pitch)
    return np.column_stack([xs.ravel(), ys.ravel()])


def zhang_simulation(noise_px: float, rng: np.random.Generator):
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
    # The paper gives t = [-9, -12.5, 500]: the x, y parts centre the 18 x 25 cm board on the axis; at
    # 5 m the board would span 45 px of the 512 px frame, so it stands at 0.62 m here and fills it, with
    # every corner of every view inside the frame (at 0.5 m the third view ran 48 px past its edge).
    tvec = np.array([-0.09, -0.125, 0.62])
    views = []
    poses = []
    for i, rvec in enumerate(rotations):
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
    board_fraction: float = 0.6,
    spread: float = 0.25,
    model: str = "brown",
):
    """Many views of a cols x rows board (3 cm pitch) from random poses that keep every corner in frame.

    Args:
        board_fraction: the board's size in the frame, as a fraction of the frame's short side (before
            a random 0.9-1.5 times farther).
        spread: how far from the frame's centre the board's centre may go, as a fraction of the frame
            (0.25: a quarter of the frame either way; 0 keeps every board in the middle).
        model: the lens model `full` holds the coefficients of (core/lens/distortion.py), default brown.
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
        distance = size * K[0, 0] / (board_fraction * min(W, H)) * rng.uniform(0.9, 1.5)
        target = np.array([rng.uniform(-spread, spread) * distance * W / K[0, 0],
                           rng.uniform(-spread, spread) * distance * H / K[1, 1], distance])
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
    from .options import CalibrationOptions
    from .solve.calibrate import calibrate  # calibrate imports nothing from here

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


def projection_monte_carlo(obs: Observations, K: np.ndarray, full: np.ndarray, model: str, trials: int,
                           noise_px: float, seed: int, step: int = 64):
    """The projection uncertainty the quality maps predict, against the spread of repeated calibrations.

    `obs` must be noise-free (random_scene with noise_px=0); each trial adds fresh Gaussian noise to its
    points and calibrates. At each point of a coarse grid (and the frame corners) the ray the true lens
    maps there is projected through each trial's lens; its spread is the fixed-ray Monte Carlo. For the
    aligned variant each trial's lens is first turned by the rotation that best re-aligns it to the
    truth over the covered region (Gauss-Newton on the rotation), as quality.py linearises it.

    Returns:
        {"fixed": (predicted (N,), measured (N,)), "aligned": (predicted, measured), "pixels": (N, 2),
        "covered": (N,) bool, inside the hull of the observed corners}. Predicted is the median over
        the trials of each trial's own prediction; measured is the worst-direction std over trials.
    """
    from .options import CalibrationOptions
    from .solve.stages import measure_uncertainty, prepare, refine, robust_pass, seed as start
    from .lens.camera_model import global_vector, project_camera_points
    from .lens.observed_hull import inside_hull
    from .trust.quality import aligned, aligning_operator, frame_corners, projection_std, rays, rotation_jacobian
    from .types import Calibration

    rng = np.random.default_rng(seed)
    W, H = obs.image_size
    xs, ys = np.arange(step / 2, W, step), np.arange(step / 2, H, step)
    pixels = np.concatenate([np.stack(np.meshgrid(xs, ys), -1).reshape(-1, 2), frame_corners((W, H))])
    truth = Calibration((W, H), "brown4", K, dict(zip(("k1", "k2", "p1", "p2", "k3", "k4"), full)), obs.board,
                        0.0, {}, [], {})
    g_true = global_vector(K, full)
    points, ok = rays(truth, pixels)
    assert ok.all(), "the true lens must reach every grid pixel"
    observed = np.concatenate([v.image_points for v in obs.views])
    covered = inside_hull(observed, pixels)
    covered[-4:] = False
    region = points[covered]
    predicted = {"fixed": [], "aligned": []}
    moved = {"fixed": [], "aligned": []}
    for _ in range(trials):
        noisy = Observations(obs.image_size, obs.board,
                             [View(v.name, v.image_points + rng.normal(0, noise_px, v.image_points.shape), v.point_ids)
                              for v in obs.views])
        problem = prepare(noisy, CalibrationOptions(model=model))
        fit = robust_pass(problem, refine(problem, start(problem)))
        stats = measure_uncertainty(problem, fit)
        g = fit.result.g
        _, d_g, d_point = project_camera_points(g, points)
        d_rotation = rotation_jacobian(d_point, points)
        predicted["fixed"].append(projection_std(d_g, stats.covariance))
        align = aligning_operator(d_g[covered], d_rotation[covered])
        predicted["aligned"].append(projection_std(aligned(d_g, d_rotation, align), stats.covariance))
        uv = project_camera_points(g, points)[0]
        moved["fixed"].append(uv)
        target = project_camera_points(g_true, region)[0]
        w = np.zeros(3)
        for _ in range(5):  # the rotation that best re-aligns this trial's lens to the truth
            turned = region @ rodrigues_to_matrix(w).T
            uv_r, _, d_p = project_camera_points(g, turned)
            J = rotation_jacobian(d_p, turned).reshape(-1, 3)
            w = w - np.linalg.lstsq(J, (uv_r - target).reshape(-1), rcond=None)[0]
        moved["aligned"].append(project_camera_points(g, points @ rodrigues_to_matrix(w).T)[0])
    out = {"pixels": pixels, "covered": covered}
    for key in ("fixed", "aligned"):
        samples = np.array(moved[key])  # (trials, N, 2)
        d = samples - samples.mean(axis=0)
        cov = np.einsum("tni,tnj->nij", d, d) / (trials - 1)
        a, b, c = cov[:, 0, 0], cov[:, 0, 1], cov[:, 1, 1]
        measured = np.sqrt((a + c) / 2 + np.sqrt(((a - c) / 2) ** 2 + b * b))
        out[key] = (np.median(predicted[key], axis=0), measured)
    return out


def fisheye_focal(fov_deg: float, image_size: tuple[int, int], k=(0.0, 0.0, 0.0, 0.0)) -> float:
    """fx (pixels per unit of theta_d) of a fisheye that sees `fov_deg` across the frame diagonal."""
    from .lens.fisheye import theta_d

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
    circle_px: float | None = None,
):
    """Views of a cols x rows board through a fisheye of `fov_deg` across the frame diagonal, or, with
    `circle_px`, a circular fisheye whose image circle (that radius about the principal point, pixels)
    spans `fov_deg`, every corner inside it.

    The boards face the camera, tilted up to 50 degrees from the ray to their centre, and span 25 to 60
    degrees of the view. About `edge_share` of them lie far out in the field (past 70% of the half
    field of view, where the frame's corners are and where fisheye users shoot least), the others
    anywhere. Every corner is inside the frame, 5 px from its edge.

    Returns:
        observations, K (3, 3) truth (square pixels, the principal point off centre), k (4,) truth.
    """
    W, H = image_size
    k = np.asarray(k, dtype=float)
    if circle_px is None:
        f = fisheye_focal(fov_deg, image_size, k)
    else:
        from .lens.fisheye import theta_d

        f = float(circle_px / theta_d(np.radians(fov_deg) / 2.0, k))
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
        if circle_px is not None and np.hypot(uv[:, 0] - K[0, 2], uv[:, 1] - K[1, 2]).max() > circle_px - 5:
            continue
        uv = uv + rng.normal(0.0, noise_px, uv.shape)
        views.append(View(f"view{len(views):04d}", uv, np.arange(len(board))))
    return Observations(image_size, Board(board), views), K, k


def _fisheye_full(k: np.ndarray) -> np.ndarray:
    """The (6,) FULL_ORDER vector holding fisheye coefficients k (4,)."""
    from .lens.distortion import FISHEYE_SLOTS

    full = np.zeros(6)
    full[list(FISHEYE_SLOTS)] = k
    return full


def lens_grid_scene(rng: np.random.Generator, image_size: tuple[int, int] = (1200, 800), cols: int = 31,
                    rows: int = 21, noise_px: float = 0.3, K: np.ndarray | None = None,
                    full: np.ndarray | None = None, model: str = "brown", max_tilt_deg: float = 2.0,
                    tilted_deg: float | None = None, fill: float = 0.96, tilted_distance: float = 1.2):
    """A lens grid (core/solve/grid.py): one straight-on shot of a cols x rows chart filling the frame,
    tilted less than `max_tilt_deg` about a random axis, and with `tilted_deg` a second shot of it
    tilted that far (the chart's middle in the middle of the frame, at 1.2 times the distance).

    Args:
        fill: the share of the frame's width the straight-on grid spans.
    Returns:
        observations (the points inside the frame only), K (3, 3) truth, full truth (FULL_ORDER).
    """
    W, H = image_size
    if K is None:
        K = np.array([[1000.0, 0.0, (W - 1) / 2 + 6.3], [0.0, 1000.0, (H - 1) / 2 - 4.2], [0.0, 0.0, 1.0]])
    if full is None:
        full = np.array([-0.12, 0.08, 4e-4, -3e-4, -0.02, 0.0])
    pitch = 0.01
    board = grid(cols, rows, pitch)
    centre = np.array([*board.mean(axis=0), 0.0])
    distance = K[0, 0] * (cols - 1) * pitch / (fill * W)

    def shot(name, tilt_deg, z):
        axis = rng.normal(size=2)
        R = rodrigues_to_matrix(np.array([axis[0], axis[1], 0.0]) / np.linalg.norm(axis) * np.radians(tilt_deg))
        t = np.array([0.0, 0.0, z]) - R @ centre
        uv = project(K, full, matrix_to_rodrigues(R), t, board, model=model)
        # Which corners are in the frame is decided before the noise: deciding it after would keep the
        # corners that the noise pushed inwards at the frame's edges, a bias no detector has.
        inside = (uv[:, 0] > 2.0) & (uv[:, 0] < W - 3.0) & (uv[:, 1] > 2.0) & (uv[:, 1] < H - 3.0)
        uv = uv + rng.normal(0.0, noise_px, uv.shape)
        return View(name, uv[inside], np.flatnonzero(inside))

    views = [shot("grid", rng.uniform(0.0, max_tilt_deg), distance)]
    if tilted_deg is not None:
        views.append(shot("tilted", tilted_deg, tilted_distance * distance))
    return Observations(image_size, Board(board), views), K, full


def aligned_error(K: np.ndarray, full: np.ndarray, model: str, K_true: np.ndarray, full_true: np.ndarray,
                  model_true: str, image_size: tuple[int, int], step: int = 16) -> np.ndarray:
    """(N,) how far the lens (K, full, model) puts each ray of a grid over the frame from where the true
    lens puts it, pixels, after the camera rotation that best re-aligns the two over the whole frame (a
    match-move solves the rotation again: core/trust/quality.py). NaN where either lens has no image."""
    from .lens.camera_model import global_vector, project_camera_points
    from .lens.undistort import rays_from_pixels
    from .trust.quality import rotation_jacobian

    W, H = image_size
    xs, ys = np.arange(step / 2 - 0.5, W - 0.5, step), np.arange(step / 2 - 0.5, H - 0.5, step)
    pixels = np.stack(np.meshgrid(xs, ys), -1).reshape(-1, 2)
    rays, ok = rays_from_pixels(K_true, full_true, pixels, model_true)
    g = global_vector(K, full)
    w = np.zeros(3)
    for _ in range(6):  # Gauss-Newton on the rotation
        turned = rays[ok] @ rodrigues_to_matrix(w).T
        uv, _, d_point = project_camera_points(g, turned, model)
        good = np.all(np.isfinite(uv), axis=1)
        J = rotation_jacobian(d_point[good], turned[good]).reshape(-1, 3)
        w = w - np.linalg.lstsq(J, (uv[good] - pixels[ok][good]).reshape(-1), rcond=None)[0]
    error = np.full(len(pixels), np.nan)
    uv = project_camera_points(g, rays[ok] @ rodrigues_to_matrix(w).T, model)[0]
    error[ok] = np.linalg.norm(uv - pixels[ok], axis=1)
    return error
