"""A lens library in other tools' files, each read back the way that tool reads it: Unreal's .ulens by
its importer's rules and its spherical model's formula (Epic's LensFileExchangeFormat.cpp,
SphericalLensDistortionModelHandler.cpp), OpenTrackIO's samples by the published schema (jsonschema)
and OpenLensIO's model equations."""
from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import numpy as np
import pytest

from zhang_calib.core.errors import InputError
from zhang_calib.core.library.build import build_library
from zhang_calib.core.library.evaluate import calibration_at
from zhang_calib.core.lens.camera_model import global_vector, project_camera_points
from zhang_calib.core.lens.distortion import full_vector
from zhang_calib.core.options import CalibrationOptions
from zhang_calib.exchange.opentrackio import encoders, lens_sample
from zhang_calib.exchange.ulens import implied_sensor_mm, ulens_json
from tests.test_library import station_inputs

SCHEMA = Path(__file__).parent / "data" / "opentrackio" / "schema.json"


@pytest.fixture(scope="module")
def library():
    return build_library(station_inputs(focals=(18.0, 30.0, 42.0, 55.0), n_views=10), CalibrationOptions(model="brown"))


def frame_rays(cal, n=15):
    """(N, 3) the rays our lens sends through a grid over the whole frame, corners included."""
    from zhang_calib.core.trust.quality import rays

    w, h = cal.image_size
    u, v = np.meshgrid(np.linspace(0, w - 1, n), np.linspace(0, h - 1, n))
    points, ok = rays(cal, np.column_stack([u.ravel(), v.ravel()]))
    assert ok.all()
    return points


def our_pixels(cal, points):
    g = global_vector(np.asarray(cal.K, float), full_vector(cal.model, cal.distortion))
    return project_camera_points(g, points, model=cal.model)[0]


# ---- Unreal: the importer's parsing and the spherical model's ComputeDistortedUV ----

def unreal_tables(data: dict) -> dict:
    """{table name: (headers, rows)} parsed as FLensFileParameterTableImporter does: the header split on
    ',' with the blanks trimmed, the data split on ';' then ',' into floats (32-bit, as Unreal stores)."""
    tables = {}
    for table in data["cameraParameterTables"]:
        headers = [h.strip() for h in table["header"].split(",")]
        rows = [np.array([np.float32(x) for x in row.split(",")], np.float64) for row in table["data"].split(";")
                if row.strip()]
        assert all(len(r) == len(headers) for r in rows)
        tables[table["parameterName"]] = (headers, np.array(rows))
    return tables


def unreal_evaluate(tables: dict, name: str, focus_cm: float, zoom_mm: float) -> np.ndarray:
    """A table's parameters at (focus, zoom): the straight line between the rows either side along zoom,
    then along focus (the least any interpolation of the rows does)."""
    headers, rows = tables[name]
    focus_values = np.unique(rows[:, 0])

    def at_focus(f):
        sub = rows[rows[:, 0] == f]
        sub = sub[np.argsort(sub[:, 1])]
        return np.array([np.interp(zoom_mm, sub[:, 1], sub[:, k]) for k in range(2, len(headers))])

    if len(focus_values) == 1:
        return at_focus(focus_values[0])
    i = int(np.clip(np.searchsorted(focus_values, focus_cm), 1, len(focus_values) - 1))
    a, b = focus_values[i - 1], focus_values[i]
    t = (focus_cm - a) / (b - a)
    return (1 - t) * at_focus(a) + t * at_focus(b)


def unreal_pixels(data: dict, focus_cm: float, zoom_mm: float, points: np.ndarray) -> np.ndarray:
    """Pixels (OpenCV's integer centres) where Unreal's spherical model puts camera-frame rays."""
    tables = unreal_tables(data)
    fx, fy = unreal_evaluate(tables, "FocalLengthTable", focus_cm, zoom_mm)
    cx, cy = unreal_evaluate(tables, "ImageCenterTable", focus_cm, zoom_mm)
    k1, k2, k3, p1, p2 = unreal_evaluate(tables, "DistortionTable", focus_cm, zoom_mm)
    x, y = points[:, 0] / points[:, 2], points[:, 1] / points[:, 2]
    r2 = x * x + y * y
    radial = 1 + k1 * r2 + k2 * r2 ** 2 + k3 * r2 ** 3
    xd = x * radial + p2 * (r2 + 2 * x * x) + 2 * p1 * x * y
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    w, h = data["imageDimensions"]["width"], data["imageDimensions"]["height"]
    uv = np.column_stack([xd * fx + cx, yd * fy + cy])  # distorted UV, 0..1, v down
    return uv * [w, h] - 0.5


