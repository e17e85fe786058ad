"""The rig solve (core/solve/rig.py) on seeded synthetic rigs (core/rig/synthetic.py).

Tolerances come from the injected noise: each relative pose within 4 of its own reported standard
deviations of the truth (a 4-sigma miss happens once in 16,000 draws per component), the joint RMS
near sqrt(2) times the noise (the RMS counts both coordinates), and the Jacobians against central
differences to 1e-6 relative.
"""
import numpy as np
import pytest

from zhang_calib.core.errors import DegenerateGeometryError, InputError
from zhang_calib.core.lens.camera_model import global_vector
from zhang_calib.core.lens.distortion import FULL_ORDER
from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.rig.record import pose_matrix
from zhang_calib.core.rig.synthetic import TrueCamera, fisheye, pinhole, relative_error, rig_scene
from zhang_calib.core.rotation import matrix_to_rodrigues
from zhang_calib.core.solve import rig as rig_solve
from zhang_calib.core.solve.calibrate import calibrate
from zhang_calib.core.solve.rig import calibrate_rig
from zhang_calib.core.types import Board, Observations, View
from zhang_calib.exchange.stereo import stereo_pair

NOISE = 0.3
BROWN = CalibrationOptions(model="brown")


def stereo_cameras(right_size=(1280, 960), right_f=1000.0):
    return [pinhole("left"), pinhole("right", image_size=right_size, f=right_f, rvec=(0.01, -0.05, 0.004),
                                     tvec=(-0.12, 0.001, 0.002))]


def yaw_camera(make, name, yaw_deg, x, **kwargs):
    """A camera turned by `yaw_deg` about the vertical, its centre at (x, 0, 0) in the reference frame."""
    yaw = np.radians(yaw_deg)
    R = np.array([[np.cos(yaw), 0, np.sin(yaw)], [0, 1, 0], [-np.sin(yaw), 0, np.cos(yaw)]])
    return make(name, rvec=matrix_to_rodrigues(R), tvec=-R @ np.array([x, 0.0, 0.0]), **kwargs)


def assert_within_sigma(rig, truth, sigmas=4.0):
    for camera, true in zip(rig.cameras[1:], truth[1:]):
        error = np.concatenate([camera.rvec - true.rvec, camera.tvec - true.tvec])
        assert np.all(np.abs(error) < sigmas * camera.pose_std), (camera.name, error / camera.pose_std)


@pytest.fixture(scope="module")
def stereo():
    truth = stereo_cameras()
    cameras, instants = rig_scene(truth, 20, np.random.default_rng(21), noise_px=NOISE, pitch=0.04,
                                  distance_m=(0.6, 1.2))
    return truth, cameras, instants, calibrate_rig(cameras, BROWN)


def test_a_stereo_pair_is_found_within_its_standard_deviations(stereo):
    truth, _, _, rig = stereo
    assert_within_sigma(rig, truth)
    assert rig.rms_px == pytest.approx(np.sqrt(2) * NOISE, rel=0.1)
    right = rig.cameras[1]
    assert 1000 * right.baseline_m == pytest.approx(1000 * np.linalg.norm(truth[1].tvec), abs=4 * 1000 * right.baseline_std_m)
    for camera, true in zip(rig.cameras, truth):
        cal = camera.calibration
        for name, value in (("fx", true.K[0, 0]), ("fy", true.K[1, 1]), ("cx", true.K[0, 2]), ("cy", true.K[1, 2])):
            assert abs(getattr(cal, name) - value) < 4 * cal.std[name], (camera.name, name)


