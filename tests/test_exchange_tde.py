"""3DEqualizer lens files, read the way 3DE reads them and evaluated by LDPK's own classes.

Two other sides:
- **3DE's import**: `import_lens` below re-enacts the read loop of 3DE4's "Import Lens" script, line
  by line (name, camera line, dynamic mode, model, then per parameter its value and its curve keys until
  `<end_of_file>`, then the optional 2-D table), recording what it would set in 3DE;
- **LDPK 1.9.2**: the plugin class of each model, compiled from the kit (tests/ldpk.py), maps every
  pixel of the frame both ways with the numbers that import read; the errors against our lens (OpenCV's
  for the pinhole lens, OpenCV's fisheye module for the fisheye) are what the fidelity table says.
"""
import math

import cv2
import numpy as np
import pytest

import ldpk
from test_exchange_fidelity import K, SIZE, every_pixel, lens, opencv_ideal
from zhang_calib.core.errors import InputError
from zhang_calib.core.tools.tde import TDE_MODELS, TdeCamera, tde_camera_from_intrinsics
from zhang_calib.core.trust.quality import trusted_mask
from zhang_calib.core.lens.projection import normalised_from_pixels
from zhang_calib.exchange.fidelity import PINHOLE_REACH_DEG, Samples, convert, measure_errors
from zhang_calib.exchange.load import load_any
from zhang_calib.exchange.tde import (FOCAL_LENGTH, CurveKey, TdeLensFile, chord_keys, lens_file_text,
                                      parse_lens_file, parse_tde_lens, read_tde_lens, tde_lens_text, write_tde_lens)


class ImportedLens:
    """What 3DE's import script sets on a new lens."""

    def __init__(self):
        self.parameters, self.curves, self.lut = {}, {}, {}


def import_lens(text: str) -> ImportedLens:
    """3DE4's "Import Lens" read loop, re-enacted: each readline() and conversion the script makes, in
    its order. Raises where the script would (a ValueError or IndexError in 3DE's Python)."""
    lines = iter(text.splitlines(keepends=True))

    def readline():
        return next(lines, "")

    lens = ImportedLens()
    lens.name = readline().strip()
    camera = readline().split()
    lens.focal = float(camera[2])
    lens.film_aspect, lens.lco = float(camera[3]), (float(camera[4]), float(camera[5]))
    lens.filmback = (float(camera[0]), float(camera[1]))
    lens.pixel_aspect = float(camera[6])
    mode = readline().strip()
    lens.dynamic = int(mode) if mode[0] in "01" else mode
    lens.model = readline().strip()
    name = ""
    while name != "<end_of_file>":
        name = readline().strip()
        if name != "<end_of_file>":
            lens.parameters[name] = float(readline().strip())
            keys = []
            for _ in range(int(readline())):  # the script's readCurve: a count, then the keys
                fields = readline().split()
                keys.append(((float(fields[0]), float(fields[1])), (float(fields[2]), float(fields[3])),
                             (float(fields[4]), float(fields[5])), fields[6]))
            lens.curves[name] = keys
    if readline().strip() == "<begin_2dlut_samples>":
        name = ""
        while name != "<end_2dlut_samples>":
            name = readline().strip()
            if name != "<end_2dlut_samples>":
                samples = [tuple(float(v) for v in readline().split()[:3]) for _ in range(int(readline().strip()))]
                lens.lut[name] = samples
    return lens


#: How a curve editor could read 3DE's keys between them (`curve_value`).
READINGS = ("linear", "bezier", "hermite", "catmull-rom", "pchip")


