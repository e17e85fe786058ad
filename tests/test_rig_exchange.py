"""Every rig export read back by the other side's code: OpenCV's stereo file by cv2.FileStorage and used
by cv2.undistortPoints / cv2.initUndistortRectifyMap (and their cv2.fisheye twins), the COLMAP rig by
pycolmap, the Nuke rig by a reader that follows the .nk stack rules and projects with Nuke's camera
formula (Foundry's documentation; tests/test_exchange_nuke.py uses the same formula for one camera).
"""
import json
import re

import cv2
import numpy as np
import pycolmap
import pytest

from test_exchange_nuke import nuke_projection
from zhang_calib.core.errors import InputError
from zhang_calib.core.lens.distortion import full_vector
from zhang_calib.core.lens.projection import project
from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.rig.record import pose_matrix
from zhang_calib.core.rig.rig_file import load_rig, rig_from_json, rig_to_json, save_rig
from zhang_calib.core.rig.synthetic import fisheye, pinhole, rig_scene
from zhang_calib.core.solve.rig import calibrate_rig
from zhang_calib.core.tools.nuke import R_NUKE_BOARD
from zhang_calib.core.tools.rectify import rectify_pixels, rectify_stmap
from zhang_calib.core.tools.stmap import pixels_from_st
from zhang_calib.exchange.colmap_rig import write_colmap_rig
from zhang_calib.exchange.nuke_rig import AXIS_NAME, nuke_matrix, nuke_rig_script
from zhang_calib.exchange.rig_formats import RigExportOptions, save_rig_as
from zhang_calib.exchange.stereo import stereo_pair, write_opencv_stereo, write_rectify_maps


@pytest.fixture(scope="module")
def pinhole_rig():
    small = {"image_size": (640, 480), "f": 500.0}
    truth = [pinhole("left", **small), pinhole("right", rvec=(0.01, -0.05, 0.004), tvec=(-0.12, 0.001, 0.002), **small)]
    cameras, _ = rig_scene(truth, 14, np.random.default_rng(4), noise_px=0.3, pitch=0.04, distance_m=(0.6, 1.2))
    return calibrate_rig(cameras, CalibrationOptions(model="brown"))


@pytest.fixture(scope="module")
def fisheye_rig():
    small = {"image_size": (800, 600), "fov_deg": 170.0}
    truth = [fisheye("left", **small), fisheye("right", rvec=(0.0, -0.08, 0.0), tvec=(-0.1, 0, 0), **small)]
    cameras, _ = rig_scene(truth, 12, np.random.default_rng(6), noise_px=0.3, pitch=0.04, distance_m=(0.3, 0.7),
                           spread=0.6)
    return calibrate_rig(cameras, CalibrationOptions(model="fisheye"))


def read_storage(path):
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    assert fs.isOpened()
    out = {key: fs.getNode(key).mat() for key in ("M1", "D1", "M2", "D2", "R", "T", "E", "F", "R1", "R2", "P1", "P2", "Q")}
    out["size"] = (int(fs.getNode("image_width").real()), int(fs.getNode("image_height").real()))
    out["pair"] = fs.getNode("zhang_calib_pair").string()
    out["model"] = fs.getNode("distortion_model").string()
    fs.release()
    return out


def corners(rig, name):
    """{view name: observed pixels} of a camera, from its calibration (projected + residual)."""
    cal = rig.camera(name).calibration
    full = full_vector(cal.model, cal.distortion)
    return {v.name: project(cal.K, full, v.rvec, v.tvec, cal.board.object_points[v.point_ids], model=cal.model)
            + v.residuals for v in cal.views}


def shared_pairs(rig):
    left, right = corners(rig, "left"), corners(rig, "right")
    for instant in rig.instants:
        if {"left", "right"} <= set(instant.views):
            yield left[instant.views["left"]], right[instant.views["right"]]


