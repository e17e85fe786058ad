"""Rodrigues vectors and rotation matrices, with the derivative the refinement needs."""
from __future__ import annotations

import numpy as np


def skew_matrix(w: np.ndarray) -> np.ndarray:
    """The (3, 3) cross-product matrix [w]x of a (3,) vector."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def rodrigues_to_matrix(rvec: np.ndarray) -> np.ndarray:
    """(3, 3) rotation matrix of a (3,) Rodrigues vector (axis times angle in radians)."""
    rvec = np.asarray(rvec, dtype=float)
    theta = np.linalg.norm(rvec)
    if theta < 1e-12:
        return np.eye(3) + skew_matrix(rvec)
    k = skew_matrix(rvec / theta)
    return np.eye(3) + np.sin(theta) * k + (1.0 - np.cos(theta)) * (k @ k)


def matrix_to_rodrigues(R: np.ndarray) -> np.ndarray:
    """(3,) Rodrigues vector of a (3, 3) rotation matrix; stable near 0 and pi."""
    R = np.asarray(R, dtype=float)
    cos_theta = np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)
    theta = np.arccos(cos_theta)
    axis_sin = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / 2.0
    if theta < 1e-8:
        return axis_sin
    if np.pi - theta > 1e-4:
        return axis_sin * (theta / np.sin(theta))
    # Near pi, sin(theta) is tiny: read the axis off the symmetric part,
    # (R + R^T)/2 - cos(theta) I = (1 - cos(theta)) a a^T.
    B = ((R + R.T) / 2.0 - cos_theta * np.eye(3)) / (1.0 - cos_theta)
    i = int(np.argmax(np.diag(B)))
    axis = B[:, i] / np.sqrt(B[i, i])
    if axis @ axis_sin < 0:
        axis = -axis
    return axis * theta


def nearest_rotation(M: np.ndarray) -> np.ndarray:
    """The rotation closest to `M` in the Frobenius norm (Zhang's Appendix C), via SVD."""
    U, _, Vt = np.linalg.svd(M)
    R = U @ Vt
    if np.linalg.det(R) < 0:
        R = U @ np.diag([1.0, 1.0, -1.0]) @ Vt
    return R


def rotate_with_jacobian(rvec: np.ndarray, X: np.ndarray):
    """Rotate points and differentiate with respect to the Rodrigues vector.

    Args:
        rvec: (3,) Rodrigues vector.
        X: (N, 3) points.
    Returns:
        RX: (N, 3) rotated points;
        d_rvec: (N, 3, 3), d(RX)/d(rvec).

    Uses the closed form of Gallego & Yezzi (2015): d(R X)/dv = -R [X]x (v v^T + (R^T - I)[v]x) / |v|^2.
    """
    R = rodrigues_to_matrix(rvec)
    RX = X @ R.T
    theta2 = float(rvec @ rvec)
    if theta2 < 1e-16:
        # dR/dv at 0 is [.]x, so d(RX)/dv = -[X]x.
        d = np.empty((len(X), 3, 3))
        for i, x in enumerate(X):
            d[i] = -skew_matrix(x)
        return RX, d
    M = (np.outer(rvec, rvec) + (R.T - np.eye(3)) @ skew_matrix(rvec)) / theta2  # (3, 3)
    # -R [X]x M for every X, vectorised: [X]x M = cross(X, M columns).
    cross = np.cross(X[:, None, :], M.T[None, :, :])  # (N, 3 cols, 3): row j is X x M[:, j]
    d = -np.einsum("ab,njb->naj", R, cross)
    return RX, d