def curve_value(keys, x: float, reading: str = "linear") -> float:
    """The curve through keys as import_lens reads them (((x, y), tangent1, tangent2, mode), x increasing)
    at x, read one of the ways a curve editor could (3DE's own evaluation is inside its binary):

    - "linear": the straight line between the keys either side (our reading of LINEAR);
    - "bezier": the cubic Bezier segment from a key to the next, its handles the key + its tangent2 and
      the next key + its tangent1, solved for the t where its x is x;
    - "hermite": the cubic in x from a key to the next whose slopes are the key's tangent2's t_y / t_x and
      the next key's tangent1's (0 where t_x is 0: (0, 0) tangents read as flat);
    - "catmull-rom": the tangents ignored, a cubic in x whose slope at a key is the chord between its
      neighbours' ((y_next - y_prev) / (x_next - x_prev)), at the ends their one chord's;
    - "pchip": the tangents ignored, the monotone cubic through the keys (Fritsch and Carlson; scipy's).

    Beyond the keys, the end keys' values."""
    xs = np.array([k[0][0] for k in keys])
    ys = np.array([k[0][1] for k in keys])
    assert (np.diff(xs) > 0).all()
    if len(keys) == 1 or x <= xs[0] or x >= xs[-1]:
        return float(np.interp(x, xs, ys))
    if reading == "linear":
        return float(np.interp(x, xs, ys))
    if reading == "pchip":
        from scipy.interpolate import PchipInterpolator

        return float(PchipInterpolator(xs, ys)(x))
    i = int(np.searchsorted(xs, x, side="right")) - 1
    (x0, y0), (x1, y1) = keys[i][0], keys[i + 1][0]
    if reading == "bezier":
        p = np.array([(x0, y0), (x0 + keys[i][2][0], y0 + keys[i][2][1]),
                      (x1 + keys[i + 1][1][0], y1 + keys[i + 1][1][1]), (x1, y1)])

        def at(t):
            return ((1 - t) ** 3 * p[0] + 3 * (1 - t) ** 2 * t * p[1] + 3 * (1 - t) * t ** 2 * p[2]
                    + t ** 3 * p[3])
        lo, hi = 0.0, 1.0  # x(t) rises from x0 to x1 (handles between them in x)
        for _ in range(100):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if at(mid)[0] < x else (lo, mid)
        return float(at(0.5 * (lo + hi))[1])
    h = x1 - x0
    if reading == "hermite":
        def slope(t):
            return t[1] / t[0] if t[0] != 0 else 0.0
        m0, m1 = slope(keys[i][2]), slope(keys[i + 1][1])
    elif reading == "catmull-rom":
        def slope(j):
            a, b = max(j - 1, 0), min(j + 1, len(xs) - 1)
            return (ys[b] - ys[a]) / (xs[b] - xs[a])
        m0, m1 = slope(i), slope(i + 1)
    else:
        raise ValueError(reading)
    s = (x - x0) / h
    return float((2 * s ** 3 - 3 * s ** 2 + 1) * y0 + (s ** 3 - 2 * s ** 2 + s) * h * m0
                 + (-2 * s ** 3 + 3 * s ** 2) * y1 + (s ** 3 - s ** 2) * h * m1)


def ldpk_parameters(imported: ImportedLens) -> dict:
    """LDPK's parameters from what 3DE's import read (the focus distance is the script's 100 cm)."""
    return {"tde4_focal_length_cm": imported.focal, "tde4_filmback_width_cm": imported.filmback[0],
            "tde4_filmback_height_cm": imported.filmback[1], "tde4_lens_center_offset_x_cm": imported.lco[0],
            "tde4_lens_center_offset_y_cm": imported.lco[1], "tde4_pixel_aspect": imported.pixel_aspect,
            "tde4_custom_focus_distance_cm": 100.0, **imported.parameters}


def ldpk_errors(text: str, cal, pixels: np.ndarray, ideal: np.ndarray):
    """(distort errors, undistort errors), pixels, of the file's lens by LDPK against our lens's ideal
    pixels (same K) of `pixels`: LDPK distorts the ideal point back to the plate and undistorts the plate
    pixel to the ideal image. A point LDPK refuses counts as an infinite error."""
    imported = import_lens(text)
    parameters = ldpk_parameters(imported)
    size = cal.image_size
    undistorted, ok_u = ldpk.evaluate(imported.model, "undistort", ldpk.unit_from_pixels(pixels, size), parameters)
    distorted, ok_d = ldpk.evaluate(imported.model, "distort", ldpk.unit_from_pixels(ideal, size), parameters)
    undistort_err = np.hypot(*(ldpk.pixels_from_unit(undistorted, size) - ideal).T)
    distort_err = np.hypot(*(ldpk.pixels_from_unit(distorted, size) - pixels).T)
    undistort_err[~ok_u | ~np.isfinite(undistort_err)] = np.inf
    distort_err[~ok_d | ~np.isfinite(distort_err)] = np.inf
    return distort_err, undistort_err