@pytest.mark.parametrize("suffix", [".yaml", ".xml", ".json"])
def test_opencv_reads_the_stereo_file_and_its_rectified_rows_agree(tmp_path, pinhole_rig, suffix):
    path = tmp_path / f"stereo{suffix}"
    write_opencv_stereo(pinhole_rig, path)
    got = read_storage(path)
    right = pinhole_rig.camera("right")
    assert got["pair"] == "left,right" and got["model"] == "plumb_bob" and got["size"] == (640, 480)
    assert np.allclose(got["R"], pose_matrix(right.rvec, right.tvec)[:3, :3], atol=1e-15)
    assert np.allclose(got["T"].ravel(), right.tvec, atol=1e-15)
    assert np.allclose(got["M2"], right.calibration.K)
    # OpenCV's own undistortion of the observed corners: x2^T F x1 = 0 (undistorted pixels), and after
    # rectification by R1 P1 / R2 P2 a corner lies on the same row in both images.
    vertical, epipolar = [], []
    for ua, ub in shared_pairs(pinhole_rig):
        xa = cv2.undistortPoints(ua.reshape(-1, 1, 2), got["M1"], got["D1"], P=got["M1"]).reshape(-1, 2)
        xb = cv2.undistortPoints(ub.reshape(-1, 1, 2), got["M2"], got["D2"], P=got["M2"]).reshape(-1, 2)
        lines = np.column_stack([xa, np.ones(len(xa))]) @ got["F"].T
        epipolar += list(np.einsum("ij,ij->i", np.column_stack([xb, np.ones(len(xb))]), lines)
                         / np.hypot(lines[:, 0], lines[:, 1]))
        ra = cv2.undistortPoints(ua.reshape(-1, 1, 2), got["M1"], got["D1"], R=got["R1"], P=got["P1"]).reshape(-1, 2)
        rb = cv2.undistortPoints(ub.reshape(-1, 1, 2), got["M2"], got["D2"], R=got["R2"], P=got["P2"]).reshape(-1, 2)
        vertical += list(ra[:, 1] - rb[:, 1])
    # 0.3 px of noise per coordinate in each image: the differences spread by about 0.42 px.
    assert np.sqrt(np.mean(np.square(epipolar))) < 0.6
    assert np.sqrt(np.mean(np.square(vertical))) < 0.6
    # The rectification is stereoRectify's on the file's own values.
    R1, R2, P1, P2, Q, _, _ = cv2.stereoRectify(got["M1"], got["D1"], got["M2"], got["D2"], got["size"], got["R"],
                                                got["T"], flags=cv2.CALIB_ZERO_DISPARITY)
    for key, value in (("R1", R1), ("R2", R2), ("P1", P1), ("P2", P2), ("Q", Q)):
        assert np.allclose(got[key], value, atol=1e-9)


def test_the_fisheye_pair_is_cv2_fisheyes_own_model(tmp_path, fisheye_rig):
    write_opencv_stereo(fisheye_rig, tmp_path / "fisheye.yaml")
    got = read_storage(tmp_path / "fisheye.yaml")
    assert got["model"] == "fisheye" and got["D1"].shape == (4, 1)
    cal = fisheye_rig.camera("left").calibration
    view = cal.views[0]
    X = np.column_stack([cal.board.object_points, np.zeros(len(cal.board.object_points))]).reshape(-1, 1, 3)
    theirs, _ = cv2.fisheye.projectPoints(X, view.rvec.reshape(3, 1), view.tvec.reshape(3, 1), got["M1"], got["D1"])
    ours = project(cal.K, full_vector(cal.model, cal.distortion), view.rvec, view.tvec, cal.board.object_points,
                   model="fisheye")
    assert np.abs(theirs.reshape(-1, 2) - ours).max() < 1e-6
    vertical = []
    for ua, ub in shared_pairs(fisheye_rig):
        ra = cv2.fisheye.undistortPoints(ua.reshape(-1, 1, 2), got["M1"], got["D1"], R=got["R1"], P=got["P1"])
        rb = cv2.fisheye.undistortPoints(ub.reshape(-1, 1, 2), got["M2"], got["D2"], R=got["R2"], P=got["P2"])
        vertical += list((ra - rb).reshape(-1, 2)[:, 1] / got["P1"][0, 0])  # tan-space rows
    # 0.3 px per coordinate in each camera is sqrt(2) 0.3 / f radians between the rows; 3 times that at most
    assert np.sqrt(np.mean(np.square(vertical))) < 3 * np.sqrt(2) * 0.3 / cal.fx


