"""Nuke: the .nk text parsed and every value checked against the formulas; the camera projected the way
Nuke's camera projects (screen window from focal, haperture, win_translate and the format, bottom-left
pixel origin) lands on our ideal pixels; the .chan poses in Nuke's ZXY convention; round trips exact.

There is no Nuke here: the conventions come from Foundry's documentation (docs/conventions.md).
"""
import re

import numpy as np
import pytest

from test_exchange_colmap import BOARD, with_views
from test_exchange_fidelity import BROWN, K, SIZE, lens
from zhang_calib.core.errors import InputError
from zhang_calib.core.tools.nuke import matrix_from_euler_zxy
from zhang_calib.core.rotation import rodrigues_to_matrix
from zhang_calib.core.tools.tde import tde_camera_from_intrinsics
from zhang_calib.exchange.fidelity import convert
from zhang_calib.exchange.nuke import chan_text, nuke_script, read_chan, read_nuke, write_chan, write_nuke


def nodes(text):
    """[(class, {knob: value text})] in script order."""
    out = []
    for cls, body in re.findall(r"^(\w+) \{\n(.*?)^\}", text, re.S | re.M):
        out.append((cls, dict(re.findall(r"^ (\w+) (.*)$", body, re.M))))
    return out


def node(text, cls, name=None):
    return next(k for c, k in nodes(text) if c == cls and (name is None or k.get("name") == name))


def curves(value):
    return [[float(v) for v in re.findall(r"x\d+ (\S+)", c)] for c in re.findall(r"\{curve ([^}]*)\}", value)]


def nuke_projection(knobs, fmt, translate, rotate, X_world):
    """Nuke's camera: world -> camera (M = T R, R = Ry Rx Rz), then the screen window, then pixels from
    the bottom-left corner; returned in our convention (integer centres, y down)."""
    w, h, pa = fmt
    R = matrix_from_euler_zxy(*rotate)
    Xc = (X_world - translate) @ R  # R^T (X - t), row vectors
    focal, hap = float(knobs["focal"]), float(knobs["haperture"])
    wu, wv = (float(x) for x in knobs["win_translate"].strip("{}").split())
    sx = 2 * focal / hap * Xc[:, 0] / -Xc[:, 2] + wu
    sy = 2 * focal / hap * Xc[:, 1] / -Xc[:, 2] + wv
    px = (sx + 1) * w / 2
    py = h / 2 + sy * w / 2 * pa  # a window unit is W/2 pixel widths = W pa / 2 pixel heights
    return np.column_stack([px - 0.5, h - py - 0.5])


def test_camera_knobs_follow_the_formulas():
    cal = lens()
    text = nuke_script(cal, "u.exr", "r.exr", (370, 278))
    cam = node(text, "Camera2", "zhang_calib_camera")
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    w, h = SIZE
    pa = float(fy / fx)
    assert float(cam["focal"]) == pytest.approx(fx * 36 / w, rel=1e-15)
    assert float(cam["haperture"]) == 36.0
    assert float(cam["vaperture"]) == pytest.approx(36 * h / (w * pa), rel=1e-15)
    wu, wv = (float(x) for x in cam["win_translate"].strip("{}").split())
    # Nuke's principal point: (cx + 0.5, H - cy - 0.5) from the bottom-left corner, in half-widths.
    assert wu == pytest.approx(((cx + 0.5) - w / 2) / (w / 2), rel=1e-14)
    assert wv == pytest.approx(((h - cy - 0.5) - h / 2) / (w / 2) / pa, rel=1e-14)
    assert cam["rot_order"] == "ZXY"
    root = node(text, "Root")
    assert root["format"] == f'"{w} {h} 0 0 {w} {h} {pa!r} zhang_calib_plate"'