def test_each_camera_keeps_a_complete_calibration_of_its_own(stereo):
    truth, cameras, instants, rig = stereo
    for camera, (name, obs) in zip(rig.cameras, cameras):
        cal = camera.calibration
        assert [v.name for v in cal.views] == [v.name for v in obs.views]
        assert {"coverage", "trusted", "projection_std_px", "covariance"} <= set(cal.quality)
        # Its views' poses are the rig's: T_cam_board = T_cam_ref T_ref_board, and they project the
        # board where the residuals say (observed = projected + residual).
        by_view = {i.views[camera.name]: i for i in rig.instants if camera.name in i.views}
        for view in cal.views:
            instant = by_view[view.name]
            T = pose_matrix(camera.rvec, camera.tvec) @ pose_matrix(instant.rvec, instant.tvec)
            assert np.allclose(pose_matrix(view.rvec, view.tvec), T, atol=1e-12)
            assert view.pose_std is not None and np.all(view.pose_std > 0)
        observed = {v.name: v.image_points for v in obs.views}
        from zhang_calib.core.lens.distortion import full_vector
        from zhang_calib.core.lens.projection import project

        view = cal.views[3]
        uv = project(cal.K, full_vector(cal.model, cal.distortion), view.rvec, view.tvec,
                     cal.board.object_points[view.point_ids], model=cal.model)
        assert np.allclose(uv + view.residuals, observed[view.name], atol=1e-9)


def test_the_epipolar_error_of_a_pair_is_the_noise(stereo):
    *_, rig = stereo
    (row,) = rig.epipolar
    assert row["cameras"] == ["left", "right"] and row["instants"] == 20
    # A corner's ray misses its partner's epipolar plane by the noise of both: sqrt(2) x 0.3 px per
    # coordinate, of which the part across the epipolar line counts.
    assert 0.25 < row["rms_px"] < 0.5


def test_jacobians_match_central_differences(stereo):
    truth, cameras, instants, rig = stereo
    singles = [c.calibration for c in rig.cameras]
    members = [rig_solve._member(name, obs, cal, BROWN) for (name, obs), cal in zip(cameras, singles)]
    for k, m in enumerate(members):
        index = {v.name: i for i, v in enumerate(m.single.views)}
        rig_solve._stack_views(m, index, {v.name: i for i, v in enumerate(m.single.views)})
        m.offset, m.q = 0, m.p + (6 if k else 0)
    inst = np.array([np.concatenate([i.rvec, i.tvec]) for i in rig.instants])
    m = members[1]
    K = np.array([[1000.3, 0.0, 647.0], [0.0, 1002.1, 476.0], [0.0, 0.0, 1.0]])
    g = m.param.globals(m.param.free_values(global_vector(K, [-0.1, 0.05, 1e-4, 0, 0, 0])))
    rig_pose = np.concatenate([rig.cameras[1].rvec, rig.cameras[1].tvec])
    r, J_g, J_inst = rig_solve._terms(m, g, rig_pose, inst)

    def residual(c, pose, poses):
        r = rig_solve._residuals(m, m.param.globals(c), pose, poses) * m.sqrt_w[:, None]
        n, per = m.pts.n_views, m.pts.per_view
        return np.transpose(r.reshape(n, per, 2), (0, 2, 1)).reshape(n, 2 * per)

    c = m.param.free_values(g)
    numeric = []
    for j in range(m.p + 6):
        h = 1e-6 * max(1.0, abs(c[j] if j < m.p else rig_pose[j - m.p]))
        cu, cd, pu, pd = c.copy(), c.copy(), rig_pose.copy(), rig_pose.copy()
        if j < m.p:
            cu[j] += h
            cd[j] -= h
        else:
            pu[j - m.p] += h
            pd[j - m.p] -= h
        numeric.append((residual(cu, pu, inst) - residual(cd, pd, inst)) / (2 * h))
    numeric = np.stack(numeric, axis=-1)
    assert np.allclose(J_g, numeric, rtol=1e-5, atol=1e-5 * np.abs(numeric).max())
    view = 2
    instant = m.instant[view]
    numeric = []
    for j in range(6):
        up, down = inst.copy(), inst.copy()
        up[instant, j] += 1e-7
        down[instant, j] -= 1e-7
        numeric.append(((residual(c, rig_pose, up) - residual(c, rig_pose, down)) / 2e-7)[view])
    numeric = np.stack(numeric, axis=-1)
    assert np.allclose(J_inst[view], numeric, rtol=1e-5, atol=1e-5 * np.abs(numeric).max())