def assert_figures_match(stats, distort_err, undistort_err, rel):
    """The fidelity table's figures (sampled) are what LDPK measures on every pixel."""
    assert stats.distort_max == pytest.approx(distort_err.max(), rel=rel)
    assert stats.undistort_max == pytest.approx(undistort_err.max(), rel=rel)
    assert stats.distort_rms == pytest.approx(np.sqrt(np.mean(distort_err**2)), rel=rel)
    assert stats.undistort_rms == pytest.approx(np.sqrt(np.mean(undistort_err**2)), rel=rel)


@pytest.fixture(scope="module")
def sample():
    """The sample photos' calibration (tests/data/opencv-left, brown), with its trusted region."""
    from test_exchange_fidelity import LEFT
    from zhang_calib.core.options import CalibrationOptions
    from zhang_calib.core.patterns import BoardSpec
    from zhang_calib.core.solve.calibrate import calibrate
    from zhang_calib.detect import detect_photos

    report = detect_photos([LEFT], BoardSpec("chessboard", 9, 6, "25mm"), workers=1)
    return calibrate(report.observations, CalibrationOptions("brown"))


@pytest.mark.parametrize("fmt", ["3de-radial4", "3de-classic"])
def test_every_pixel_of_the_sample_frame_through_ldpk_is_what_the_fidelity_table_says(sample, fmt):
    cal = sample
    text, conversion = tde_lens_text(cal, fmt)
    pixels = every_pixel(cal.image_size)
    ideal = opencv_ideal(cal, pixels)
    distort_err, undistort_err = ldpk_errors(text, cal, pixels, ideal)
    # Over the whole frame and over the trusted region, both directions, maxima and RMS.
    assert_figures_match(conversion.frame, distort_err, undistort_err, rel=0.04)
    mask = trusted_mask(cal)
    trusted = mask[pixels[:, 1].astype(int), pixels[:, 0].astype(int)]
    assert 0.5 < trusted.mean() < 1.0
    assert_figures_match(conversion.trusted, distort_err[trusted], undistort_err[trusted], rel=0.04)
    # The fit is over the trusted region: there it is much better than over the frame.
    assert conversion.trusted.worst < conversion.frame.worst / 5


def test_a_lens_without_distortion_is_ldpk_s_identity_to_float_precision():
    cal = lens("none", {})
    for fmt in ("3de-radial4", "3de-classic"):
        text, conversion = tde_lens_text(cal, fmt)
        assert conversion.badge == "exact"
        pixels = every_pixel(SIZE)
        distort_err, undistort_err = ldpk_errors(text, cal, pixels, pixels)
        assert distort_err.max() < 1e-9 and undistort_err.max() < 1e-9, fmt


@pytest.fixture(scope="module")
def fisheye_lens():
    """A 150-degree fisheye calibrated from synthetic views, its board reaching 70% of the half field."""
    from zhang_calib.core.options import CalibrationOptions
    from zhang_calib.core.solve.calibrate import calibrate
    from zhang_calib.core.synthetic import fisheye_scene

    obs, _, _ = fisheye_scene(12, 9, 6, np.random.default_rng(3), fov_deg=150.0, image_size=(640, 480))
    return calibrate(obs, CalibrationOptions(model="fisheye"))


def opencv_fisheye_ideal(cal, pixels):
    """Our fisheye lens's ideal pixels (same K), by OpenCV's fisheye module (the same Kannala-Brandt
    formula), and which of them lie within PINHOLE_REACH_DEG of the axis."""
    D = np.array([cal.distortion[n] for n in ("k1", "k2", "k3", "k4")])
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-14)
    xy = cv2.fisheye.undistortPoints(pixels.reshape(-1, 1, 2), cal.K, D, criteria=criteria).reshape(-1, 2)
    reach = np.hypot(*xy.T) <= math.tan(math.radians(PINHOLE_REACH_DEG))
    return xy * [cal.fx, cal.fy] + [cal.cx, cal.cy], reach


