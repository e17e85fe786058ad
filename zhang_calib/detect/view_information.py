"""How much a view tells about the intrinsics, and how uncertain the frame's corners are: the
linearised calibration that frame choice optimises and reports.

Around a calibration's estimate g, the maximum-likelihood refinement (core/solve/refine.py) has the
normal matrix [[U, W], [W^T, V]] with a 6 x 6 pose block per view. Eliminating a view's pose leaves
its own contribution to the intrinsics' information, the Schur term

    S_i = U_i - W_i V_i^-1 W_i^T        (p x p, p free global parameters, unit pixel noise),

and because no two views share a pose, the information of a set of views is the sum of their S_i:
the covariance of the free parameters is sigma^2 (sum_i S_i)^-1 (core/trust/uncertainty.py).

**Corner projection std.** Take the camera-frame ray that the estimate sends through a corner pixel
of the frame, hold the ray fixed, and project it through intrinsics drawn from that covariance: the
standard deviation of where it lands, sqrt(var u + var v) in pixels. At the frame's corners the
distortion terms and the focal length weigh most, so the figure says how well the whole picture
is pinned down, not only its middle. ``corner_projection_std`` gives it for the four corners.

This is the measure frame choice minimises; a general trust measure may replace it later.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.lens.camera_model import GLOBAL_NAMES, StackedPoints, global_vector, residuals_and_jacobians, split_global
from ..core.lens.distortion import distort, full_vector
from ..core.solve.refine import Parametrisation, make_parametrisation
from ..core.types import Calibration, Observations

#: views per batch when computing information terms, to bound memory on long clips.
CHUNK_VIEWS = 2000


@dataclass
class Linearisation:
    """Where the calibration is linearised.

    Attributes:
        g: (11,) global parameters (GLOBAL_NAMES).
        param: which of them are free (p of them) and how (a tied fx = fy counts once).
        image_size: (W, H) pixels.
    """

    g: np.ndarray
    param: Parametrisation
    image_size: tuple[int, int]

    @classmethod
    def of_calibration(cls, cal: Calibration) -> "Linearisation":
        """At a calibration's estimate, with the parameters it estimated (those it has a std for) free."""
        g = global_vector(cal.K, full_vector(cal.model, cal.distortion))
        names = [n for n in GLOBAL_NAMES if n in cal.std]
        return cls(g, make_parametrisation(g, names, bool(cal.options.get("fix_aspect"))),
                   tuple(int(v) for v in cal.image_size))

    @property
    def size(self) -> int:
        return self.param.columns.shape[1]


def _free_jacobians(lin: Linearisation, g: np.ndarray, poses: np.ndarray, pts: StackedPoints):
    """(n, p, 2m) d pixels / d free parameters and (n, 6, 2m) d pixels / d pose, padding zeroed."""
    rows = lin.param.touched_rows
    _, Jg, Jp = residuals_and_jacobians(g, poses, pts, rows)
    n, m = pts.n_views, pts.per_view
    G = lin.param.columns[rows].T @ Jg.reshape(n, len(rows), 2 * m)
    P = Jp.reshape(n, 6, 2 * m)
    valid = np.tile(pts.valid.reshape(n, m), (1, 2))[:, None, :]
    return G * valid, P * valid


def view_information(lin: Linearisation, board_points: list[np.ndarray], poses: np.ndarray) -> np.ndarray:
    """Each view's information about the free parameters, its pose eliminated.

    Args:
        board_points: per view, (m_i, 2) board points in metres that the view saw.
        poses: (n, 6) T_cam_board of each view (rvec, tvec).
    Returns:
        (n, p, p): S_i = U_i - W_i V_i^-1 W_i^T at unit pixel noise.
    """
    out = np.empty((len(board_points), lin.size, lin.size))
    for start in range(0, len(board_points), CHUNK_VIEWS):
        chunk = slice(start, start + CHUNK_VIEWS)
        boards = board_points[chunk]
        pts = StackedPoints.from_views(boards, [np.zeros_like(b) for b in boards])
        G, P = _free_jacobians(lin, lin.g, np.asarray(poses[chunk], float), pts)
        U = G @ np.transpose(G, (0, 2, 1))
        W = G @ np.transpose(P, (0, 2, 1))
        V = P @ np.transpose(P, (0, 2, 1))
        out[chunk] = U - W @ np.linalg.solve(V, np.transpose(W, (0, 2, 1)))
    return out