def test_a_camera_that_shares_views_with_only_one_other_is_chained_through_it():
    # Three cameras turned 0, 35 and 70 degrees: the first and the last never see the board together.
    truth = [pinhole("a", f=800), yaw_camera(pinhole, "b", -35, 0.25, f=800), yaw_camera(pinhole, "c", -70, 0.5, f=800)]
    cameras, _ = rig_scene(truth, 36, np.random.default_rng(5), noise_px=NOISE, pitch=0.06, distance_m=(1.2, 2.0),
                           spread=0.4)
    rig = calibrate_rig(cameras, BROWN)
    seen = [set(i.views) for i in rig.instants]
    assert not any({"a", "c"} <= s for s in seen) and any({"a", "b"} <= s for s in seen)
    assert_within_sigma(rig, truth)
    assert {tuple(r["cameras"]) for r in rig.epipolar} == {("a", "b"), ("b", "c")}


@pytest.mark.slow
def test_a_fisheye_and_pinhole_ring_of_four_with_mixed_resolutions():
    truth = [pinhole("cam0", f=800), yaw_camera(pinhole, "cam1", -25, 0.25, image_size=(960, 720), f=600),
             yaw_camera(fisheye, "cam2", -50, 0.5, fov_deg=170), yaw_camera(pinhole, "cam3", -75, 0.75, f=800)]
    cameras, _ = rig_scene(truth, 40, np.random.default_rng(3), noise_px=NOISE, pitch=0.06, distance_m=(1.2, 2.2),
                           spread=0.4)
    options = [BROWN, BROWN, CalibrationOptions(model="fisheye"), BROWN]
    rig = calibrate_rig(cameras, options)
    assert [c.calibration.model for c in rig.cameras] == ["brown", "brown", "fisheye", "brown"]
    assert rig.cameras[1].calibration.image_size == (960, 720)
    assert_within_sigma(rig, truth)
    assert rig.warnings == []


def test_a_fisheye_pair_converges_without_a_guess():
    truth = [fisheye("left", fov_deg=190), fisheye("right", fov_deg=190, rvec=(0.0, -0.1, 0.0), tvec=(-0.1, 0.0, 0.0))]
    cameras, _ = rig_scene(truth, 16, np.random.default_rng(8), noise_px=NOISE, pitch=0.04, distance_m=(0.3, 0.7),
                           spread=0.8)
    rig = calibrate_rig(cameras, CalibrationOptions(model="fisheye"))
    assert_within_sigma(rig, truth)
    for camera, true in zip(rig.cameras, truth):
        assert abs(camera.calibration.fx - true.K[0, 0]) < 4 * camera.calibration.std["fx"]


def anamorphic_camera(name, squeeze=1.5, rvec=(0.0, 0.0, 0.0), tvec=(0.0, 0.0, 0.0)):
    """A 1920 x 1080 camera with 3DE's anamorphic lens: fx = fy / squeeze, a squeezed barrel."""
    K = np.array([[1100.0 / squeeze, 0.0, 964.5], [0.0, 1100.0, 536.5], [0.0, 0.0, 1.0]])
    full = np.zeros(len(FULL_ORDER))
    for slot, value in (("cx02", -0.05), ("cy02", -0.07), ("cx22", 0.01), ("cy22", 0.02), ("squeeze", squeeze)):
        full[FULL_ORDER.index(slot)] = value
    return TrueCamera(name, "anamorphic4", (1920, 1080), K, full, np.array(rvec, float), np.array(tvec, float))