def test_a_fisheye_in_3des_fisheye_model_through_ldpk(fisheye_lens):
    cal = fisheye_lens
    text, conversion = tde_lens_text(cal, "3de-fisheye8")
    assert import_lens(text).model == "3DE4 Radial - Fisheye, Degree 8"
    pixels = every_pixel(cal.image_size)
    ideal, reach = opencv_fisheye_ideal(cal, pixels)
    pixels, ideal = pixels[reach], ideal[reach]
    distort_err, undistort_err = ldpk_errors(text, cal, pixels, ideal)
    # Where our reading of the model holds the lens, LDPK agrees with it pixel for pixel ...
    ours_d, ours_u = measure_errors(conversion.model, conversion.values, conversion.scale,
                                    Samples(pixels, normalised_from_pixels(cal.K, pixels),
                                            normalised_from_pixels(cal.K, ideal), None, np.array([cal.fx, cal.fy])))
    held = np.isfinite(ours_d) & np.isfinite(ours_u)
    assert np.abs(ours_d - distort_err)[held].max() < 1e-6 and np.abs(ours_u - undistort_err)[held].max() < 1e-6
    # ... and where it does not (past where LDPK clips, in a corner the board never reached), LDPK is
    # hundreds of pixels off as well: the table's "fails".
    assert (~held).any()
    assert (distort_err[~np.isfinite(ours_d)] > 100).all() and (undistort_err[~np.isfinite(ours_u)] > 100).all()
    assert conversion.frame.undistort_max == np.inf
    # Over the trusted region the table's figures are LDPK's.
    mask = trusted_mask(cal)
    trusted = mask[pixels[:, 1].astype(int), pixels[:, 0].astype(int)]
    assert held[trusted].all()
    assert_figures_match(conversion.trusted, distort_err[trusted], undistort_err[trusted], rel=0.04)
    # Far better than the pinhole 3DE model on the same lens, in the region the board covered.
    assert conversion.trusted.worst < convert(cal, "3de-radial4").trusted.worst / 10


def test_3des_import_reads_every_lens_file_we_write(sample, fisheye_lens):
    for fmt, model in TDE_MODELS.items():
        cal = fisheye_lens if fmt == "3de-fisheye8" else sample
        text, conversion = tde_lens_text(cal, fmt)
        imported = import_lens(text)
        assert imported.model == model.label and imported.dynamic == "DISTORTION_STATIC"
        assert list(imported.parameters) == list(model.parameters)  # all of them, in 3DE's order
        assert all(keys == [] for keys in imported.curves.values()) and imported.lut == {}
        assert {n: imported.parameters[n] for n in model.fitted} == conversion.parameters
        assert {n: imported.parameters[n] for n in model.fixed} == model.fixed
        assert text.endswith("<end_of_file>\n")


def keyed_lens() -> TdeLensFile:
    """A zoom lens: its distortion keyed at three focal lengths, and a 2-D table over focal and focus."""
    cam = tde_camera_from_intrinsics(K, SIZE)
    model = TDE_MODELS["3de-radial4"]
    values = dict.fromkeys(model.parameters, 0.0) | {"Distortion - Degree 2": -0.05}
    keys = {"Distortion - Degree 2": (CurveKey(2.4, -0.08), CurveKey(3.5, -0.05, mode="LINEAR"),
                                      CurveKey(5.0, -0.02, (0.1, 0.0), (0.2, 0.01), "USER")),
            "Quartic Distortion - Degree 4": (CurveKey(2.4, 0.01), CurveKey(5.0, 0.002))}
    lut = {"Distortion - Degree 2": ((2.4, 100.0, -0.08), (2.4, 300.0, -0.07), (5.0, 100.0, -0.02))}
    return TdeLensFile("zhang_calib 320x240 zoom", cam, model, values, FOCAL_LENGTH, keys, lut)


