"""Zhang's closed form on exact synthetic homographies: it must recover K exactly."""
import numpy as np
import pytest

from zhang_calib.core.solve import closed_form
from zhang_calib.core.errors import DegenerateGeometryError, NotEnoughDataError
from zhang_calib.core.rotation import rodrigues_to_matrix

K_TRUE = np.array([[1250.0, 1.09083, 255.0], [0.0, 900.0, 255.0], [0.0, 0.0, 1.0]])
K_NO_SKEW = np.array([[1250.0, 0.0, 250.0], [0.0, 900.0, 260.0], [0.0, 0.0, 1.0]])
ROTATIONS = [np.radians([20.0, 0, 0]), np.radians([0, 20.0, 0]), np.radians([-30.0, -30.0, -15.0]) / np.sqrt(5)]
T = np.array([-0.09, -0.125, 0.5])


def homography(K, rvec, t=T):
    R = rodrigues_to_matrix(rvec)
    return K @ np.column_stack([R[:, 0], R[:, 1], t])


def test_three_views_give_all_five_intrinsics():
    H = [homography(K_TRUE, r) for r in ROTATIONS]
    K, _ = closed_form.intrinsics(H, (512, 512))
    assert np.abs(K - K_TRUE).max() < 1e-6


def test_invariant_to_homography_scale_sign_and_view_order():
    H = [homography(K_TRUE, r) * s for r, s in zip(ROTATIONS, (3.0, -0.01, 1e4))]
    K, _ = closed_form.intrinsics(H[::-1], (512, 512))
    assert np.abs(K - K_TRUE).max() < 1e-6


def test_two_views_with_the_zero_skew_row():
    H = [homography(K_NO_SKEW, r) for r in ROTATIONS[:2]]
    K, _ = closed_form.intrinsics(H, (512, 512), zero_skew=True)
    assert np.abs(K - K_NO_SKEW).max() < 1e-6


def test_one_view_with_known_principal_point_gives_both_focal_lengths():
    K_centre = K_NO_SKEW.copy()
    K_centre[:2, 2] = [255.5, 255.5]
    H = [homography(K_centre, ROTATIONS[2])]
    K, _ = closed_form.intrinsics(H, (512, 512), zero_skew=True, principal_point=np.array([255.5, 255.5]))
    assert np.abs(K - K_centre).max() < 1e-6


def test_two_views_are_not_enough_for_five_unknowns():
    H = [homography(K_TRUE, r) for r in ROTATIONS[:2]]
    with pytest.raises(NotEnoughDataError, match="needs 5"):
        closed_form.intrinsics(H, (512, 512))


def test_parallel_boards_are_degenerate():
    # Pure translation: the same rotation at three positions gives one conic constraint pair, thrice.
    H = [homography(K_TRUE, ROTATIONS[0], T + d) for d in ([0, 0, 0], [0.05, 0, 0.1], [0, 0.05, 0.3])]
    with pytest.raises(DegenerateGeometryError, match="parallel"):
        closed_form.intrinsics(H, (512, 512))


def test_extrinsics_recover_the_pose_in_front_of_the_camera():
    H = np.array([-homography(K_TRUE, r) for r in ROTATIONS])  # sign flipped: t_z must still come out > 0
    poses = closed_form.extrinsics(K_TRUE, H)
    for pose, r in zip(poses, ROTATIONS):
        assert np.abs(pose[:3] - r).max() < 1e-9
        assert np.abs(pose[3:] - T).max() < 1e-9


def test_homographies_of_views_of_four_points_are_exact():
    """Four points (eight equations for nine entries) fix a homography: its null vector must come out
    even when every view has only four points, where an SVD that forms only as many right singular
    vectors as there are rows never forms it."""
    from zhang_calib.core.solve.homography import estimate_batch

    rng = np.random.default_rng(0)
    H = np.array([[1200.0, 100.0, 30.0], [50.0, 900.0, 20.0], [0.1, 0.2, 1.0]])
    for m in (4, 5, 54):
        board = rng.uniform(0, 0.2, size=(3, m, 2))
        projected = np.concatenate([board, np.ones((3, m, 1))], axis=-1) @ H.T
        found = estimate_batch(board, projected[..., :2] / projected[..., 2:], np.ones((3, m), bool), ["a", "b", "c"])
        assert np.allclose(found, H / H[2, 2], rtol=1e-6, atol=1e-5), m