@pytest.mark.parametrize("which", ["pinhole", "fisheye"])
def test_the_rectification_maps_are_opencvs_lookup(tmp_path, request, which):
    rig = request.getfixturevalue(f"{which}_rig")
    pair = stereo_pair(rig)
    for camera, R_rect, P_rect in ((pair.first, pair.R1, pair.P1), (pair.second, pair.R2, pair.P2)):
        cal = camera.calibration
        D = pair.D1 if camera is pair.first else pair.D2
        init = cv2.fisheye.initUndistortRectifyMap if which == "fisheye" else cv2.initUndistortRectifyMap
        mx, my = init(cal.K, D, R_rect, P_rect, pair.image_size, cv2.CV_32FC1)
        mx, my = mx[::7, ::7], my[::7, ::7]  # every 7th pixel: the map is the same function everywhere
        w, h = pair.image_size
        grid = np.stack(np.meshgrid(np.arange(0, w, 7.0), np.arange(0, h, 7.0)), axis=-1)
        ours, ok = rectify_pixels(cal, R_rect, P_rect, grid)
        inside = ok & (mx > 0) & (my > 0)
        assert inside.mean() > 0.5
        # OpenCV's float32 map at 800 px: a few thousandths of a pixel
        assert np.abs(ours[..., 0] - mx)[inside].max() < 0.01 and np.abs(ours[..., 1] - my)[inside].max() < 0.01
        stmap = rectify_stmap(cal, R_rect, P_rect, pair.image_size)
        assert np.allclose(pixels_from_st(stmap.st, stmap.source_size)[::7, ::7][inside], ours[inside], atol=1e-3)
    written = write_rectify_maps(rig, tmp_path / "maps")
    assert [p.name for p in written] == ["left.rectify.exr", "right.rectify.exr", "stereo.yaml"]
    image = cv2.imread(str(written[0]), cv2.IMREAD_UNCHANGED)
    assert image.shape == (pair.image_size[1], pair.image_size[0], 4) and image.dtype == np.float32


def test_pycolmap_reads_the_rig_its_frames_and_its_config(tmp_path, pinhole_rig):
    write_colmap_rig(pinhole_rig, tmp_path / "sparse")
    rec = pycolmap.Reconstruction(str(tmp_path / "sparse"))
    assert (rec.num_rigs(), rec.num_cameras(), rec.num_frames()) == (1, 2, len(pinhole_rig.instants))
    colmap_rig = rec.rig(1)
    right = pinhole_rig.camera("right")
    sensor = pycolmap.sensor_t(pycolmap.SensorType.CAMERA, 2)
    assert np.allclose(colmap_rig.sensor_from_rig(sensor).matrix(), pose_matrix(right.rvec, right.tvec)[:3], atol=1e-12)
    board = pinhole_rig.reference.calibration.board.object_points
    X = np.column_stack([board, np.zeros(len(board))])
    names = {"left": 1, "right": 2}
    for frame in rec.frames.values():
        instant = pinhole_rig.instants[frame.frame_id - 1]
        assert np.allclose(frame.rig_from_world.matrix(), pose_matrix(instant.rvec, instant.tvec)[:3], atol=1e-12)
        for camera in pinhole_rig.cameras:
            if camera.name not in instant.views:
                continue
            image = rec.find_image_with_name(f"{camera.name}/{instant.views[camera.name]}")
            assert image.camera_id == names[camera.name] and image.frame_id == frame.frame_id
            # COLMAP's own chain: world -> rig (the frame) -> this camera (the rig), then its lens.
            cam_from_world = colmap_rig.sensor_from_rig(pycolmap.sensor_t(pycolmap.SensorType.CAMERA, image.camera_id)) \
                if image.camera_id != 1 else None
            X_rig = np.array([frame.rig_from_world * x for x in X])
            X_cam = X_rig if cam_from_world is None else np.array([cam_from_world * x for x in X_rig])
            theirs = np.array(rec.cameras[image.camera_id].img_from_cam(X_cam))
            cal = camera.calibration
            view = next(v for v in cal.views if v.name == instant.views[camera.name])
            ours = project(cal.K, full_vector(cal.model, cal.distortion), view.rvec, view.tvec, board, model=cal.model)
            assert np.abs(theirs - (ours + 0.5)).max() < 1e-6
    (config,) = pycolmap.read_rig_config(str(tmp_path / "sparse" / "rig_config.json"))
    ref, other = config.cameras
    assert ref.ref_sensor and ref.image_prefix == "left/" and other.image_prefix == "right/"
    assert np.allclose(other.cam_from_rig.matrix(), pose_matrix(right.rvec, right.tvec)[:3], atol=1e-12)
    assert other.camera.model.name == rec.cameras[2].model.name
    assert np.allclose(other.camera.params, rec.cameras[2].params)