def test_an_anamorphic_pair_keeps_fx_at_fy_over_the_squeeze():
    truth = [anamorphic_camera("left"), anamorphic_camera("right", rvec=(0.0, 0.05, 0.0), tvec=(-0.1, 0.0, 0.0))]
    cameras, _ = rig_scene(truth, 20, np.random.default_rng(3), noise_px=NOISE)
    rig = calibrate_rig(cameras, CalibrationOptions(model="anamorphic4"))
    assert_within_sigma(rig, truth)
    for camera, true in zip(rig.cameras, truth):
        cal = camera.calibration
        assert cal.model == "anamorphic4"
        assert cal.fy / cal.fx == pytest.approx(cal.distortion["squeeze"], rel=1e-12)
        assert abs(cal.distortion["squeeze"] - 1.5) < 4 * cal.std["squeeze"]
        assert abs(cal.fx - true.K[0, 0]) < 4 * cal.std["fx"] and abs(cal.fy - true.K[1, 1]) < 4 * cal.std["fy"]
    with pytest.raises(InputError, match=r"^camera left's 'anamorphic4' lens has no OpenCV model"):
        stereo_pair(rig)
    held = calibrate_rig(cameras, CalibrationOptions(model="anamorphic4", fixed={"squeeze": 1.5}))
    for camera in held.cameras:
        cal = camera.calibration
        assert cal.distortion["squeeze"] == 1.5 and cal.fy / cal.fx == pytest.approx(1.5, rel=1e-12)
        assert "squeeze" not in cal.std and cal.std["fx"] == pytest.approx(cal.std["fy"] / 1.5, rel=1e-9)


def test_a_board_labelled_turned_in_one_camera_is_split_off_with_a_warning(stereo):
    truth, cameras, _, _ = stereo
    (left, left_obs), (right, right_obs) = cameras
    # A symmetric board read from its other end in the right camera's 5th view: the ids run backwards.
    views = list(right_obs.views)
    n = len(right_obs.board.object_points)
    views[4] = View(views[4].name, views[4].image_points, (n - 1) - views[4].point_ids)
    board = right_obs.board.object_points
    # The board must be symmetric for the flip to be a consistent labelling: a 180 degree turn about its centre.
    assert np.allclose(board[::-1] - board.mean(0), -(board - board.mean(0)))
    flipped = [(left, left_obs), (right, Observations(right_obs.image_size, right_obs.board, views))]
    rig = calibrate_rig(flipped, BROWN)
    assert any("disagree about where the board was: 05 (180.0 deg)" in w for w in rig.warnings), rig.warnings
    assert {"05/left", "05/right"} <= {i.name for i in rig.instants}
    assert_within_sigma(rig, truth)


def test_refusals_say_what_is_wrong(stereo):
    truth, cameras, _, _ = stereo
    (left, left_obs), (right, right_obs) = cameras
    with pytest.raises(InputError, match="a rig needs two cameras or more"):
        calibrate_rig(cameras[:1])
    with pytest.raises(InputError, match="two cameras are called 'left'"):
        calibrate_rig([(left, left_obs), (left, right_obs)])
    other = Observations(right_obs.image_size, Board(right_obs.board.object_points * 2), right_obs.views)
    with pytest.raises(InputError, match="camera right saw another board than left"):
        calibrate_rig([(left, left_obs), (right, other)])
    renamed = Observations(right_obs.image_size, right_obs.board,
                           [View(v.name.replace("right_", "right_1"), v.image_points, v.point_ids) for v in right_obs.views])
    with pytest.raises(InputError, match="camera right shares no instant with left"):
        calibrate_rig([(left, left_obs), (right, renamed)], BROWN)
    with pytest.raises(InputError, match="2 sets of options for 3 cameras"):
        calibrate_rig(cameras + [("third", right_obs)], [BROWN, BROWN])


def test_one_shared_instant_ties_a_camera_but_says_how_little(stereo):
    truth, cameras, _, _ = stereo
    (left, left_obs), (right, right_obs) = cameras
    # Only the right camera's first view has a partner; its others are of instants the left did not see.
    views = [right_obs.views[0]] + [View(v.name.replace("right_", "right_9"), v.image_points, v.point_ids)
                                    for v in right_obs.views[1:]]
    rig = calibrate_rig([(left, left_obs), (right, Observations(right_obs.image_size, right_obs.board, views))], BROWN)
    assert any("saw the board together at only 1 instant(s)" in w for w in rig.warnings)
    assert rig.epipolar[0]["instants"] == 1