def test_keyed_camera_projects_the_board_onto_our_ideal_pixels():
    cal = with_views(lens())
    text = nuke_script(cal, "u.exr", "r.exr", (370, 278))
    cam = node(text, "Camera2")
    translate, rotate = np.array(curves(cam["translate"])).T, np.array(curves(cam["rotate"])).T
    fmt = (SIZE[0], SIZE[1], cal.fy / cal.fx)
    board_in_nuke = np.column_stack([BOARD[:, 0], np.zeros(len(BOARD)), BOARD[:, 1]])  # (X, -Z, Y), Z = 0
    for i, view in enumerate(cal.views):
        Xc = BOARD @ rodrigues_to_matrix(view.rvec)[:, :2].T + view.tvec
        ideal = (Xc[:, :2] / Xc[:, 2:]) * [cal.fx, cal.fy] + [cal.cx, cal.cy]
        theirs = nuke_projection(cam, fmt, translate[i], rotate[i], board_in_nuke)
        assert np.abs(theirs - ideal).max() < 1e-9
        assert translate[i][1] > 0  # the cameras are above Nuke's ground plane


def test_st_maps_are_read_raw_and_wired_into_stmap_nodes():
    text = nuke_script(lens(), "cam_undistort.exr", "cam_redistort.exr", (370, 278))
    order = [(c, k.get("name")) for c, k in nodes(text)]
    # In a .nk file a node's inputs are the nodes written before it, the last one being input 0:
    # STMap's input 0 is the image (the NoOp placeholder), input 1 the map (the Read).
    for direction, source in (("undistort", "plate_in"), ("redistort", "cg_in")):
        i = order.index(("STMap", f"zhang_calib_{direction}"))
        assert order[i - 1] == ("NoOp", f"zhang_calib_{source}")
        assert order[i - 2] == ("Read", f"zhang_calib_{direction}_map")
        read = node(text, "Read", f"zhang_calib_{direction}_map")
        assert read["raw"] == "true"
        assert read["file"] == f'"[file dirname [value root.name]]/cam_{direction}.exr"'
        stmap = node(text, "STMap", f"zhang_calib_{direction}")
        assert stmap["inputs"] == "2" and stmap["uv"] == "rgb"


def test_lens_distortion_node_holds_the_3de_fit():
    cal = lens()
    text = nuke_script(cal, "u.exr", "r.exr", (370, 278))
    ld = node(text, "LensDistortion2")
    fit = convert(cal, "3de-radial4")
    tde = tde_camera_from_intrinsics(cal.K, cal.image_size)
    assert ld["distortionModelPreset"] == '"3DEqualizer/3DE4 Radial - Standard, Degree 4"'
    assert ld["output"] == "Undistort" and ld["normalisationType"] == "Diagonal"
    assert float(ld["distortionNumerator0"]) == fit.parameters["Distortion - Degree 2"]
    assert float(ld["distortionNumeratorU1"]) == fit.parameters["V - Degree 4"]
    assert float(ld["focal"]) == tde.focal_cm
    cx_knob, cy_knob = (float(x) for x in ld["centre"].strip("{}").split())
    assert cx_knob == pytest.approx(tde.lens_center_offset_cm[0] / tde.half_diagonal_cm, rel=1e-14)
    assert cy_knob == pytest.approx(tde.lens_center_offset_cm[1] / tde.half_diagonal_cm, rel=1e-14)
    assert f"frame max {fit.frame.worst:.3f} px" in ld["label"]


def test_script_and_maps_written_and_read_back_exactly(tmp_path):
    cal = with_views(lens())
    written = write_nuke(cal, tmp_path / "shot.nk")
    assert [p.name for p in written] == ["shot.nk", "shot_undistort.exr", "shot_redistort.exr"]
    assert all(p.is_file() for p in written)
    back = read_nuke(tmp_path / "shot.nk")
    assert back.model == "brown" and back.distortion == BROWN
    assert np.abs(back.K - cal.K).max() < 1e-9
    assert [v.name for v in back.views] == [v.name for v in cal.views]
    for a, b in zip(back.views, cal.views):
        assert np.abs(rodrigues_to_matrix(a.rvec) - rodrigues_to_matrix(b.rvec)).max() < 1e-12
        assert np.abs(a.tvec - b.tvec).max() < 1e-12