def test_a_keyed_lens_file_reads_in_3des_import_and_back():
    lens_file = keyed_lens()
    text = lens_file_text(lens_file)
    imported = import_lens(text)
    assert imported.dynamic == FOCAL_LENGTH and imported.model == "3DE4 Radial - Standard, Degree 4"
    assert imported.curves["Distortion - Degree 2"] == [
        ((2.4, -0.08), (0.0, 0.0), (0.0, 0.0), "SMOOTH"), ((3.5, -0.05), (0.0, 0.0), (0.0, 0.0), "LINEAR"),
        ((5.0, -0.02), (0.1, 0.0), (0.2, 0.01), "USER")]
    assert imported.curves["U - Degree 2"] == [] and len(imported.curves["Quartic Distortion - Degree 4"]) == 2
    assert imported.lut == {"Distortion - Degree 2": [(2.4, 100.0, -0.08), (2.4, 300.0, -0.07), (5.0, 100.0, -0.02)]}
    back, names = parse_lens_file(text)
    assert back.keys == lens_file.keys and back.lut == lens_file.lut and back.values == lens_file.values
    assert back.dynamic == FOCAL_LENGTH and names[1] == "320x240"


def test_a_keyed_file_is_read_at_its_own_focal_length_and_says_so(tmp_path):
    (tmp_path / "zoom.txt").write_text(lens_file_text(keyed_lens()))
    cal = read_tde_lens(tmp_path / "zoom.txt")
    assert "the 3DE lens varies (DISTORTION_DYNAMIC_FOCAL_LENGTH)" in cal.warnings[-1]


def chord_keyed_lens(flat: bool = False) -> TdeLensFile:
    """A zoom lens keyed at uneven focal lengths on curved values, its keys `chord_keys`'s (flat: the same
    keys with (0, 0) tangents, as files were written before)."""
    cam = tde_camera_from_intrinsics(K, SIZE)
    model = TDE_MODELS["3de-radial4"]
    xs = np.array([2.4, 2.55, 2.9, 3.7, 5.0, 5.3])
    curves = {"Distortion - Degree 2": -0.08 + 0.03 * np.sqrt(xs - 2.0), "Quartic Distortion - Degree 4": 0.01 / xs ** 2}
    keys = {n: chord_keys(xs, ys) for n, ys in curves.items()}
    if flat:
        keys = {n: tuple(CurveKey(k.x, k.y, mode=k.mode) for k in ks) for n, ks in keys.items()}
    values = dict.fromkeys(model.parameters, 0.0) | {n: float(ys[0]) for n, ys in curves.items()}
    return TdeLensFile("zhang_calib 320x240 zoom", cam, model, values, FOCAL_LENGTH, keys)


def test_the_keys_tangents_make_a_bezier_or_hermite_reading_the_straight_line(tmp_path):
    lens_file = chord_keyed_lens()
    text = lens_file_text(lens_file)
    imported = import_lens(text)  # 3DE's import loop reads it
    for name, keys in imported.curves.items():
        if not keys:
            continue
        assert all(mode == "LINEAR" for *_, mode in keys)
        points = np.array([k[0] for k in keys])
        chords = np.diff(points, axis=0)
        # Tangents from the key along the chords: tangent1 back to the previous key, tangent2 on to the next,
        # a third of the way; the ends continue their one chord.
        assert np.allclose([k[1] for k in keys], -np.vstack([chords[:1], chords]) / 3, rtol=0, atol=1e-15)
        assert np.allclose([k[2] for k in keys], np.vstack([chords, chords[-1:]]) / 3, rtol=0, atol=1e-15)
        for (x0, y0), (x1, y1) in zip(points, points[1:]):
            for s in (0.25, 0.5, 0.75):
                x = x0 + s * (x1 - x0)
                line = y0 + s * (y1 - y0)
                assert abs(curve_value(keys, x, "linear") - line) < 1e-12
                assert abs(curve_value(keys, x, "bezier") - line) < 1e-9, (name, x)
                assert abs(curve_value(keys, x, "hermite") - line) < 1e-9, (name, x)
    # Our reader reads the tangents back as written, and the older files' (0, 0) ones as before.
    back, _ = parse_lens_file(text)
    assert back.keys == lens_file.keys
    flat = chord_keyed_lens(flat=True)
    back_flat, _ = parse_lens_file(lens_file_text(flat))
    assert back_flat.keys == flat.keys and all(k.tangent1 == k.tangent2 == (0.0, 0.0)
                                               for ks in back_flat.keys.values() for k in ks)
    for i, written in enumerate((lens_file, flat)):
        (tmp_path / f"zoom{i}.txt").write_text(lens_file_text(written))
        assert "varies (DISTORTION_DYNAMIC_FOCAL_LENGTH)" in read_tde_lens(tmp_path / f"zoom{i}.txt").warnings[-1]
    # What (0, 0) tangents leave open: a Hermite reading of them is flat at every key, an S between keys
    # (its Bezier stays on the chord: all four points are on it).
    keys = import_lens(lens_file_text(flat)).curves["Distortion - Degree 2"]
    (x0, y0), (x1, y1) = keys[3][0], keys[4][0]
    x = x0 + 0.25 * (x1 - x0)
    line = y0 + 0.25 * (y1 - y0)
    assert abs(curve_value(keys, x, "bezier") - line) < 1e-9
    assert curve_value(keys, x, "hermite") - line == pytest.approx((0.15625 - 0.25) * (y1 - y0), rel=1e-9)