def test_ulens_tables_equal_our_interpolation(library):
    data = ulens_json(library, implied_sensor_mm(library))
    assert data["metadata"]["type"] == "LensFile" and data["metadata"]["version"] == "0.0.0"
    assert data["metadata"]["lensInfo"]["distortionModel"] == "Spherical"
    assert (data["metadata"]["fxFyUnits"], data["metadata"]["cxCyUnits"]) == ("Normalized", "Normalized")
    assert data["sensorDimensions"]["units"] == "Millimeters"
    assert [t["parameterName"] for t in data["cameraParameterTables"]] == [
        "FocalLengthTable", "ImageCenterTable", "NodalOffsetTable", "DistortionTable"]
    headers, _ = unreal_tables(data)["DistortionTable"]
    assert headers == ["FocusEncoder", "ZoomEncoder", "K1", "K2", "K3", "P1", "P2"]
    worst = 0.0
    for zoom in (18.0, 24.0, 30.0, 36.5, 42.0, 50.0, 55.0):  # the stations and settings between them
        cal = calibration_at(library, zoom)
        points = frame_rays(cal)
        error = np.abs(unreal_pixels(data, 200.0, zoom, points) - our_pixels(cal, points)).max()
        worst = max(worst, error)
    assert worst < 0.01


def test_ulens_refuses_a_lens_unreal_cannot_hold(library):
    from dataclasses import replace

    fisheye = replace(library, model="fisheye")
    with pytest.raises(InputError, match="Unreal's spherical lens model holds k1, k2, k3, p1 and p2"):
        ulens_json(fisheye, 23.5)


# ---- OpenTrackIO: the schema, and OpenLensIO's equations ----

def openlensio_pixels(sample: dict, points: np.ndarray) -> np.ndarray:
    """OpenLensIO's projection matrix characterisation with Delta_C = 0: eps_d = D(F (x, y)) + Delta_P, D
    Brown-Conrady U-D in millimetres (radial terms alternate numerator and denominator), then to pixels
    (the screen's centre, 0 mm, is the frame's centre, (W - 1) / 2 in integer pixel centres)."""
    lens = sample["lens"]
    camera = sample["static"]["camera"]
    F = lens["pinholeFocalLength"]
    l1, l2, l3, l4, l5, l6 = lens["distortion"][0]["radial"]
    q1, q2 = lens["distortion"][0]["tangential"]
    ex, ey = F * points[:, 0] / points[:, 2], F * points[:, 1] / points[:, 2]
    r2 = ex * ex + ey * ey
    R = (1 + l1 * r2 + l3 * r2 ** 2 + l5 * r2 ** 3) / (1 + l2 * r2 + l4 * r2 ** 2 + l6 * r2 ** 3)
    dx = R * ex + 2 * q1 * ex * ey + q2 * (r2 + 2 * ex * ex)
    dy = R * ey + 2 * q2 * ex * ey + q1 * (r2 + 2 * ey * ey)
    dx, dy = dx + lens["projectionOffset"]["x"], dy + lens["projectionOffset"]["y"]
    W, H = camera["activeSensorResolution"]["width"], camera["activeSensorResolution"]["height"]
    w, h = camera["activeSensorPhysicalDimensions"]["width"], camera["activeSensorPhysicalDimensions"]["height"]
    return np.column_stack([dx * W / w + (W - 1) / 2, dy * H / h + (H - 1) / 2])


def test_opentrackio_samples_are_valid_and_describe_our_lens(library):
    schema = json.loads(SCHEMA.read_text())
    validator = jsonschema.Draft202012Validator(schema)
    sensor = implied_sensor_mm(library)
    for zoom in (18.0, 27.0, 55.0):
        cal = calibration_at(library, zoom)
        sample = lens_sample(cal, sensor, name=f"{zoom:g}mm", focus_m=2.0, encoders=encoders(library, zoom, 2.0),
                             lens_name=library.name, frame=12)
        errors = sorted(validator.iter_errors(sample), key=str)
        assert not errors, errors[0].message
        points = frame_rays(cal)
        assert np.abs(openlensio_pixels(sample, points) - our_pixels(cal, points)).max() < 1e-6
        assert sample["lens"]["encoders"]["zoom"] == pytest.approx((zoom - 18) / 37)
    broken = dict(sample, lens=dict(sample["lens"], pinholeFocalLength=-1.0))
    assert list(validator.iter_errors(broken)), "the schema must refuse a negative focal length"


