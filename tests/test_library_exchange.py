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
