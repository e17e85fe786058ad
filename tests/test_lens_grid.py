"""The lens grid (core/solve/grid.py): the distortion from straight-on shots of a chart filling the frame."""
import numpy as np
import pytest

from zhang_calib.core.errors import InputError, NotEnoughDataError
from zhang_calib.core.lens.distortion import full_vector
from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.solve.calibrate import calibrate
from zhang_calib.core.synthetic import aligned_error, lens_grid_scene


def _error(cal, K, full):
    return aligned_error(cal.K, full_vector(cal.model, cal.distortion), cal.model, K, full, "brown", cal.image_size)


def _stated(cal):
    return np.array([x for row in cal.quality["projection_std_aligned_px"]["values"] for x in row if x is not None])


def test_one_straight_on_shot_with_the_focal_length_given():
    obs, K, full = lens_grid_scene(np.random.default_rng(2))
    cal = calibrate(obs, CalibrationOptions(model="brown", grid=True, focal_px=1000.0, focal_source="--focal-px 1000"))
    assert cal.fx == cal.fy == 1000.0 and "fx" not in cal.std and "fy" not in cal.std
    grid = cal.quality["grid"]
    assert grid["focal_source"] == "--focal-px 1000" and not grid["focal_measured"]
    assert grid["straight_on_views"] == ["grid"] and grid["tilt_deg"][0] < 2.0
    # The principal point is free and its (large) uncertainty is said where the user looks.
    assert grid["principal_point_std_px"][0] > 1.0
    assert any("principal point is known to" in w for w in cal.warnings)
    assert any("the focal length was given, not measured" in w for w in cal.warnings)
    assert not any("only 1 view" in w for w in cal.warnings)
    # The lens is as good as the shot allows, and the trust map says how good that is.
    error = _error(cal, K, full)
    assert np.nanpercentile(error, 95) < 1.5
    assert np.nanpercentile(error, 95) < 2.5 * np.percentile(_stated(cal), 95)


def test_the_principal_point_held_when_asked():
    obs, K, full = lens_grid_scene(np.random.default_rng(2))
    cal = calibrate(obs, CalibrationOptions(model="brown", grid=True, focal_px=1000.0, fix_principal_point=True))
    assert (cal.cx, cal.cy) == (599.5, 399.5) and "cx" not in cal.std
    assert cal.quality["grid"]["principal_point_std_px"] is None
    assert cal.options["fix_principal_point"] is True


def test_a_tilted_shot_pins_the_principal_point_and_can_give_the_focal_length():
    obs, K, full = lens_grid_scene(np.random.default_rng(1), tilted_deg=30.0, tilted_distance=0.9)
    given = calibrate(obs, CalibrationOptions(model="brown", grid=True, focal_px=1000.0))
    assert np.nanpercentile(_error(given, K, full), 95) < 0.12
    assert max(given.quality["grid"]["principal_point_std_px"]) < 1.0
    measured = calibrate(obs, CalibrationOptions(model="brown", grid=True))
    grid = measured.quality["grid"]
    assert grid["focal_measured"] and grid["focal_source"] == "the tilted shot tilted"
    assert grid["tilted_views"] == ["tilted"] and grid["straight_on_views"] == ["grid"]
    assert measured.fx == measured.fy and abs(measured.fy - 1000.0) < 3 * measured.std["fy"]


def test_no_focal_length_is_refused_by_name():
    obs, _, _ = lens_grid_scene(np.random.default_rng(3))
    with pytest.raises(NotEnoughDataError, match="a straight-on chart cannot tell the focal length: give it with "
                                                 "--focal-mm F and --sensor-mm S"):
        calibrate(obs, CalibrationOptions(model="brown", grid=True))


def test_two_straight_on_shots_do_not_give_the_focal_length():
    obs, _, _ = lens_grid_scene(np.random.default_rng(3), tilted_deg=1.0)
    with pytest.raises(NotEnoughDataError, match="these shots are all straight-on|give the focal length"):
        calibrate(obs, CalibrationOptions(model="brown", grid=True))


@pytest.mark.parametrize("options, message", [
    (dict(focal_px=1000.0), "goes with --grid"),
    (dict(grid=True, focal_px=-5.0), "positive number of pixels"),
    (dict(grid=True, focal_px=1000.0, fixed={"fx": 900.0}), "give the focal length once"),
    (dict(grid=True, free_skew=True), "holds the skew at 0"),
])
def test_bad_grid_options_are_refused(options, message):
    with pytest.raises(InputError, match=message):
        CalibrationOptions(**options).check()