def nuke_nodes(text):
    """[(class, knobs, input)] following the .nk stack: a node takes the top of the stack as its input
    (none with `inputs 0`) and goes on top; `set V [stack 0]` names the top; `push $V` pushes it again."""
    stack, names, out = [], {}, []
    for match in re.finditer(r"^(\w+) \{\n(.*?)^\}|^set (\S+) \[stack 0\]|^push \$(\S+)", text, re.S | re.M):
        cls, body, set_name, push_name = match.groups()
        if set_name:
            names[set_name] = stack[-1]
        elif push_name:
            stack.append(names[push_name])
        else:
            knobs = dict(re.findall(r"^ (\w+) (.*)$", body, re.M))
            parent = None if knobs.get("inputs") == "0" or cls == "Root" else stack.pop()
            out.append((cls, knobs, parent))
            stack.append(len(out) - 1)
    return out


def keyed(value, frame):
    curves = re.findall(r"\{curve ([^}]*)\}", value)
    return [float(dict(re.findall(r"x(\d+) (\S+)", c))[str(frame)]) for c in curves]


def constant(value):
    return [float(x) for x in value.strip("{}").split()]


def test_nuke_projects_every_rig_camera_at_every_instant_like_the_rig(pinhole_rig):
    text = nuke_rig_script(pinhole_rig)
    nodes = nuke_nodes(text)
    axis = next(i for i, (cls, knobs, _) in enumerate(nodes) if cls == "Axis2" and knobs["name"] == AXIS_NAME)
    cameras = {knobs["name"]: (knobs, parent) for cls, knobs, parent in nodes if cls == "Camera2"}
    assert set(cameras) == {"left", "right"} and all(parent == axis for _, parent in cameras.values())
    axis_knobs = nodes[axis][1]
    board = pinhole_rig.reference.calibration.board.object_points
    world = np.column_stack([board, np.zeros(len(board))]) @ R_NUKE_BOARD.T  # the board on Nuke's ground
    worst = 0.0
    for frame, instant in enumerate(pinhole_rig.instants, start=1):
        parent = nuke_matrix(keyed(axis_knobs["translate"], frame), keyed(axis_knobs["rotate"], frame))
        for camera in pinhole_rig.cameras:
            knobs, _ = cameras[camera.name]
            M = parent @ nuke_matrix(constant(knobs["translate"]), constant(knobs["rotate"]))
            from zhang_calib.core.tools.nuke import euler_zxy_degrees

            cal = camera.calibration
            w, h = cal.image_size
            pa = cal.fy / cal.fx
            theirs = nuke_projection(knobs, (w, h, pa), M[:3, 3], euler_zxy_degrees(M[:3, :3]), world)
            T = pose_matrix(camera.rvec, camera.tvec) @ pose_matrix(instant.rvec, instant.tvec)
            rvec_t = cv2.Rodrigues(T[:3, :3])[0].ravel()
            ours = project(cal.K, np.zeros(6), rvec_t, T[:3, 3], board)  # the ideal (undistorted) pixels
            worst = max(worst, np.abs(theirs - ours).max())
    assert worst < 1e-6