def test_a_file_with_broken_keys_reads_and_we_never_write_one(tmp_path):
    # Public 3DE4 curve-editor scripts set a key's mode to BROKEN (its two tangents differ): a lens file
    # 3DE writes after such an edit holds it, and our reader takes it as it takes the other modes.
    text = lens_file_text(chord_keyed_lens())
    broken = text.replace(" LINEAR\n", " BROKEN\n", 1)
    assert broken != text
    back, _ = parse_lens_file(broken)
    assert "BROKEN" in {k.mode for ks in back.keys.values() for k in ks}
    (tmp_path / "broken.txt").write_text(broken)
    assert "varies (DISTORTION_DYNAMIC_FOCAL_LENGTH)" in read_tde_lens(tmp_path / "broken.txt").warnings[-1]
    with pytest.raises(InputError, match="mode is one of SMOOTH, LINEAR, CONSTANT, USER, not 'BROKEN'"):
        lens_file_text(back)
    with pytest.raises(InputError, match="a curve key is 'x y t1x t1y t2x t2y MODE'"):
        parse_lens_file(text.replace(" LINEAR\n", " WOBBLY\n", 1))


def test_the_older_layout_still_reads():
    text = ("zhang_calib 320x240 3de-classic\n3.6 2.7 3.0 1.3333 0.0 0.0 1.0\n0\n3DE Classic LD Model\n"
            "Distortion\n-0.1\nAnamorphic Squeeze\n1.0\nCurvature X\n0.0\nCurvature Y\n0.0\nQuartic Distortion\n0.01\n")
    cam, model, params = parse_tde_lens(text)
    assert model == "tde-classic" and params == {"Distortion": -0.1, "Curvature X": 0.0, "Curvature Y": 0.0,
                                                 "Quartic Distortion": 0.01}
    assert cam.image_size == (320, 240) and cam.focal_cm == 3.0


def test_filmback_focal_and_lens_centre_as_3de_defines_them():
    cal = lens()
    text, _ = tde_lens_text(cal, "3de-radial4", sensor_mm=24.0)
    imported = import_lens(text)
    (w_fb, h_fb), pa, w, h = imported.filmback, imported.pixel_aspect, *SIZE
    assert imported.model == "3DE4 Radial - Standard, Degree 4"
    assert w_fb == 2.4 and pa == pytest.approx(K[1, 1] / K[0, 0], rel=1e-15)
    assert h_fb == pytest.approx(w_fb * h / (w * pa), rel=1e-15) and imported.film_aspect == pytest.approx(w_fb / h_fb)
    assert imported.focal == pytest.approx(K[0, 0] * w_fb / w, rel=1e-15)
    # The lens centre offset is the principal point's distance from the frame centre, y up, in cm.
    assert imported.lco[0] == pytest.approx(((K[0, 2] + 0.5) - w / 2) * w_fb / w, rel=1e-13)
    assert imported.lco[1] == pytest.approx((h / 2 - (K[1, 2] + 0.5)) * h_fb / h, rel=1e-13)
    assert imported.parameters["Phi - Cylindric Direction"] == 0.0 and imported.parameters["B - Cylindric Bending"] == 0.0