def undistort_normalised(xd: np.ndarray, full: np.ndarray, iterations: int = 100) -> np.ndarray:
    """(N, 2) distorted normalised coordinates back to ideal ones (fixed-point iteration)."""
    x = np.array(xd, float)
    for _ in range(iterations):
        x = x + (xd - distort(x, full))
    return x


def frame_corners(image_size: tuple[int, int]) -> np.ndarray:
    """(4, 2) the centres of the frame's four corner pixels: top-left, top-right, bottom-left, bottom-right."""
    width, height = image_size
    return np.array([[0.0, 0.0], [width - 1.0, 0.0], [0.0, height - 1.0], [width - 1.0, height - 1.0]])


def corner_jacobians(lin: Linearisation) -> np.ndarray:
    """(4, 2, p): how the projection of each frame corner's fixed ray moves with the free parameters."""
    K, full = split_global(lin.g)
    corners = frame_corners(lin.image_size)
    y = (corners[:, 1] - K[1, 2]) / K[1, 1]
    x = (corners[:, 0] - K[0, 2] - K[0, 1] * y) / K[0, 0]
    rays = undistort_normalised(np.column_stack([x, y]), full)
    # The ray (x, y, 1) is a board point (x, y) seen by a camera one metre in front of the board.
    pts = StackedPoints.from_views([rays], [corners])
    G, _ = _free_jacobians(lin, lin.g, np.array([[0.0, 0.0, 0.0, 0.0, 0.0, 1.0]]), pts)
    return G[0].reshape(lin.size, 2, 4).transpose(2, 1, 0)


def corner_weight(lin: Linearisation) -> np.ndarray:
    """(p, p) Q = sum over the four corners of J_c^T J_c, so that sum_c var_c = trace(Q C)."""
    J = corner_jacobians(lin)
    return np.einsum("cip,ciq->pq", J, J)


def corner_projection_std(lin: Linearisation, covariance: np.ndarray) -> np.ndarray:
    """(4,) pixels: sqrt(var u + var v) of each frame corner's fixed ray, for a (p, p) covariance of
    the free parameters."""
    J = corner_jacobians(lin)
    return np.sqrt(np.einsum("cip,pq,ciq->c", J, covariance, J))


def calibration_covariance(cal: Calibration, obs: Observations) -> tuple[Linearisation, np.ndarray]:
    """The (p, p) covariance of a calibration's free parameters, sigma^2 (sum_i S_i)^-1, at its estimate.

    sigma^2 is estimated from the inlier residuals as core/trust/uncertainty.py does; a robust loss's
    weights are not repeated here (every inlier weighs 1), so with --robust this is approximate.
    """
    lin = Linearisation.of_calibration(cal)
    board = obs.board.object_points
    views = {v.name: v for v in obs.views}
    boards = [board[views[v.name].point_ids][v.inlier] for v in cal.views]
    poses = np.array([np.concatenate([v.rvec, v.tvec]) for v in cal.views])
    S = view_information(lin, boards, poses).sum(axis=0)
    r2 = sum(float(np.sum(v.residuals[v.inlier] ** 2)) for v in cal.views)
    n_obs = 2 * sum(int(v.inlier.sum()) for v in cal.views)
    sigma2 = r2 / max(n_obs - lin.size - 6 * len(cal.views), 1)
    return lin, sigma2 * np.linalg.inv(S)


def calibration_corner_std(cal: Calibration, obs: Observations) -> np.ndarray:
    """(4,) corner projection std of a calibration, pixels, from its own covariance."""
    lin, covariance = calibration_covariance(cal, obs)
    return corner_projection_std(lin, covariance)


def rms(values: np.ndarray) -> float:
    """One figure for the four corners: the root mean square of their stds."""
    return float(np.sqrt(np.mean(np.square(values))))