def test_the_rig_file_round_trips_and_every_camera_is_a_calibration(tmp_path, pinhole_rig):
    path = tmp_path / "rig.json"
    save_rig(pinhole_rig, path)
    data = json.loads(path.read_text())
    assert list(data)[0] == "format" and data["format"] == "zhang_calib.rig/1"
    entry = data["cameras"][1]
    assert {"name", "rvec", "tvec", "pose_std", "K", "distortion", "model", "image_size", "std", "quality"} <= set(entry)
    assert entry["pose_std"]["translation_mm"] == pytest.approx((1000 * pinhole_rig.cameras[1].pose_std[3:]).tolist())
    assert entry["baseline_mm"] == pytest.approx(1000 * pinhole_rig.cameras[1].baseline_m)
    back = load_rig(path)
    assert rig_to_json(back) == json.loads(json.dumps(rig_to_json(pinhole_rig)))
    with pytest.raises(InputError, match="the reference camera .* sits at the rig's origin"):
        broken = json.loads(path.read_text())
        broken["cameras"][0]["tvec"] = [0.1, 0, 0]
        rig_from_json(broken, "rig.json")
    with pytest.raises(InputError, match="instant '01' names camera 'middle', which the rig does not have"):
        broken = json.loads(path.read_text())
        broken["instants"][0]["views"]["middle"] = "x.png"
        rig_from_json(broken, "rig.json")


def test_stereo_exports_refuse_what_opencv_cannot_hold(tmp_path, pinhole_rig, fisheye_rig):
    mixed = rig_from_json(rig_to_json(pinhole_rig))
    mixed.cameras[1] = rig_from_json(rig_to_json(fisheye_rig)).cameras[1]
    mixed.cameras[1].calibration.image_size = (640, 480)
    with pytest.raises(InputError, match="lenses of different kinds"):
        write_opencv_stereo(mixed, tmp_path / "s.yaml")
    three = rig_from_json(rig_to_json(pinhole_rig))
    extra = rig_from_json(rig_to_json(pinhole_rig)).cameras[1]
    extra.name = "third"
    three.cameras.append(extra)
    with pytest.raises(InputError, match=r"the rig has 3 cameras \(left, right, third\); a stereo file holds two"):
        write_opencv_stereo(three, tmp_path / "s.yaml")
    assert save_rig_as(three, tmp_path / "s.yaml", None, RigExportOptions(cameras=["left", "third"]))[0] == "opencv-yaml"
    with pytest.raises(InputError, match="the rig has no camera 'nobody'"):
        write_opencv_stereo(three, tmp_path / "s.yaml", ["left", "nobody"])
    small = rig_from_json(rig_to_json(pinhole_rig))
    small.cameras[1].calibration.image_size = (320, 240)
    with pytest.raises(InputError, match="takes one image size for both"):
        write_opencv_stereo(small, tmp_path / "s.yaml")
    with pytest.raises(InputError, match="cannot tell the rig format from no suffix; give --format"):
        save_rig_as(pinhole_rig, tmp_path / "out")
    spaced = rig_from_json(rig_to_json(pinhole_rig))
    spaced.cameras[1].name = "right eye"
    with pytest.raises(InputError, match="no Nuke node name"):
        nuke_rig_script(spaced)
    with pytest.raises(InputError, match="has a space or a slash"):
        write_colmap_rig(spaced, tmp_path / "c")
