"""Blender's own camera solver, with the lens fixed by Set Clip Camera, recovers a synthetic shot.

A 24-frame clip of blank frames gets 60 tracks: 3D points projected through the calibrated camera
(OpenCV, with distortion) along a known path (a 2 m dolly with a pan). Set Clip Camera writes the
lens and turns refinement off; Blender solves. The solve is up to a similarity (scale, rotation,
origin), so camera centres are compared after a least-squares similarity fit (Umeyama), and
rotations by the angle between each frame and the first. With exact tracks and the exact lens, the
solve's error is only libmv's convergence: 1e-3 of the path length and 0.05 degrees leave room.
"""
from __future__ import annotations

import bpy
import cv2
import numpy as np
import pytest

from zhang_calib.blender.clip_ops import set_clip_camera
from zhang_calib.exchange.opencv_files import calibration_from_intrinsics

W, H, FRAMES = 640, 480, 24
K = np.array([[532.8, 0.0, 342.5], [0.0, 532.9, 233.9], [0.0, 0.0, 1.0]])
DIST = {"k1": -0.2811, "k2": 0.0732, "p1": 0.00113, "p2": -0.000185, "k3": 0.0152}
D = np.array([DIST[n] for n in ("k1", "k2", "p1", "p2", "k3")])


def umeyama(src, dst):
    """Scale s, rotation R, translation t minimising |dst - (s R src + t)|^2 (Umeyama 1991)."""
    mu_s, mu_d = src.mean(0), dst.mean(0)
    a, b = src - mu_s, dst - mu_d
    U, S, Vt = np.linalg.svd(b.T @ a / len(src))
    E = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    R = U @ E @ Vt
    s = np.trace(np.diag(S) @ E) / (a * a).sum(1).mean()
    return s, R, mu_d - s * R @ mu_s


def angle_deg(R):
    return np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1)))


def test_solver_with_fixed_intrinsics_recovers_the_camera_path(addon, tmp_path):
    for f in range(1, FRAMES + 1):
        cv2.imwrite(str(tmp_path / f"plate{f:04d}.png"), np.full((H, W, 3), 100, np.uint8))
    clip = bpy.data.movieclips.load(str(tmp_path / "plate0001.png"))
    assert clip.frame_duration == FRAMES
    set_clip_camera(clip, calibration_from_intrinsics(K, (W, H), "brown", DIST), 36.0)

    X = np.random.default_rng(0).uniform([-2, -1.5, 4], [2, 1.5, 8], (60, 3))
    tracks = [clip.tracking.tracks.new(name=f"p{i}", frame=1) for i in range(len(X))]
    truth_R, truth_C = [], []
    for f in range(1, FRAMES + 1):
        a = (f - 1) / (FRAMES - 1)
        rvec, tvec = np.array([0.0, 0.15 * (a - 0.5), 0.02 * a]), np.array([-1.0 + 2.0 * a, 0.1 * a, 0.0])
        R = cv2.Rodrigues(rvec)[0]
        truth_R.append(R)
        truth_C.append(-R.T @ tvec)
        uv = cv2.projectPoints(X, rvec, tvec, K, D)[0].reshape(-1, 2)
        for track, (u, v) in zip(tracks, uv):
            marker = track.markers.find_frame(f) or track.markers.insert_frame(f)
            marker.co = ((u + 0.5) / W, 1 - (v + 0.5) / H)  # normalised, from the bottom-left corner

    obj = clip.tracking.objects.active
    obj.keyframe_a, obj.keyframe_b = 1, FRAMES
    clip.tracking.settings.use_keyframe_selection = False
    window = bpy.context.window
    area = window.screen.areas[0]
    area.type = "CLIP_EDITOR"
    area.spaces.active.clip = clip
    region = next(r for r in area.regions if r.type == "WINDOW")
    with bpy.context.temp_override(window=window, area=area, region=region, space_data=area.spaces.active):
        assert bpy.ops.clip.solve_camera() == {"FINISHED"}
    rec = obj.reconstruction
    assert rec.is_valid and len(rec.cameras) == FRAMES
    assert rec.average_error < 0.01  # px; the tracks are exact

    cams = sorted(rec.cameras, key=lambda c: c.frame)
    solved_C = np.array([np.array(c.matrix)[:3, 3] for c in cams])
    solved_R = [np.array(c.matrix)[:3, :3] for c in cams]
    s, R_align, t_align = umeyama(np.array(truth_C), solved_C)
    fitted = (s * (R_align @ np.array(truth_C).T)).T + t_align
    path = np.linalg.norm(solved_C[-1] - solved_C[0])
    assert np.abs(fitted - solved_C).max() < 1e-3 * path
    for f in range(1, FRAMES):
        truth_angle = angle_deg(truth_R[f] @ truth_R[0].T)
        solved_angle = angle_deg(solved_R[f].T @ solved_R[0])
        assert solved_angle == pytest.approx(truth_angle, abs=0.05)
