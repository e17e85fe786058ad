"""The anamorphic models against 3DE's own code: LDPK's tde4_ldp_anamorphic_deg_4_rotate_squeeze_xy,
compiled from the kit's headers (tests/ldpk.py), evaluates the lens file we write from its numbers
alone, and the calibration of views LDPK itself distorted finds LDPK's lens."""
import numpy as np
import pytest

import ldpk
from test_exchange_tde import import_lens, ldpk_parameters
from zhang_calib.core.errors import InputError
from zhang_calib.core.lens.distortion import full_vector
from zhang_calib.core.lens.undistort import distort_pixels, undistort_pixels
from zhang_calib.exchange.formats import save
from zhang_calib.exchange.load import load_any
from zhang_calib.exchange.opencv_files import calibration_from_intrinsics
from zhang_calib.exchange.tde import tde_anamorphic_text

SIZE = (1920, 1080)
LENS = {"cx02": -0.05, "cy02": 0.025, "cx22": 0.012, "cy22": -0.018, "cx04": 0.004, "cy04": -0.003,
        "cx24": 0.002, "cy24": 0.0015, "cx44": -0.001, "cy44": 0.0008, "rotation_deg": 0.6}
MODEL = "3DE4 Anamorphic - Standard, Degree 4"


def _calibration(squeeze, model="anamorphic4", **extra):
    fy = 1500.0
    K = np.array([[fy / squeeze, 0.0, SIZE[0] / 2 + 7.5], [0.0, fy, SIZE[1] / 2 - 5.25], [0.0, 0.0, 1.0]])
    return calibration_from_intrinsics(K, SIZE, model, dict(LENS, squeeze=squeeze, **extra))


def _ldpk_parameters(text, pixel_aspect=None):
    """LDPK's parameters from what 3DE's own import loop reads of the lens file (re-enacted in
    test_exchange_tde.py), the Rescale apart (LDPK 1.9.2's class has none), and the file's pixel aspect."""
    imported = import_lens(text)
    params = ldpk_parameters(imported)
    del params["tde4_custom_focus_distance_cm"]
    rescale = params.pop("Rescale", None)
    if pixel_aspect is not None:
        params["tde4_pixel_aspect"] = pixel_aspect
    return params, rescale, imported.pixel_aspect


def _ldpk(params, pixels, direction):
    """LDPK's `direction` ("undistort" or "distort") of (N, 2) pixels of our frame, in pixels."""
    mapped, ok = ldpk.evaluate(MODEL, direction, ldpk.unit_from_pixels(pixels, SIZE), params)
    assert ok.all()
    return ldpk.pixels_from_unit(mapped, SIZE)


def _frame(step=40):
    xs, ys = np.arange(0, SIZE[0], step, dtype=float), np.arange(0, SIZE[1], step, dtype=float)
    return np.stack(np.meshgrid(xs, ys), -1).reshape(-1, 2)


@pytest.mark.parametrize("squeeze", [1.33, 1.5, 2.0])
def test_the_3de_file_is_our_lens_in_ldpk(squeeze):
    """undistort and distort of LDPK's plugin, fed the file's numbers, equal ours to 1e-6 px over the frame."""
    cal = _calibration(squeeze)
    text = tde_anamorphic_text(cal)
    assert text.splitlines()[3] == "3DE4 Anamorphic - Standard, Degree 4"
    params, _, pa = _ldpk_parameters(text)
    assert pa == pytest.approx(squeeze, rel=1e-14)
    full = full_vector(cal.model, cal.distortion)
    pixels = _frame()
    ours, ok = undistort_pixels(cal.K, full, pixels, model=cal.model)
    theirs = _ldpk(params, pixels, "undistort")
    assert ok.all() and np.abs(theirs - ours).max() < 1e-6
    back, ok = distort_pixels(cal.K, full, ours, model=cal.model)
    theirs = _ldpk(params, ours, "distort")
    assert ok.all() and np.abs(theirs - back).max() < 1e-6 and np.abs(back - pixels).max() < 1e-6


def test_the_rescaled_variant_is_the_standard_one_at_the_rescaled_pixel_aspect():
    """3DE's Rescaled model multiplies the pixel aspect extender by Rescale (LDPK 2's
    anamorphic_deg_4_rotate_squeeze_xy_rescaled; 1.9.2 has no such class): so LDPK's standard class with
    the pixel aspect times Rescale, on the same filmback, is it."""
    cal = _calibration(1.0, "anamorphic4-rescaled", rescale=2.0)
    text = tde_anamorphic_text(cal)
    assert text.splitlines()[3] == "3DE4 Anamorphic - Rescaled, Degree 4"
    params, rescale, pa = _ldpk_parameters(text)
    assert (rescale, pa) == (2.0, 1.0)
    params["tde4_pixel_aspect"] = pa * rescale
    pixels = _frame()
    ours, ok = undistort_pixels(cal.K, full_vector(cal.model, cal.distortion), pixels, model=cal.model)
    theirs = _ldpk(params, pixels, "undistort")
    assert ok.all() and np.abs(theirs - ours).max() < 1e-6


def test_export_and_read_back(tmp_path):
    cal = _calibration(1.5)
    name, written = save(cal, tmp_path / "lens.txt", "3de-anamorphic4")
    back = load_any(written[0])
    assert back.model == "anamorphic4" and np.allclose(back.K, cal.K, rtol=1e-14)
    for key, value in cal.distortion.items():
        assert back.distortion[key] == pytest.approx(value, rel=1e-12, abs=1e-15), key