# ---- 3DEqualizer: one lens file keyed on focal length, read by 3DE's import, evaluated by LDPK ----

@pytest.fixture(scope="module")
def steady_zoom():
    """The synthetic zoom with its principal point held still (3DE's lens has one lens centre), its stations
    shot without noise so that the library's principal point is the same at every setting."""
    from zhang_calib.core.library.build import StationInput
    from zhang_calib.core.library.synthetic import zoom_station

    rng = np.random.default_rng(4)
    inputs = []
    for f in (18.0, 30.0, 42.0, 55.0):
        settings, obs = zoom_station(f, rng, n_views=10, noise_px=1e-6, centre_drift=0.0)
        inputs.append(StationInput(f"synthetic/{f:g}mm", settings, {"focal": "given", "focus": "given"}, obs))
    return build_library(inputs, CalibrationOptions(model="brown"))


@pytest.fixture(scope="module")
def steady_zoom_file(steady_zoom):
    from zhang_calib.exchange.tde import lens_file_text
    from zhang_calib.exchange.tde_library import library_lens_file

    built = library_lens_file(steady_zoom, "3de-radial4", implied_sensor_mm(steady_zoom))
    return built, lens_file_text(built.lens)


def tde_at_focal(imported, focal_cm: float, x: float | None = None, reading: str = "linear") -> dict:
    """LDPK's parameters at a focal length (and at x on the curves: the focal length, or the focus distance
    in cm) from what 3DE's import read: each keyed parameter its curve's value there, read as `reading`
    (test_exchange_tde.curve_value; "linear": the straight line between the keys either side, as every key
    is LINEAR), the others their value."""
    from tests.test_exchange_tde import curve_value

    values = dict(imported.parameters)
    for name, keys in imported.curves.items():
        if keys:
            assert all(k[3] == "LINEAR" for k in keys)
            values[name] = curve_value(keys, focal_cm if x is None else x, reading)
    return {"tde4_focal_length_cm": focal_cm, "tde4_filmback_width_cm": imported.filmback[0],
            "tde4_filmback_height_cm": imported.filmback[1], "tde4_lens_center_offset_x_cm": imported.lco[0],
            "tde4_lens_center_offset_y_cm": imported.lco[1], "tde4_pixel_aspect": imported.pixel_aspect,
            "tde4_custom_focus_distance_cm": 100.0, **values}


def ldpk_maps(imported, cal, pixels, x=None, reading="linear"):
    """3DE's lens (LDPK, at the focal length 3DE's camera has for our lens: fx times the filmback over the
    image width; its curves read as `reading`, tde_at_focal) beside our lens (OpenCV) at plate pixels:
    (where 3DE distorts our lens's ideal pixels to, where 3DE undistorts the plate pixels to (through our
    K), our ideal pixels), (N, 2) each, a point LDPK refuses NaN. The two pinholes may differ (3DE's lens
    centre is one for the whole range): each side's ray goes through its own pinhole."""
    from zhang_calib.core.tools.tde import TdeCamera, intrinsics_from_tde_camera
    from tests import ldpk
    from tests.test_exchange_fidelity import opencv_ideal

    size = cal.image_size
    focal_cm = cal.fx * imported.filmback[0] / size[0]
    parameters = tde_at_focal(imported, focal_cm, x, reading)
    K3 = intrinsics_from_tde_camera(TdeCamera(focal_cm, imported.filmback, imported.lco, imported.pixel_aspect, size))
    K = np.asarray(cal.K, float)
    f, c, f3, c3 = K[[0, 1], [0, 1]], K[[0, 1], [2, 2]], K3[[0, 1], [0, 1]], K3[[0, 1], [2, 2]]
    ideal = opencv_ideal(cal, pixels)  # our lens: plate pixel -> ideal pixel through K
    undistorted, ok_u = ldpk.evaluate(imported.model, "undistort", ldpk.unit_from_pixels(pixels, size), parameters)
    undistorted = (ldpk.pixels_from_unit(undistorted, size) - c3) / f3 * f + c
    distorted, ok_d = ldpk.evaluate(imported.model, "distort",
                                    ldpk.unit_from_pixels((ideal - c) / f * f3 + c3, size), parameters)
    distorted = ldpk.pixels_from_unit(distorted, size)
    undistorted[~ok_u] = np.nan
    distorted[~ok_d] = np.nan
    return distorted, undistorted, ideal