def test_auto_on_a_grid_sees_the_squeeze():
    """The squares of a straight-on chart show the pixel aspect: auto fits the anamorphic model there."""
    lens = {"cx02": -0.05, "cy02": 0.02, "cx22": 0.01, "cy22": -0.01, "squeeze": 1.5}
    full = full_vector("anamorphic4", lens)
    K = np.array([[1000.0 / 1.5, 0.0, 600.0], [0.0, 1000.0, 398.0], [0.0, 0.0, 1.0]])
    obs, _, _ = lens_grid_scene(np.random.default_rng(4), K=K, full=full, model="anamorphic4", fill=0.9)
    cal = calibrate(obs, CalibrationOptions(model="auto", grid=True, focal_px=1000.0))
    assert cal.options["chosen_model"] == "anamorphic4" and cal.model == "anamorphic4"
    assert abs(cal.distortion["squeeze"] / 1.5 - 1) < 1e-3


def _grid_file(tmp_path, **scene):
    from zhang_calib.core.io import save_observations

    obs, _, _ = lens_grid_scene(np.random.default_rng(2), **scene)
    save_observations(obs, tmp_path / "grid.json")
    return str(tmp_path / "grid.json")


def test_cli_grid_with_the_focal_length_in_millimetres(tmp_path, capsys):
    from zhang_calib.cli import main
    from zhang_calib.core.io import load_calibration

    out = tmp_path / "lens.json"
    assert main(["calibrate", _grid_file(tmp_path), "--grid", "--model", "brown", "--focal-mm", "30",
                 "--sensor-mm", "36", "-o", str(out)]) == 0
    printed = capsys.readouterr()
    assert "1000.0000 px, given: --focal-mm 30 with --sensor-mm 36" in printed.out
    assert "lens grid -> refined:" in printed.out and "tilt the board more" not in printed.out
    cal = load_calibration(out)
    assert cal.fx == pytest.approx(1000.0) and cal.quality["grid"]["focal_source"].startswith("--focal-mm 30")


@pytest.mark.parametrize("flags, message", [
    (["--grid"], "error: a straight-on chart cannot tell the focal length: give it with --focal-mm F"),
    (["--focal-mm", "30", "--sensor-mm", "36"], "error: --focal-mm and --sensor-mm go with --grid"),
    (["--grid", "--focal-mm", "30"], "error: --focal-mm needs --sensor-mm"),
    (["--grid", "--focal-mm", "30", "--sensor-mm", "36", "--focal-px", "900"], "error: give the focal length once"),
    (["--grid", "--focal-px", "0"], "error: the focal length must be a positive number of pixels"),
])
def test_cli_grid_refusals(tmp_path, capsys, flags, message):
    from zhang_calib.cli import main

    assert main(["calibrate", _grid_file(tmp_path), "--model", "brown", *flags, "-o", str(tmp_path / "r.json")]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "r.json").exists()


def test_exif_focal_length_in_35mm_terms():
    """A JPEG whose Exif IFD holds FocalLengthIn35mmFilm (0xA405) only: f_px = f35 * diagonal / 43.27 mm."""
    import struct

    from zhang_calib.detect.lens_settings import exif_focal_px

    # TIFF (little endian): IFD0 with one entry, the Exif IFD pointer; the Exif IFD with FocalLengthIn35mmFilm.
    ifd0 = struct.pack("<H", 1) + struct.pack("<HHII", 0x8769, 4, 1, 26) + struct.pack("<I", 0)
    exif = struct.pack("<H", 1) + struct.pack("<HHIHH", 0xA405, 3, 1, 28, 0) + struct.pack("<I", 0)
    tiff = b"II*\x00" + struct.pack("<I", 8) + ifd0 + exif
    app1 = b"Exif\x00\x00" + tiff
    jpeg = b"\xff\xd8" + b"\xff\xe1" + struct.pack(">H", len(app1) + 2) + app1 + b"\xff\xd9"
    focal, source = exif_focal_px(jpeg, (1200, 800))
    assert focal == pytest.approx(28 * np.hypot(1200, 800) / np.hypot(36, 24))
    assert source == "EXIF: 28 mm in 35 mm terms"
    assert exif_focal_px(b"\xff\xd8\xff\xd9", (1200, 800)) is None