def test_chan_lines_and_round_trip(tmp_path):
    cal = with_views(lens())
    lines = chan_text(cal).splitlines()
    assert len(lines) == 3 and all(len(line.split()) == 8 for line in lines)
    assert [line.split()[0] for line in lines] == ["1", "2", "3"]
    # The 8th column, the vertical field of view, gives the script's focal length back through the
    # camera's vertical aperture, as Nuke's Camera import computes it: focal = vaperture / (2 tan(vfov / 2)).
    cam = node(nuke_script(cal, "u.exr", "r.exr", (370, 278)), "Camera2", "zhang_calib_camera")
    vfov = float(lines[0].split()[7])
    assert float(cam["vaperture"]) / (2 * np.tan(np.radians(vfov) / 2)) == pytest.approx(float(cam["focal"]), rel=1e-14)
    write_chan(cal, tmp_path / "cam.chan")
    for (frame, rvec, tvec), view in zip(read_chan(tmp_path / "cam.chan"), cal.views):
        assert np.abs(rodrigues_to_matrix(rvec) - rodrigues_to_matrix(view.rvec)).max() < 1e-12
        assert np.abs(tvec - view.tvec).max() < 1e-12
    # A camera looking straight down at the board: rotate x = -90 degrees, translate y = its height.
    top = with_views(lens())
    top.views = top.views[:1]
    top.views[0].rvec = np.zeros(3)
    top.views[0].tvec = np.array([0.0, 0.0, 0.5])
    frame, tx, ty, tz, rx, ry, rz, _ = (float(x) for x in chan_text(top).split())
    assert (tx, ty, tz) == pytest.approx((0, 0.5, 0), abs=1e-12) and rx == pytest.approx(-90, abs=1e-9)


def test_refusals(tmp_path):
    with pytest.raises(InputError, match="no views, so there are no camera poses"):
        chan_text(lens())
    (tmp_path / "bad.chan").write_text("1 0 0 0 0 0\n")
    with pytest.raises(InputError, match="line 1: a .chan line is frame tx ty tz rx ry rz, not 6 numbers"):
        read_chan(tmp_path / "bad.chan")
    skewed = lens()
    skewed.K = skewed.K.copy()
    skewed.K[0, 1] = 1.0
    with pytest.raises(InputError, match="K has skew 1 px, which a Nuke camera cannot show"):
        nuke_script(skewed, "u.exr", "r.exr", (370, 278))
    (tmp_path / "empty.nk").write_text("Root {\n inputs 0\n}\n")
    with pytest.raises(InputError, match="has no Camera node"):
        read_nuke(tmp_path / "empty.nk")


# ---- every script we write, read by a public .nk parser ----------------------------------------------

def parsed(text):
    """The script through nkparser (a public .nk parser): no errors, and {name: node}."""
    import nkparser

    script = nkparser.Script.from_string(text)
    assert not script.has_errors, script.errors
    return {n.name: n for n in script.all_nodes() if n.name}


def feeds(nodes, name):
    """The names of the nodes wired into `name`, as a set: nkparser lists a node's inputs in the order
    they were pushed, while Nuke takes input 0 from the top of the stack, so the order is not compared."""
    return {i.name for i in nodes[name].inputs if i is not None}