def test_spherical_lenses_and_opencv_are_refused_by_name(tmp_path):

    spherical = calibration_from_intrinsics(np.array([[1500.0, 0, 960], [0, 1500.0, 540], [0, 0, 1]]), SIZE, "brown",
                                            {"k1": -0.1})
    with pytest.raises(InputError, match="holds our anamorphic models .* not this polynomial 'brown' lens"):
        save(spherical, tmp_path / "a.txt", "3de-anamorphic4")
    with pytest.raises(InputError, match="OpenCV's calibration file cannot hold an anamorphic lens"):
        save(_calibration(2.0), tmp_path / "a.yaml")
    assert not (tmp_path / "a.txt").exists() and not (tmp_path / "a.yaml").exists()


def test_the_nuke_script_holds_3de_own_node_with_the_lens_ldpk_evaluates_as_ours(tmp_path):
    """The script's LD_3DE4_Anamorphic_Standard_Degree_4 node (3DE's Nuke plugin, knobs named by LDPK's
    nukify rule), read back with the script reader the Nuke tests use and fed to LDPK, is our lens; the
    exact ST maps are beside it and NukeX's fitted LensDistortion is not written."""
    from test_exchange_nuke import nodes
    from zhang_calib.exchange.nuke import write_nuke

    cal = _calibration(2.0)
    script, undistort_map, redistort_map = write_nuke(cal, tmp_path / "lens.nk", overscan=1.0)
    text = script.read_text()
    found = dict(nodes(text))
    assert "LensDistortion2" not in found and undistort_map.exists() and redistort_map.exists()
    knobs = found["LD_3DE4_Anamorphic_Standard_Degree_4"]
    assert knobs["direction"] == "undistort"
    names = {"Cx02_Degree_2": "Cx02 - Degree 2", "Cy02_Degree_2": "Cy02 - Degree 2", "Cx22_Degree_2": "Cx22 - Degree 2",
             "Cy22_Degree_2": "Cy22 - Degree 2", "Cx04_Degree_4": "Cx04 - Degree 4", "Cy04_Degree_4": "Cy04 - Degree 4",
             "Cx24_Degree_4": "Cx24 - Degree 4", "Cy24_Degree_4": "Cy24 - Degree 4", "Cx44_Degree_4": "Cx44 - Degree 4",
             "Cy44_Degree_4": "Cy44 - Degree 4", "Lens_Rotation": "Lens Rotation", "Squeeze_X": "Squeeze-X",
             "Squeeze_Y": "Squeeze-Y"}
    params = {names.get(k, k): float(v) for k, v in knobs.items() if k.startswith("tde4_") or k in names}
    assert len(params) == 19
    pixels = _frame(80)
    ours, _ = undistort_pixels(cal.K, full_vector(cal.model, cal.distortion), pixels, model=cal.model)
    theirs = _ldpk(params, pixels, "undistort")
    assert np.abs(theirs - ours).max() < 1e-6


@pytest.mark.parametrize("model", ["brown", "fisheye", "anamorphic4"])
def test_a_formats_refusal_is_what_its_writer_says_without_writing(tmp_path, model):
    """ExportFormat.refusal (what the Blender panel's menu leaves out) against the writer itself."""
    from zhang_calib.exchange.formats import FORMATS

    if model == "anamorphic4":
        cal = _calibration(2.0)
    else:
        cal = calibration_from_intrinsics(np.array([[1500.0, 0, 960], [0, 1500.0, 540], [0, 0, 1]]), SIZE, model,
                                          {"k1": -0.1} if model == "brown" else {})
    for fmt in FORMATS.values():
        if fmt.check is None:  # the formats that hold any lens (fitted, or as it is)
            assert fmt.refusal(cal) is None, fmt.name
            continue
        path = tmp_path / f"{model}-{fmt.name}{fmt.suffixes[0]}"
        try:
            save(cal, path, fmt.name)
        except InputError as error:
            assert fmt.refusal(cal) == str(error), fmt.name
            assert not path.exists()
        else:
            assert fmt.refusal(cal) is None, fmt.name
    assert (FORMATS["3de-anamorphic4"].refusal(cal) is None) == (model == "anamorphic4")


def test_a_spherical_3de_model_of_an_anamorphic_lens_is_refused_or_warned_with_the_format_that_holds_it(tmp_path, capsys):
    """3DE's fisheye model cannot even be evaluated at a 2x lens's pixels: one line, nothing written; the radial
    model is written with the loud warning, which names the anamorphic format; the fidelity table says fails."""
    from zhang_calib.cli import main
    from zhang_calib.core.io import save_calibration

    save_calibration(_calibration(2.0), tmp_path / "lens.json")
    assert main(["export", str(tmp_path / "lens.json"), "--format", "3de-fisheye8", "-o", str(tmp_path / "f.txt")]) == 2
    assert capsys.readouterr().err.strip() == ("error: 3DE4 Radial - Fisheye, Degree 8 cannot be fitted to this lens: "
                                               "its formula has no value at some of the pixels the lens is known at")
    assert not (tmp_path / "f.txt").exists()
    assert main(["export", str(tmp_path / "lens.json"), "--format", "3de-radial4", "-o", str(tmp_path / "r.txt")]) == 0
    assert capsys.readouterr().err.strip().endswith("; --format 3de-anamorphic4 holds it")
    assert main(["export", str(tmp_path / "lens.json"), "--fidelity"]) == 0
    assert "3DE4 Radial - Fisheye, Degree 8          n/a (no views)        fails / fails  lossy" in capsys.readouterr().out