def ldpk_against_ours(imported, cal, pixels, x=None, reading="linear"):
    """(distort, undistort) errors, pixels, of 3DE's lens against ours at plate pixels (ldpk_maps); inf
    where LDPK refuses a point."""
    distorted, undistorted, ideal = ldpk_maps(imported, cal, pixels, x, reading)
    return (np.nan_to_num(np.hypot(*(distorted - pixels).T), nan=np.inf),
            np.nan_to_num(np.hypot(*(undistorted - ideal).T), nan=np.inf))


@pytest.mark.slow
def test_a_zoom_in_one_3de_file_through_3des_import_and_ldpk(steady_zoom, steady_zoom_file):
    from tests.test_exchange_tde import import_lens
    from zhang_calib.core.trust.quality import trusted_mask
    from zhang_calib.exchange.fidelity import convert

    built, text = steady_zoom_file
    imported = import_lens(text)
    assert imported.model == "3DE4 Radial - Standard, Degree 4" and imported.dynamic == "DISTORTION_DYNAMIC_FOCAL_LENGTH"
    fitted = ("Distortion - Degree 2", "U - Degree 2", "V - Degree 2", "Quartic Distortion - Degree 4",
              "U - Degree 4", "V - Degree 4")
    assert all(len(imported.curves[n]) == len(built.keys) for n in fitted)
    assert imported.curves["B - Cylindric Bending"] == [] and imported.parameters["B - Cylindric Bending"] == 0.0
    # The keys run over the whole range: the stations are among them.
    assert {18.0, 30.0, 42.0, 55.0} <= {k.focal_mm for k in built.keys}
    assert built.centre_miss_px < 1e-3  # a lens whose principal point stays put: 3DE's one lens centre holds it
    # Every curve's tangents make a Bezier or Hermite reading of it the straight line between keys.
    from tests.test_exchange_tde import curve_value
    for name in fitted:
        keys = imported.curves[name]
        for (x0, y0), (x1, y1) in zip((k[0] for k in keys), (k[0] for k in keys[1:])):
            line = 0.5 * (y0 + y1)
            for reading in ("bezier", "hermite"):
                assert abs(curve_value(keys, 0.5 * (x0 + x1), reading) - line) < 1e-9, (name, x0, reading)
    # The ends, a station, and settings between keys and between stations.
    between = 0.5 * (built.keys[7].focal_mm + built.keys[8].focal_mm)
    for focal in (18.0, 30.0, 55.0, between, 36.5):
        cal = calibration_at(steady_zoom, focal)
        w, h = cal.image_size
        u, v = np.meshgrid(np.arange(0, w, 6.0), np.arange(0, h, 6.0))
        pixels = np.column_stack([u.ravel(), v.ravel()])
        mask = trusted_mask(cal)
        pixels = pixels[mask[pixels[:, 1].astype(int), pixels[:, 0].astype(int)]]
        distort_err, undistort_err = ldpk_against_ours(imported, cal, pixels)
        figure = convert(cal, "3de-radial4").judged.worst  # the fidelity table's, at this setting
        worst = max(distort_err.max(), undistort_err.max())
        assert worst <= figure + 0.01, (focal, worst, figure)


@pytest.mark.slow
def test_library_export_writes_the_3de_file(steady_zoom, steady_zoom_file, tmp_path, capsys):
    from zhang_calib.cli import main
    from zhang_calib.core.library.record import save_library

    saved = tmp_path / "steady.json"
    save_library(steady_zoom, saved)
    out = tmp_path / "lens.txt"
    for _ in range(2):  # the second run replaces the 3DE lens file the first wrote
        assert main(["library", "export", str(saved), "--format", "3de-radial4", "-o", str(out)]) == 0
    built, text = steady_zoom_file
    assert out.read_text() == text
    printed = capsys.readouterr()
    assert f"DISTORTION_DYNAMIC_FOCAL_LENGTH, {len(built.keys)} keys per parameter from 18 to 55 mm" in printed.out
    assert f"misses our lens by up to {built.worst_px:.3g} px over the trusted region" in printed.out
    assert "lens centre" not in printed.err  # it stays put


