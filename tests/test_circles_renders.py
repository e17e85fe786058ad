"""Circle-grid detection on Cycles renders with known truth, ours against OpenCV's default pipeline.

The photos in tests/data/circle-renders/ (scripts/render-circle-grids; SOURCE.md there) are 4 x 11
asymmetric and 7 x 5 symmetric grids seen at 1-53 degrees, with depth-of-field blur, side light,
sensor noise and JPEG compression. Their truth is each circle's centre projected through the render
camera by Blender itself: the point the calibration model projects the board point to, and so what
the detector must report. OpenCV's default ``findCirclesGrid`` (default blob detector, default flags,
run here in the same test) reports the centre of the circle's image, an ellipse, which perspective
moves off the projected centre by up to 0.25 px on these photos.

Tolerances come from `scripts/measure-circle-grids` on these files (OpenCV 4.11):

| 640 x 512 renders | OpenCV default, projected truth | ours, projected truth |
| --- | --- | --- |
| acircles, 12 | 11 found; mean 0.073, max 0.239 px | 12 found; mean 0.014, max 0.059 px |
| circles, 4 | 4 found; mean 0.048, max 0.185 px | 4 found; mean 0.011, max 0.036 px |
"""
from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from zhang_calib.core.patterns import BoardSpec
from zhang_calib.detect.circle_centres import refine_circle_centres
from zhang_calib.detect.circles import find_circles, find_grid
from zhang_calib.detect.ordering import canonical_order

pytestmark = pytest.mark.slow  # renders detected one by one

DATA = Path(__file__).parent / "data" / "circle-renders"
TRUTH = json.loads((DATA / "truth.json").read_text(encoding="utf-8"))["photos"]
SMALL = sorted(name for name, entry in TRUTH.items() if entry["image_size"] == [640, 512])
LARGE = sorted(name for name, entry in TRUTH.items() if entry["image_size"] == [1600, 1280])


def opencv_default(gray, spec):
    """OpenCV's default pipeline, as an OpenCV user runs it, in our canonical point order."""
    grid = cv2.CALIB_CB_ASYMMETRIC_GRID if spec.type == "acircles" else cv2.CALIB_CB_SYMMETRIC_GRID
    found, centres = cv2.findCirclesGrid(gray, spec.pattern_size, flags=grid)
    if not found:
        return None
    return canonical_order(centres.reshape(-1, 2).astype(np.float64), spec.type, spec.cols, spec.rows)


def errors(points, truth, spec):
    """Per-point distance (px); a symmetric grid may come out turned by half a turn (detect/ordering.py)."""
    d = np.linalg.norm(points - truth, axis=1)
    if spec.type == "circles":
        d = min(d, np.linalg.norm(points[::-1] - truth, axis=1), key=np.mean)
    return d


@pytest.fixture(scope="module")
def results():
    """Per photo: spec, both truths, OpenCV's centres (or None), ours, ours in ellipse mode."""
    out = {}
    for name, entry in TRUTH.items():
        spec = BoardSpec.from_json(entry["spec"])
        gray = cv2.imread(str(DATA / name), cv2.IMREAD_GRAYSCALE)
        assert gray is not None and list(gray.shape[::-1]) == entry["image_size"], name
        grid = find_grid(gray, spec)
        out[name] = {
            "spec": spec, "gray": gray, "grid": grid,
            "projected": np.asarray(entry["projected"]), "ellipse": np.asarray(entry["ellipse"]),
            "opencv": opencv_default(gray, spec), "ours": find_circles(gray, spec),
            "ours_ellipse": refine_circle_centres(gray, grid, spec.object_points(), projected=False)[0],
        }
    return out


def test_the_renders_are_what_the_tests_assume():
    assert len(SMALL) == 16 and len(LARGE) == 2
    bias = [np.linalg.norm(np.subtract(e["ellipse"], e["projected"]), axis=1).max() for e in TRUTH.values()]
    # The point of projected truth: ellipse centres are measurably off (0.25 px at 640 x 512).
    assert max(bias) > 0.2


