"""The image circle (core/lens/image_circle.py): found in the photos, stored, and never trusted outside,
never asked to be covered, never counted in coverage or an ST map's valid share.

Its truths: the rendered circular fisheye of tests/data/fisheye/equidistant (SOURCE.md: 190 degrees
across a circle of radius 600 px, f = 361.868 px per radian times 95 degrees, about (585.1, 589.9));
synthetic thumbnails with a known disc; a synthetic circular fisheye of 190 degrees.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from zhang_calib.core.errors import InputError
from zhang_calib.core.io import load_observations, observations_from_json, observations_to_json, save_observations
from zhang_calib.core.lens import image_circle
from zhang_calib.core.lens.fisheye import theta_d
from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.solve.calibrate import calibrate
from zhang_calib.core.synthetic import fisheye_scene
from zhang_calib.core.tools.stmap import build_stmap
from zhang_calib.core.trust import trusted_region
from zhang_calib.core.trust.field_of_view import angles_deg, fields_of_view
from zhang_calib.core.trust.quality import coverage_cell_centres, trusted_mask
from zhang_calib.core.types import Calibration

EQUIDISTANT = Path(__file__).parent / "data" / "fisheye" / "equidistant"


def disc_thumbnails(size, centre, radius, count=6, seed=0, dark=6.0, rim=90.0):
    """Thumbnails of photos through a lens lighting a disc: random bright content inside, a dim rim
    (vignetting to `rim` grey levels), noise outside."""
    rng = np.random.default_rng(seed)
    tw, th = image_circle.thumbnail_size(size)
    w, h = size
    u = (np.arange(tw) + 0.5) * w / tw - 0.5
    v = (np.arange(th) + 0.5) * h / th - 0.5
    U, V = np.meshgrid(u, v)
    r = np.hypot(U - centre[0], V - centre[1])
    # The share of each thumbnail pixel inside the disc (area-averaged edge), about.
    pixel = w / tw
    inside = np.clip((radius - r) / pixel + 0.5, 0, 1)
    shading = rim + (200 - rim) * np.clip(1 - (r / radius) ** 2, 0, 1)
    out = []
    for _ in range(count):
        content = shading * rng.uniform(0.5, 1.0, (th, tw))
        out.append(np.clip(inside * content + (1 - inside) * (dark + rng.normal(0, 2, (th, tw))), 0, 255).astype(np.uint8))
    return out


@pytest.mark.parametrize("size, centre, radius", [
    ((1000, 800), (506.0, 396.0), 390.0),  # a circular fisheye: the whole circle inside the frame
    ((848, 800), (420.0, 405.0), 470.0),  # a T265-like lens: the circle cut by the top and bottom edges
])
def test_a_disc_is_found_to_within_a_thumbnail_pixel_and_never_outside(size, centre, radius):
    found = image_circle.estimate(disc_thumbnails(size, centre, radius), size)
    pixel = max(size) / image_circle.THUMBNAIL_SIDE
    assert found is not None and found["from"] == "photos" and found["views"] == 6
    assert np.hypot(found["centre_px"][0] - centre[0], found["centre_px"][1] - centre[1]) < 0.5 * pixel
    assert radius - 1.5 * pixel < found["radius_px"] <= radius + 0.25 * pixel, (found, radius, pixel)


def test_no_circle_where_the_frame_is_lit_edge_to_edge_or_only_shaded():
    size = (640, 480)
    tw, th = image_circle.thumbnail_size(size)
    rng = np.random.default_rng(1)
    lit = [rng.uniform(60, 220, (th, tw)).astype(np.uint8) for _ in range(5)]
    assert image_circle.estimate(lit, size) is None
    # Strong vignetting (corners at a fifth of the centre), but no edge: not an image circle.
    U, V = np.meshgrid(np.linspace(-1, 1, tw), np.linspace(-0.75, 0.75, th))
    shade = 1.0 - 0.8 * np.clip((U ** 2 + V ** 2) / 1.5625, 0, 1)
    vignetted = [np.clip(200 * shade * rng.uniform(0.8, 1.0, (th, tw)), 0, 255).astype(np.uint8) for _ in range(5)]
    assert image_circle.estimate(vignetted, size) is None
    assert image_circle.estimate([], size) is None
    assert image_circle.estimate([np.zeros((3, 3), np.uint8)], size) is None  # another size: not used


def scipy_lit_region(brightest, level):
    """The lit part as scipy.ndimage finds it: holes filled, the largest 4-connected part."""
    from scipy import ndimage

    lit = ndimage.binary_fill_holes(brightest > level)
    labels, count = ndimage.label(lit)
    if count > 1:
        lit = labels == 1 + int(np.argmax(np.bincount(labels.ravel())[1:]))
    return lit


def test_the_lit_region_is_scipys_fill_and_largest_part():
    # core/ fills holes and labels in numpy (scipy.ndimage costs every calibration its import):
    # the same masks on random ones of every density and shape, and on the thumbnails of the tests.
    from scipy import ndimage

    rng = np.random.default_rng(7)
    for k in range(600):
        h, w = (int(v) for v in rng.integers(1, 48, 2))
        mask = rng.random((h, w)) < rng.uniform(0.05, 0.95)
        if k % 2:
            mask = ndimage.binary_closing(mask, iterations=int(rng.integers(1, 3)))
        assert np.array_equal(image_circle._fill_holes(mask), ndimage.binary_fill_holes(mask)), (h, w)
        rows, starts, ends, part, count = image_circle._components(mask)
        labels = np.zeros((h, w), int)
        for row, start, end, p in zip(rows, starts, ends, part):
            labels[row, start:end] = p + 1
        assert count == ndimage.label(mask)[1] and np.array_equal(labels, ndimage.label(mask)[0]), (h, w)
        brightest = rng.random((h, w))
        assert np.array_equal(image_circle._lit_region(brightest, 0.5), scipy_lit_region(brightest, 0.5))
    for size, centre, radius in [((1000, 800), (506.0, 396.0), 390.0), ((848, 800), (420.0, 405.0), 470.0),
                                 ((640, 480), (330.0, 250.0), 300.0)]:
        brightest = np.max(np.asarray(disc_thumbnails(size, centre, radius), float), axis=0)
        for level in (20.0, 40.0, 60.0, 100.0):
            assert np.array_equal(image_circle._lit_region(brightest, level), scipy_lit_region(brightest, level))


@pytest.mark.slow
def test_the_rendered_circular_fisheye_has_its_circle_found_and_stored(tmp_path):
    from zhang_calib.core.patterns import BoardSpec
    from zhang_calib.detect import detect_photos

    spec = BoardSpec("chessboard", 9, 6, "30mm")
    cache = tmp_path / "cache"
    obs = detect_photos([EQUIDISTANT], spec, workers=1, cache_dir=cache).observations
    circle = obs.image_circle
    truth_centre, truth_radius = (585.1, 589.9), 361.868 * math.radians(95)
    pixel = 1200 / image_circle.THUMBNAIL_SIDE
    assert np.hypot(circle["centre_px"][0] - truth_centre[0], circle["centre_px"][1] - truth_centre[1]) < 1.0
    assert truth_radius - pixel < circle["radius_px"] <= truth_radius, circle
    # Read from the cache next time, thumbnails and all: the same circle.
    again = detect_photos([EQUIDISTANT], spec, workers=1, cache_dir=cache)
    assert all(r.cached for r in again.photos) and again.observations.image_circle == circle
    # The observations file keeps it.
    save_observations(obs, tmp_path / "obs.json")
    assert load_observations(tmp_path / "obs.json").image_circle == circle


def test_an_older_cache_entry_gets_its_thumbnail(tmp_path):
    import json

    from zhang_calib.core.patterns import BoardSpec
    from zhang_calib.detect import detect_photos

    spec = BoardSpec("chessboard", 9, 6, "30mm")
    photos = sorted(EQUIDISTANT.glob("*.jpg"))[:2]
    detect_photos(photos, spec, workers=1, cache_dir=tmp_path)
    for entry in tmp_path.glob("*.json"):
        data = json.loads(entry.read_text())
        del data["thumbnail"]
        entry.write_text(json.dumps(data))
    report = detect_photos(photos, spec, workers=1, cache_dir=tmp_path)
    assert all(r.thumbnail is not None and r.thumbnail.shape == (128, 128) for r in report.photos)
    assert all("thumbnail" in json.loads(e.read_text()) for e in tmp_path.glob("*.json"))


def test_a_bad_image_circle_in_an_observations_file_is_refused():
    from zhang_calib.core.synthetic import random_scene

    obs, _, _ = random_scene(3, 9, 6, np.random.default_rng(0))
    data = observations_to_json(obs)
    for bad, words in (({"centre_px": [1, 2]}, "must be"), ({"centre_px": [1, "x"], "radius_px": 3}, "must be"),
                       ({"centre_px": [1, 2], "radius_px": -3}, "must hold a finite centre and a positive radius"), ("round", "must be")):
        data["image_circle"] = bad
        with pytest.raises(InputError, match=f"image_circle {words}"):
            observations_from_json(data)


@pytest.fixture(scope="module")
def circular():
    """A synthetic circular fisheye: 190 degrees across a circle of radius 390 px in a 1000 x 800 frame."""
    obs, K, k = fisheye_scene(16, 9, 6, np.random.default_rng(5), fov_deg=190, image_size=(1000, 800),
                              circle_px=390, edge_share=0.6)
    obs.image_circle = {"centre_px": [float(K[0, 2]), float(K[1, 2])], "radius_px": 390.0}
    return calibrate(obs, CalibrationOptions(model="fisheye")), K, k


def test_nothing_outside_the_circle_is_trusted_covered_or_asked_for(circular):
    cal, _, _ = circular
    quality = cal.quality
    circle = quality["image_circle"]
    w, h = cal.image_size
    u, v = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
    outside = ~image_circle.inside(circle, np.stack([u, v], axis=-1))
    assert outside.mean() > 0.4 and not np.any(trusted_mask(cal) & outside)
    # Coverage counts the cells inside the circle only.
    cells = np.array(quality["coverage"]["inside"], bool)
    assert np.array_equal(cells, image_circle.inside(circle, coverage_cell_centres(cal.image_size)))
    covered = np.array(quality["coverage"]["covered"], bool)
    assert quality["coverage"]["covered_fraction"] == pytest.approx(covered[cells].mean())
    # No advice names a region that lies wholly outside the circle, nor the frame corners (all four are black).
    from zhang_calib.core.trust.advice import REGIONS

    for name, rows, cols in REGIONS:
        if not cells[rows, cols].any():
            assert not any(name in sentence for sentence in quality["advice"]), name
    from zhang_calib.core.trust.quality import untrusted_corners_sentence

    assert untrusted_corners_sentence(cal) is None
    # An ST map holds nothing outside the circle.
    stmap = build_stmap(cal, "redistort", _fov_camera(cal))
    assert not np.any(stmap.valid & outside)


def _fov_camera(cal):
    from zhang_calib.core.tools.overscan import fov_camera

    return fov_camera(cal, 120)


def test_the_trusted_field_of_view_is_the_truths_to_a_degree(circular):
    cal, K, k = circular
    seen = fields_of_view(cal)
    trusted = seen["trusted"]
    truth = Calibration(cal.image_size, "fisheye", K, dict(zip(("k1", "k2", "k3", "k4"), k)), cal.board, 0.0, {},
                        [], {}, quality=cal.quality)
    assert fields_of_view(truth)["trusted"] is not None
    for name in ("horizontal", "vertical", "max_from_axis"):
        assert trusted[name] == pytest.approx(fields_of_view(truth)["trusted"][name], abs=1.0), name
    # The boards reach the rim: the circle's own figure is the truth's 190 degrees, and not extrapolated.
    assert seen["image_circle"]["across"] == pytest.approx(190.0, abs=1.0)
    assert not seen["image_circle"]["extrapolated"]
    rim = np.array([[K[0, 2] + 390.0, K[1, 2]]])
    assert angles_deg(cal, rim)[0] == pytest.approx(math.degrees(
        np.interp(390.0 / K[0, 0], theta_d(np.linspace(0, 2, 2001), k), np.linspace(0, 2, 2001))), abs=0.5)


def test_a_grid_point_outside_the_circle_is_never_supported(circular):
    cal, _, _ = circular
    layout = cal.quality["projection_std_aligned_px"]
    points = trusted_region.grid_points(layout)
    supported = np.array(cal.quality["trusted"]["supported"]["values"], bool)
    assert not np.any(supported & ~image_circle.inside(cal.quality["image_circle"], points))
    assert not np.any(trusted_region.grid_mask(cal, 1e9) & ~image_circle.inside(cal.quality["image_circle"], points))
