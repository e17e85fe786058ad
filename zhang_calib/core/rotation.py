"""Rodrigues vectors and rotation matrices, one at a time and batched with the derivative the refinement needs."""
from __future__ import annotations

import numpy as np


def skew_matrix(w: np.ndarray) -> np.ndarray:
    """The (3, 3) cross-product matrix [w]x of a (3,) vector."""
    return cross_matrices(np.asarray(w, dtype=float).reshape(1, 3))[0]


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


def matrices_to_rodrigues(R: np.ndarray) -> np.ndarray:
    """(n, 3) Rodrigues vectors of (n, 3, 3) rotation matrices: `matrix_to_rodrigues` of each, the same
    arithmetic on all of them at once (the rotations near 0 and pi one by one, as there)."""
    R = np.asarray(R, dtype=float)
    cos_theta = np.clip((R[:, 0, 0] + R[:, 1, 1] + R[:, 2, 2] - 1.0) / 2.0, -1.0, 1.0)
    theta = np.arccos(cos_theta)
    axis_sin = np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], axis=1) / 2.0
    common = (theta >= 1e-8) & (np.pi - theta > 1e-4)
    out = axis_sin * np.where(common, theta / np.where(common, np.sin(theta), 1.0), 1.0)[:, None]
    for i in np.flatnonzero(~common):
        out[i] = matrix_to_rodrigues(R[i])
    return out


def cross_matrices(v: np.ndarray) -> np.ndarray:
    """The (n, 3, 3) cross-product matrices [v]x of (n, 3) vectors."""
    out = np.zeros((len(v), 3, 3))
    out[:, 0, 1] = -v[:, 2]
    out[:, 0, 2] = v[:, 1]
    out[:, 1, 0] = v[:, 2]
    out[:, 1, 2] = -v[:, 0]
    out[:, 2, 0] = -v[:, 1]
    out[:, 2, 1] = v[:, 0]
    return out


def rodrigues_batch(rvecs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation matrices and the Gallego-Yezzi factor M for (n, 3) Rodrigues vectors.

    d(R X)/d(rvec) = -R [X]x M, with M = (v v^T + (R^T - I)[v]x) / |v|^2 (M = I at v = 0).
    Returns R: (n, 3, 3), M: (n, 3, 3).
    """
    theta2 = np.einsum("ni,ni->n", rvecs, rvecs)
    theta = np.sqrt(theta2)
    small = theta < 1e-8
    k = rvecs / np.where(small, 1.0, theta)[:, None]
    Kx = cross_matrices(k)
    Vx = cross_matrices(rvecs)
    s = np.sin(theta)[:, None, None]
    c = (1.0 - np.cos(theta))[:, None, None]
    R = np.eye(3) + s * Kx + c * (Kx @ Kx)
    R[small] = np.eye(3) + Vx[small]
    M = rvecs[:, :, None] * rvecs[:, None, :] + (np.transpose(R, (0, 2, 1)) - np.eye(3)) @ Vx
    M = M / np.where(small, 1.0, theta2)[:, None, None]
    M[small] = np.eye(3)
    return R, M