def test_read_back(tmp_path):
    cal = lens()
    write_tde_lens(cal, tmp_path / "lens.txt")
    back = load_any(tmp_path / "lens.txt")
    assert np.abs(back.K - cal.K).max() < 1e-9 and back.image_size == SIZE
    assert back.model == "brown" and "fitted with our brown model" in back.warnings[0]
    # Exact where the mapping is: a lens without distortion comes back without distortion.
    pinhole = lens("none", {})
    write_tde_lens(pinhole, tmp_path / "pinhole.txt", "3de-classic")
    again = read_tde_lens(tmp_path / "pinhole.txt")
    assert again.model == "none" and np.abs(again.K - pinhole.K).max() < 1e-9 and not again.warnings
    assert convert(pinhole, "3de-classic").badge == "exact"


def test_refusals(tmp_path):
    text, _ = tde_lens_text(lens(), "3de-radial4")
    with pytest.raises(InputError, match="uses 3DE's '3DE4 Radial - Beam Splitter' model; we read"):
        parse_tde_lens(text.replace("3DE4 Radial - Standard, Degree 4", "3DE4 Radial - Beam Splitter"))
    # An anamorphic lens file is read (docs/anamorphic.md), but only with the anamorphic model's parameters.
    relabelled = tmp_path / "relabelled.txt"
    relabelled.write_text(text.replace("3DE4 Radial - Standard, Degree 4", "3DE4 Anamorphic - Standard, Degree 4"))
    with pytest.raises(InputError, match=r"relabelled.txt: '3DE4 Anamorphic - Standard, Degree 4' has no parameter "
                       r"'Distortion - Degree 2'"):
        read_tde_lens(relabelled)
    with pytest.raises(InputError, match="line 8: a curve key is 'x y t1x t1y t2x t2y MODE'"):
        parse_tde_lens(text.replace("\n0\nU - Degree 2", "\n1\nU - Degree 2", 1))
    with pytest.raises(InputError, match="ends where 3DE's import expects a 2-D lookup table sample"):
        parse_tde_lens(text + "<begin_2dlut_samples>\nDistortion - Degree 2\n2\n3.0 100.0 -0.1\n")
    with pytest.raises(InputError, match="lacks the parameter"):
        parse_tde_lens("\n".join(text.splitlines()[:7] + ["<end_of_file>"]))
    with pytest.raises(InputError, match="line 7: the number of curve keys of 'Distortion - Degree 2' must be a number"):
        parse_tde_lens(text.replace("\n0\nU - Degree 2", "\nx\nU - Degree 2"))
    bent = text.replace("B - Cylindric Bending\n0.0", "B - Cylindric Bending\n0.01")
    with pytest.raises(InputError, match="B - Cylindric Bending = 0.01"):
        parse_tde_lens(bent)
    with pytest.raises(InputError, match="does not say the image size"):
        parse_tde_lens(text.replace("zhang_calib 320x240", "my lens"))
    with pytest.raises(InputError, match="unknown 3DE lens format"):
        tde_lens_text(lens(), "3de-anamorphic")
    with pytest.raises(InputError, match="has no parameter 'Squeeze'"):
        lens_file_text(TdeLensFile("a", TdeCamera(3.0, (3.6, 2.4), (0, 0), 1.0, SIZE), TDE_MODELS["3de-classic"],
                                   {"Squeeze": 1.0}))
    with pytest.raises(InputError, match="mode is one of SMOOTH, LINEAR, CONSTANT, USER"):
        bad = keyed_lens()
        lens_file_text(TdeLensFile(bad.name, bad.camera, bad.model, bad.values, bad.dynamic,
                                   {"Distortion - Degree 2": (CurveKey(1.0, 0.0, mode="BEZIER"),)}))
    skewed = lens()
    skewed.K = skewed.K.copy()
    skewed.K[0, 1] = 1.0
    with pytest.raises(InputError, match="K has skew 1 px, which 3DEqualizer.s camera cannot show"):
        tde_lens_text(skewed)
    (tmp_path / "notes.txt").write_text("hello\n")
    with pytest.raises(InputError, match="cannot tell what this .txt is"):
        load_any(tmp_path / "notes.txt")