@pytest.mark.parametrize("pixel_aspect", [1.0, 1.001, 1.25])
def test_every_script_parses_and_the_filmback_transform_pair_is_there_exactly_when_the_aspects_differ(pixel_aspect):
    K_pa = K.copy()
    K_pa[1, 1] = K[0, 0] * pixel_aspect
    cal = with_views(lens(K=K_pa))
    text = nuke_script(cal, "u.exr", "r.exr", (370, 278))
    nodes = parsed(text)
    assert feeds(nodes, "zhang_calib_undistort") == {"zhang_calib_undistort_map", "zhang_calib_plate_in"}
    assert feeds(nodes, "zhang_calib_redistort") == {"zhang_calib_redistort_map", "zhang_calib_cg_in"}
    tde = tde_camera_from_intrinsics(cal.K, cal.image_size)
    differs = abs(SIZE[0] / SIZE[1] - tde.filmback_cm[0] / tde.filmback_cm[1]) >= 1e-4
    assert differs == (pixel_aspect != 1.0)
    assert ("zhang_calib_filmback_in" in nodes) == differs and ("zhang_calib_filmback_out" in nodes) == differs
    if differs:
        assert feeds(nodes, "zhang_calib_lens_distortion") == {"zhang_calib_filmback_in"}
        assert feeds(nodes, "zhang_calib_filmback_out") == {"zhang_calib_lens_distortion"}
        s_in = [float(x) for x in nodes["zhang_calib_filmback_in"].get("scale").strip("{}").split()]
        s_out = [float(x) for x in nodes["zhang_calib_filmback_out"].get("scale").strip("{}").split()]
        # The plate's rows stretched to the film back's aspect, and back: the scale is 1 / pixel aspect.
        assert s_in[0] == 1 and s_in[1] == pytest.approx(1 / pixel_aspect, rel=1e-12) and s_in[1] * s_out[1] == pytest.approx(1)
        assert nodes["zhang_calib_filmback_in"].get("center") == f"{{{SIZE[0] / 2!r} {SIZE[1] / 2!r}}}"
    else:
        assert feeds(nodes, "zhang_calib_lens_distortion") == set()
    # Units said where the numbers are.
    assert "focal and apertures in mm" in nodes["zhang_calib_camera"].get("label")
    assert "focal and sensor in cm" in nodes["zhang_calib_lens_distortion"].get("label")


def test_the_redistort_path_has_its_overscanned_camera_and_format():
    cal = with_views(lens())
    text = nuke_script(cal, "u.exr", "r.exr", (370, 278))
    nodes = parsed(text)
    fmt = nodes["zhang_calib_render_format"].get("format").strip('"').split()
    assert fmt[:6] == ["370", "278", "0", "0", "370", "278"]
    render = node(text, "Camera2", "zhang_calib_render_camera")
    plate = node(text, "Camera2", "zhang_calib_camera")
    assert float(render["focal"]) == pytest.approx(float(plate["focal"]), rel=1e-14)
    assert float(render["haperture"]) == pytest.approx(36.0 * 370 / SIZE[0], rel=1e-14)
    assert render["translate"] == plate["translate"] and render["rotate"] == plate["rotate"]
    # The render camera, projected as Nuke projects into its 370 x 278 format, puts the board where the
    # plate camera does, moved by the overscan's margin.
    translate, rotate = np.array(curves(plate["translate"])).T, np.array(curves(plate["rotate"])).T
    board = np.column_stack([BOARD[:, 0], np.zeros(len(BOARD)), BOARD[:, 1]])
    pa = cal.fy / cal.fx
    on_plate = nuke_projection(plate, (SIZE[0], SIZE[1], pa), translate[0], rotate[0], board)
    on_render = nuke_projection(render, (370, 278, pa), translate[0], rotate[0], board)
    assert np.abs(on_render - (on_plate + [(370 - SIZE[0]) / 2, (278 - SIZE[1]) / 2])).max() < 1e-9


def test_a_lens_distortion_node_that_misses_the_lens_is_written_disabled():
    from zhang_calib.core.options import CalibrationOptions
    from zhang_calib.core.solve.calibrate import calibrate
    from zhang_calib.core.synthetic import fisheye_scene

    obs, _, _ = fisheye_scene(12, 9, 6, np.random.default_rng(3), fov_deg=150.0, image_size=(640, 480))
    fisheye = calibrate(obs, CalibrationOptions(model="fisheye"))
    nodes = parsed(nuke_script(fisheye, "u.exr", "r.exr", (900, 700)))
    ld = nodes["zhang_calib_lens_distortion"]
    assert ld.get("disable") == "true" and "so disabled: use the ST maps" in ld.get("label")
    assert parsed(nuke_script(lens("none", {}), "u.exr", "r.exr", SIZE))["zhang_calib_lens_distortion"].get("disable") == ""