def test_ours_finds_every_view_opencv_finds(results):
    opencv = {name for name, r in results.items() if r["opencv"] is not None}
    # OpenCV's default finds 15 of the 16 small renders (not acircles-12, seen at 52 degrees: our
    # clustering attempt finds it) and neither large one (circles over its 5000 px^2 area limit).
    assert len(opencv) >= 15 and opencv <= set(SMALL)
    assert all(r["ours"] is not None for r in results.values())  # find_circles raised otherwise


def test_default_detector_is_tried_first(results):
    """Where OpenCV's default finds the grid, ours starts from exactly its centres."""
    for name, r in results.items():
        if r["opencv"] is not None:
            np.testing.assert_array_equal(r["grid"], r["opencv"], err_msg=name)


@pytest.mark.parametrize("kind", ["acircles", "circles"])
def test_projected_centres_beat_opencv_default(results, kind):
    names = [n for n in SMALL if results[n]["spec"].type == kind and results[n]["opencv"] is not None]
    ours, theirs = [], []
    for name in names:
        r = results[name]
        mine, cv = errors(r["ours"], r["projected"], r["spec"]), errors(r["opencv"], r["projected"], r["spec"])
        # Every view: ours is closer on average. The narrowest margin measured is 0.010 against 0.008 px,
        # on a near-frontal view (acircles-07, where the two truths are 0.002 px apart).
        assert mine.mean() <= cv.mean(), (name, mine.mean(), cv.mean())
        ours.append(mine)
        theirs.append(cv)
    ours, theirs = np.concatenate(ours), np.concatenate(theirs)
    assert ours.max() <= theirs.max() and ours.mean() <= 0.5 * theirs.mean()
    # Measured over all views: ours mean 0.014 (0.011) and max 0.059 (0.036) px for acircles
    # (circles); the bound leaves a third for other platforms' rounding.
    assert ours.mean() < 0.02 and ours.max() < 0.08


def test_ellipse_centres_as_good_as_opencv_on_its_own_terms(results):
    """Asked for the ellipses' centres, the edge fit is at least as close to them as OpenCV's blobs.

    Measured: ours mean 0.0136 / max 0.0495 px (acircles), 0.0110 / 0.0364 (circles); OpenCV
    0.0158 / 0.0565 and 0.0143 / 0.0400.
    """
    names = [n for n in SMALL if results[n]["opencv"] is not None]
    for kind in ("acircles", "circles"):
        group = [results[n] for n in names if results[n]["spec"].type == kind]
        ours = np.concatenate([errors(r["ours_ellipse"], r["ellipse"], r["spec"]) for r in group])
        theirs = np.concatenate([errors(r["opencv"], r["ellipse"], r["spec"]) for r in group])
        assert ours.mean() <= theirs.mean() and ours.max() <= theirs.max(), kind


def test_large_circles_found_and_refined(results):
    """Circles of 47-105 px across: OpenCV's default finds neither view; ours does, and its centres are far
    better than the large-circle blob detector's own (what this detector reported before).

    Measured (px, mean / max against the projected truth): acircles-large-01 ours 0.014 / 0.042,
    blobs 0.41 / 2.16; acircles-large-02, at f/3 from 25 cm so that the blur differs across each
    circle, ours 0.138 / 0.195, blobs 0.53 / 0.65. Depth of field that changes across one circle moves
    its edge further on the blurrier side; no edge or threshold method undoes that.
    """
    bounds = {"acircles-large-01.jpg": (0.02, 0.06), "acircles-large-02.jpg": (0.17, 0.25)}
    for name in LARGE:
        r = results[name]
        assert r["opencv"] is None, name
        mine, blobs = errors(r["ours"], r["projected"], r["spec"]), errors(r["grid"], r["projected"], r["spec"])
        mean_bound, max_bound = bounds[name]
        assert mine.mean() < mean_bound and mine.max() < max_bound, (name, mine.mean(), mine.max())
        assert mine.mean() < 0.5 * blobs.mean() and mine.max() < blobs.max(), name