@pytest.fixture(scope="module")
def focus_library():
    """The synthetic zoom at two focal lengths, each at two focus distances."""
    from zhang_calib.core.library.build import StationInput
    from zhang_calib.core.library.synthetic import zoom_station

    rng = np.random.default_rng(6)
    inputs = []
    for f in (18.0, 55.0):
        for focus in (1.0, 4.0):
            settings, obs = zoom_station(f, rng, focus_m=focus, n_views=8)
            inputs.append(StationInput(f"synthetic/{f:g}mm@{focus:g}m", settings, {"focal": "given", "focus": "given"},
                                       obs))
    return build_library(inputs, CalibrationOptions(model="radial2"))


def test_library_3de_export_refusals(library, focus_library, tmp_path, capsys):
    from zhang_calib.cli import main
    from zhang_calib.core.io import save_calibration
    from zhang_calib.core.library.record import save_library
    from zhang_calib.exchange.tde_library import library_lens_file

    saved, focused = tmp_path / "zoom.json", tmp_path / "focus.json"
    save_library(library, saved)
    save_library(focus_library, focused)
    notes = tmp_path / "notes.txt"
    notes.write_text("shot notes\n")
    summary = tmp_path / "summary.txt"
    summary.write_text("zhang_calib calibration summary\n")
    cal_json = tmp_path / "cal.json"
    save_calibration(calibration_at(library, 24.0), cal_json)
    cases = [
        (["-o", str(tmp_path / "lens.nk")], f"error: {tmp_path / 'lens.nk'}: the 3de-radial4 format needs a file name "
                                             "ending in .txt"),
        (["-o", str(notes)], f"error: {notes} exists and is not a file zhang_calib wrote"),
        (["-o", str(summary)], f"error: {summary} holds a calibration summary; refusing to replace it"),
        (["-o", str(tmp_path / "l.txt"), "--frames", str(notes)], "error: --frames is for --format opentrackio"),
        (["-o", str(saved.with_suffix(".txt")), "--sensor-width", "-3"], "error: --sensor-width"),
    ]
    for extra, message in cases:
        assert main(["library", "export", str(saved), "--format", "3de-radial4", *extra]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith(message), (extra, err)
    assert main(["library", "export", str(focused), "--format", "3de-classic", "-o", str(tmp_path / "f.txt")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["error: the library varies both focal length and focus; its 3DE lens file varies with one of "
                   "them: export --format ulens for the whole grid"]
    assert notes.read_text() == "shot notes\n" and not (tmp_path / "f.txt").exists()
    with pytest.raises(InputError, match="unknown 3DE lens format '3de-anamorphic'"):
        library_lens_file(library, "3de-anamorphic")
    from dataclasses import replace
    with pytest.raises(InputError, match="3DEqualizer's camera has no skew"):
        skewed = replace(library.stations[0].calibration)
        skewed.K = skewed.K.copy()
        skewed.K[0, 1] = 0.5
        library_lens_file(replace(library, stations=[replace(library.stations[0], calibration=skewed),
                                                     *library.stations[1:]]))


@pytest.mark.slow
def test_a_drifting_principal_point_is_what_3des_one_lens_centre_misses(tmp_path, capsys):
    from tests.test_exchange_tde import import_lens
    from zhang_calib.cli import main
    from zhang_calib.core.library.build import StationInput
    from zhang_calib.core.library.record import save_library
    from zhang_calib.core.library.synthetic import zoom_station

    rng = np.random.default_rng(4)
    inputs = []
    for f in (18.0, 36.0, 55.0):
        settings, obs = zoom_station(f, rng, n_views=10, noise_px=1e-6)  # the principal point drifts 10 px, 8 px
        inputs.append(StationInput(f"synthetic/{f:g}mm", settings, {"focal": "given", "focus": "given"}, obs))
    saved = tmp_path / "drift.json"
    library = build_library(inputs, CalibrationOptions(model="radial2"))
    save_library(library, saved)
    out = tmp_path / "drift.txt"
    assert main(["library", "export", str(saved), "--format", "3de-classic", "-o", str(out), "--sensor-width",
                 "23.5"]) == 0
    imported = import_lens(out.read_text())
    assert imported.model == "3DE Classic LD Model" and imported.curves["Anamorphic Squeeze"] == []
    # The file's one lens centre, in pixels (docs/conventions.md), against the lens's own at every key.
    w, h = library.image_size
    (w_fb, h_fb), (lx, ly) = imported.filmback, imported.lco
    centre = np.array([(lx / w_fb + 0.5) * w - 0.5, (0.5 - ly / h_fb) * h - 0.5])
    assert all(len(keys) > 3 for name, keys in imported.curves.items() if name != "Anamorphic Squeeze")
    offsets = []
    for focal in (18.0, 36.0, 55.0):
        cal = calibration_at(library, focal)
        offsets.append(np.hypot(cal.cx - centre[0], cal.cy - centre[1]))
    warning = capsys.readouterr().err.strip().splitlines()
    assert len(warning) == 1 and "3DE's lens has one lens centre and pixel aspect for the whole range" in warning[0]
    said = float(warning[0].split("up to ")[1].split(" px")[0])
    # The long end's principal point is farthest from the file's mean one (the truth drifts 10 px by 8 px, faster
    # at the long end), and the pixel aspect hardly changes: the figure is that distance.
    assert said == pytest.approx(max(offsets), rel=0.01) and max(offsets) == offsets[-1]


@pytest.mark.slow
def test_a_focus_pull_in_one_3de_file_keyed_on_focus_distance(tmp_path, capsys):
    from tests.test_exchange_tde import import_lens
    from zhang_calib.cli import main
    from zhang_calib.core.library.build import StationInput
    from zhang_calib.core.library.record import save_library
    from zhang_calib.core.library.synthetic import zoom_station
    from zhang_calib.core.trust.quality import trusted_mask
    from zhang_calib.exchange.fidelity import convert

    rng = np.random.default_rng(8)
    inputs = []
    for focus in (1.0, 2.0, 4.0):  # 35 mm pulled from 1 m to 4 m: it breathes, its distortion changes
        settings, obs = zoom_station(35.0, rng, focus_m=focus, n_views=10, noise_px=1e-6)
        inputs.append(StationInput(f"synthetic/35mm@{focus:g}m", settings, {"focal": "given", "focus": "given"}, obs))
    library = build_library(inputs, CalibrationOptions(model="radial2"))
    saved, out = tmp_path / "pull.json", tmp_path / "pull.txt"
    save_library(library, saved)
    assert main(["library", "export", str(saved), "--format", "3de-radial4", "-o", str(out)]) == 0
    printed = capsys.readouterr()
    assert "DISTORTION_DYNAMIC_FOCUS_DISTANCE" in printed.out and "keys per parameter focus 1 to 4 m at 35 mm" in printed.out
    # At 35 mm the board pins the principal point and pixel aspect less well: the stations' differ by 0.1 px
    # (cy) and 3DE's one lens centre misses them by what the export says; the test allows that on top.
    warning = printed.err.strip().splitlines()
    assert len(warning) == 1 and "3DE's lens has one lens centre" in warning[0]
    centre_miss = float(warning[0].split("up to ")[1].split(" px")[0])
    assert 0.01 < centre_miss < 0.2
    imported = import_lens(out.read_text())
    assert imported.dynamic == "DISTORTION_DYNAMIC_FOCUS_DISTANCE"
    xs = [k[0][0] for k in imported.curves["Distortion - Degree 2"]]
    assert xs[0] == pytest.approx(100.0) and xs[-1] == pytest.approx(400.0) and 200.0 in xs
    for focus in (1.0, 1.5, 2.0, 3.0, 4.0):  # the ends, a station, between stations
        cal = calibration_at(library, 35.0, focus)
        w, h = cal.image_size
        u, v = np.meshgrid(np.arange(0, w, 8.0), np.arange(0, h, 8.0))
        pixels = np.column_stack([u.ravel(), v.ravel()])
        mask = trusted_mask(cal)
        pixels = pixels[mask[pixels[:, 1].astype(int), pixels[:, 0].astype(int)]]
        distort_err, undistort_err = ldpk_against_ours(imported, cal, pixels, x=100.0 * focus)
        figure = convert(cal, "3de-radial4").judged.worst
        worst = max(distort_err.max(), undistort_err.max())
        assert worst <= figure + centre_miss + 0.01, (focus, worst, figure)