def test_parallel_boards_are_refused_by_the_joint_solve_too(stereo, monkeypatch):
    monkeypatch.setattr(rig_solve, "SINGULAR", 2.0)  # every matrix looks singular: the refusal's wording
    truth, cameras, _, rig = stereo
    with pytest.raises(DegenerateGeometryError, match="the rig's views do not determine"):
        calibrate_rig(cameras, BROWN, singles=[c.calibration for c in rig.cameras])


def test_relative_error_helper_measures_angles_and_distances():
    camera = pinhole("x", rvec=(0.0, 0.1, 0.0), tvec=(0.1, 0.0, 0.0))
    angle, distance = relative_error(np.array([0.0, 0.1 + np.radians(0.5), 0.0]), np.array([0.1, 0.002, 0.0]), camera)
    assert angle == pytest.approx(0.5) and distance == pytest.approx(0.002)


# ---- wrong corners, judged in the joint solve ----------------------------------------------------

REJECT = CalibrationOptions(model="brown", outlier_sigma=4.0)


@pytest.fixture(scope="module")
def corrupted(stereo):
    """The stereo views with one corner moved 5 to 20 px in 4 views of each camera, and those corners."""
    _, cameras, _, _ = stereo
    rng = np.random.default_rng(7)
    moved, wrong = [], set()
    for name, obs in cameras:
        views = list(obs.views)
        for j in rng.choice(len(views), 4, replace=False):
            view, i = views[j], int(rng.integers(len(views[j].point_ids)))
            angle = rng.uniform(0, 2 * np.pi)
            image = view.image_points.copy()
            image[i] += rng.uniform(5, 20) * np.array([np.cos(angle), np.sin(angle)])
            views[j] = View(view.name, image, view.point_ids)
            wrong.add((name, view.name, int(view.point_ids[i])))
        moved.append((name, Observations(obs.image_size, obs.board, views)))
    return moved, wrong


def dropped(rig):
    return {(camera.name, view, int(i)) for camera in rig.cameras for view, i in camera.calibration.rejected}


def test_the_joint_solve_drops_wrong_corners_its_cameras_kept(stereo, corrupted):
    truth, *_ = stereo
    cameras, wrong = corrupted
    # The cameras solved alone without rejection keep every wrong corner: only the rig's pass drops them.
    singles = [calibrate(obs, BROWN) for _, obs in cameras]
    assert not any(cal.rejected for cal in singles)
    rig = calibrate_rig(cameras, REJECT, singles=singles)
    assert dropped(rig) == wrong
    for camera in rig.cameras:
        assert camera.calibration.quality["outliers"]["dropped"] == 4
        assert any("in the rig's joint solve were dropped as wrong corners" in w for w in camera.calibration.warnings)
    assert_within_sigma(rig, truth)
    right = rig.cameras[1]
    assert abs(right.baseline_m - np.linalg.norm(truth[1].tvec)) < right.baseline_std_m
    assert rig.rms_px == pytest.approx(np.sqrt(2) * NOISE, rel=0.1)


def test_rejection_asked_drops_every_wrong_corner_of_the_rig(stereo, corrupted):
    truth, *_ = stereo
    cameras, wrong = corrupted
    rig = calibrate_rig(cameras, REJECT)
    assert wrong <= dropped(rig)
    assert_within_sigma(rig, truth)


def test_without_wrong_corners_the_joint_solve_drops_nothing(stereo):
    truth, cameras, _, _ = stereo
    rig = calibrate_rig(cameras, REJECT)
    assert dropped(rig) == set()
    assert_within_sigma(rig, truth)


def test_without_rejection_the_joint_solve_only_names_wrong_corners(corrupted):
    cameras, wrong = corrupted
    rig = calibrate_rig(cameras, BROWN)
    assert dropped(rig) == set()
    named = {(camera.name, view, i) for camera in rig.cameras
             for view, ids in camera.calibration.quality["outliers"]["suspected"].items() for i in ids}
    assert wrong <= named
