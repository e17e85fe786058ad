"""The lens-conversion engine: exact copies reproduce our lens to 1e-6 px, and the fidelity it reports
for a fitted lens is what an independent evaluation of the target's formula measures on every pixel.

The independent side uses OpenCV for our lens (cv2.projectPoints distorts, cv2.undistortPointsIter
undistorts) and each target's formula written again here from its source (libmv, COLMAP, LDPK), in
pixels, inverted by plain fixed-point iteration.
"""
from pathlib import Path

import cv2
import numpy as np
import pytest

from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.solve.calibrate import calibrate
from zhang_calib.core.errors import InputError
from zhang_calib.core.lens.observed_hull import observed_hull_mask
from zhang_calib.core.patterns import BoardSpec
from zhang_calib.exchange.fidelity import (EXACT, LOSSY, best_clip_model, convert, fidelity_table, format_table,
                                           plate_samples)
from zhang_calib.exchange.opencv_files import calibration_from_intrinsics

LEFT = Path(__file__).parent / "data" / "opencv-left"
# A lens like OpenCV's sample camera, on a smaller frame so that every pixel can be evaluated quickly.
SIZE = (320, 240)
K = np.array([[266.4, 0.0, 171.1], [0.0, 266.5, 117.2], [0.0, 0.0, 1.0]])
BROWN = {"k1": -0.2824, "k2": 0.0366, "p1": 0.00126, "p2": -0.000165, "k3": 0.143}


def lens(model="brown", distortion=BROWN, K=K, size=SIZE):
    return calibration_from_intrinsics(K, size, model, distortion)


@pytest.fixture(scope="module")
def sample():
    """The sample calibration: tests/data/opencv-left, 9 x 6 chessboard, 25 mm, model brown."""
    from zhang_calib.detect import detect_photos

    report = detect_photos([LEFT], BoardSpec("chessboard", 9, 6, "25mm"), workers=1)
    return calibrate(report.observations, CalibrationOptions("brown"))


def every_pixel(size):
    u, v = np.meshgrid(np.arange(size[0], dtype=float), np.arange(size[1], dtype=float))
    return np.stack([u.ravel(), v.ravel()], axis=-1)


def opencv_ideal(cal, pixels):
    """Our lens's ideal pixels (same K) of plate pixels, by OpenCV."""
    dist = np.array([cal.distortion.get(n, 0.0) for n in ("k1", "k2", "p1", "p2", "k3")])
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-14)
    xy = cv2.undistortPointsIter(pixels.reshape(-1, 1, 2), cal.K, dist, None, None, criteria).reshape(-1, 2)
    return xy * [cal.fx, cal.fy] + [cal.cx, cal.cy]


def fixed_point(g, target, start, iterations=200):
    """Solve g(q) = target by q <- q + (target - g(q)): enough for these mild lenses."""
    q = start.copy()
    for _ in range(iterations):
        q = q + (target - g(q))
    return q


def independent_errors(g_forward, g_backward, cal, pixels):
    """(distort errors, undistort errors), pixels, of a target given as pixel maps (one of them None)."""
    ideal = opencv_ideal(cal, pixels)
    if g_forward is None:
        g_forward = lambda q: fixed_point(g_backward, q, q)  # noqa: E731
    if g_backward is None:
        g_backward = lambda q: fixed_point(g_forward, q, q)  # noqa: E731
    return np.hypot(*(g_forward(ideal) - pixels).T), np.hypot(*(g_backward(pixels) - ideal).T)


def assert_within_one_percent(reported, distort_err, undistort_err):
    assert reported.distort_max == pytest.approx(distort_err.max(), rel=0.01)
    assert reported.undistort_max == pytest.approx(undistort_err.max(), rel=0.01)
    assert reported.distort_rms == pytest.approx(np.sqrt(np.mean(distort_err**2)), rel=0.01)
    assert reported.undistort_rms == pytest.approx(np.sqrt(np.mean(undistort_err**2)), rel=0.01)


@pytest.mark.parametrize("name,model,distortion,K_used", [
    ("blender-brown", "brown", BROWN, K),
    ("opencv", "brown", BROWN, K),
    ("colmap", "brown", BROWN, K),
    ("blender-polynomial", "radial3", {"k1": -0.28, "k2": 0.04, "k3": 0.1}, K),
    ("colmap", "radial2", {"k1": -0.28, "k2": 0.04}, np.diag([266.4, 266.4, 1.0]) + [[0, 0, 171.1], [0, 0, 117.2], [0, 0, 0]]),
    ("colmap", "radial2", {"k1": -0.28, "k2": 0.0}, np.diag([266.4, 266.4, 1.0]) + [[0, 0, 171.1], [0, 0, 117.2], [0, 0, 0]]),
    ("3de-radial4", "none", {}, K),
])
def test_exact_mappings_reproduce_the_lens_to_a_micro_pixel(name, model, distortion, K_used):
    conversion = convert(lens(model, distortion, K_used), name)
    assert conversion.exact and conversion.badge == EXACT
    assert conversion.frame.worst <= 1e-6


def test_colmap_picks_the_simplest_exact_model():
    square = np.array([[266.4, 0, 171.1], [0, 266.4, 117.2], [0, 0, 1]])
    assert convert(lens("radial2", {"k1": -0.28, "k2": 0.0}, square), "colmap").model.name == "colmap-simple-radial"
    assert convert(lens("radial2", {"k1": -0.28, "k2": 0.04}, square), "colmap").model.name == "colmap-radial"
    # fx != fy: RADIAL's single focal length cannot hold it.
    assert convert(lens("radial2", {"k1": -0.28, "k2": 0.04}), "colmap").model.name == "colmap-opencv"
    assert convert(lens(), "colmap").model.name == "colmap-full-opencv"
    brown4 = convert(lens("brown4", dict(BROWN, k4=0.05)), "colmap")
    assert brown4.model.name == "colmap-full-opencv" and not brown4.exact


def libmv_division(cal, p):
    """libmv ApplyDivisionDistortionModel, ideal pixels -> distorted pixels."""
    def forward(q):
        x, y = (q[:, 0] - cal.cx) / cal.fx, (q[:, 1] - cal.cy) / cal.fy
        d = 1 + p[0] * (x * x + y * y) + p[1] * (x * x + y * y) ** 2
        return np.stack([cal.fx * x / d + cal.cx, cal.fy * y / d + cal.cy], axis=-1)
    return forward


def libmv_nuke(cal, p):
    """libmv InvertNukeDistortionModel in y-up clip pixels, distorted pixels -> ideal pixels."""
    w, h = cal.image_size
    aspy = 1.0 / (cal.fy / cal.fx)
    half = max(w, int(h * aspy)) * 0.5
    ppx, ppy = cal.cx + 0.5, (h - cal.cy - 0.5) * aspy  # Blender: principal point from the bottom-left, y * aspy

    def backward(q):
        ix, iy = q[:, 0] + 0.5, (h - q[:, 1] - 0.5) * aspy  # our pixel -> libmv's image coordinates
        xd, yd = (ix - ppx) / half, (iy - ppy) / half
        rd2 = xd * xd + yd * yd
        c = 1 / (1 + p[0] * rd2 + p[1] * rd2 * rd2)
        nx, ny = xd * c * half / cal.fx, yd * c * half / cal.fx
        out_x, out_y = nx * cal.fx + ppx, ny * cal.fx + ppy  # back to image coordinates, then ours
        return np.stack([out_x - 0.5, h - out_y / aspy - 0.5], axis=-1)
    return backward


def colmap_full_opencv(cal, p):
    def forward(q):
        x, y = (q[:, 0] - cal.cx) / cal.fx, (q[:, 1] - cal.cy) / cal.fy
        r2 = x * x + y * y
        radial = (1 + p[0] * r2 + p[1] * r2**2 + p[4] * r2**3) / (1 + p[5] * r2 + p[6] * r2**2 + p[7] * r2**3)
        xd = x * radial + 2 * p[2] * x * y + p[3] * (r2 + 2 * x * x)
        yd = y * radial + p[2] * (r2 + 2 * y * y) + 2 * p[3] * x * y
        return np.stack([cal.fx * xd + cal.cx, cal.fy * yd + cal.cy], axis=-1)
    return forward


@pytest.mark.parametrize("name", ["blender-division", "blender-nuke", "blender-polynomial"])
def test_fitted_fidelity_equals_an_independent_evaluation_on_every_pixel(name):
    cal = lens()
    conversion = convert(cal, name)
    assert not conversion.exact and conversion.badge == LOSSY
    p = conversion.values
    pixels = every_pixel(cal.image_size)
    if name == "blender-division":
        errors = independent_errors(libmv_division(cal, p), None, cal, pixels)
    elif name == "blender-nuke":
        errors = independent_errors(None, libmv_nuke(cal, p), cal, pixels)
    else:
        def forward(q):
            x, y = (q[:, 0] - cal.cx) / cal.fx, (q[:, 1] - cal.cy) / cal.fy
            r2 = x * x + y * y
            radial = 1 + p[0] * r2 + p[1] * r2**2 + p[2] * r2**3
            return np.stack([cal.fx * x * radial + cal.cx, cal.fy * y * radial + cal.cy], axis=-1)
        errors = independent_errors(forward, None, cal, pixels)
    assert conversion.trusted is None  # no views, no trusted region
    assert_within_one_percent(conversion.frame, *errors)


def test_fitted_colmap_fidelity_for_an_r8_term():
    """brown4's r^8 term has no COLMAP slot: FULL_OPENCV is fitted, and its reported distort error is what
    COLMAP's formula (written again above) gives against our brown4 lens on every pixel."""
    from zhang_calib.core.lens.distortion import full_vector
    from zhang_calib.core.lens.undistort import undistort_pixels

    cal = lens("brown4", dict(BROWN, k4=0.08))
    conversion = convert(cal, "colmap")
    pixels = every_pixel(SIZE)
    ideal, ok = undistort_pixels(cal.K, full_vector("brown4", cal.distortion), pixels)
    distort_err = np.hypot(*(colmap_full_opencv(cal, conversion.values)(ideal[ok]) - pixels[ok]).T)
    assert conversion.frame.distort_max == pytest.approx(distort_err.max(), rel=0.01)
    assert conversion.frame.distort_rms == pytest.approx(np.sqrt(np.mean(distort_err**2)), rel=0.01)


def test_a_given_region_is_what_the_trusted_figures_cover():
    cal = lens()
    w, h = SIZE
    mask = np.zeros((h, w), bool)
    mask[60:180, 80:240] = True
    conversion = convert(cal, "blender-division", region=mask)
    pixels = every_pixel(SIZE)
    inside = mask.ravel()
    errors = independent_errors(libmv_division(cal, conversion.values), None, cal, pixels[inside])
    assert_within_one_percent(conversion.trusted, *errors)
    # Fitted over the region, it does better there than over the frame.
    assert conversion.trusted.worst < conversion.frame.worst
    with pytest.raises(InputError, match=r"must be an \(H, W\) = \(240, 320\) mask"):
        convert(cal, "blender-division", region=np.ones((10, 10), bool))


def test_unknown_targets_and_fit_regions_are_refused():
    with pytest.raises(InputError, match="unknown lens target 'maya'"):
        convert(lens(), "maya")
    with pytest.raises(InputError, match="fit over 'trusted' or 'frame'"):
        convert(lens(), "blender-nuke", fit_over="everywhere")


def test_sample_calibration_3de_radial4_over_the_trusted_region_and_the_hull(sample):
    """Recorded figures (docs/stmaps.md): 3DE4 Radial - Standard, Degree 4 on the sample's brown lens.

    Over the calibration's trusted region (72% of the frame: core/trust/trusted_region.py) the fit is 0.12 px RMS,
    1.5 px at worst: the degree-4 inverse cannot follow brown's k3 = 0.14 towards the frame's edge.
    Over the corners' hull (45%), where the board was, it is within 0.05 px.
    """
    s = plate_samples(sample)
    assert s.trusted is not None and 0.65 < s.trusted.mean() < 0.8  # the calibration's trusted region
    radial4 = convert(sample, "3de-radial4", samples=s)
    hull = convert(sample, "3de-radial4", region=observed_hull_mask(sample))
    print(f"3de-radial4 trusted rms {radial4.trusted.rms:.4f} max {radial4.trusted.worst:.4f} px; "
          f"hull rms {hull.trusted.rms:.4f} max {hull.trusted.worst:.4f} px; "
          f"frame rms {radial4.frame.rms:.4f} max {radial4.frame.worst:.4f} px")
    assert 0.1 < radial4.trusted.rms < 0.2 and radial4.trusted.worst < 2.0
    assert hull.trusted.rms < 0.05 and hull.trusted.worst < 0.3
    table = fidelity_table(sample)
    text = format_table(table)
    for row in table:
        assert row.label in text
    assert [r.badge for r in table if r.target in ("blender-brown", "opencv", "colmap")] == [EXACT] * 3


def test_best_clip_model(sample):
    choice = best_clip_model(sample)
    assert choice.model == "BROWN" and choice.conversion.badge == EXACT
    assert choice.settings.coefficients["brown_p1"] == sample.distortion["p2"]
    assert "exactly" in choice.summary
    without_brown = best_clip_model(sample, ("DIVISION", "NUKE", "POLYNOMIAL"))
    assert without_brown.model == "POLYNOMIAL"
    assert without_brown.settings.distortion_model == "POLYNOMIAL" and len(without_brown.others) == 3
    assert "off by up to" in without_brown.summary and "ST map" in without_brown.summary
    with pytest.raises(InputError, match="allow at least one"):
        best_clip_model(sample, ())
    with pytest.raises(InputError, match="has no 'FISHEYE' model"):
        best_clip_model(sample, ("FISHEYE",))


def test_clip_settings_round_trip():
    from zhang_calib.core.tools.blender_clip import clip_settings, lens_from_clip

    for model, p in (("POLYNOMIAL", (-0.2, 0.03, 0.1)), ("DIVISION", (0.3, -0.1)), ("NUKE", (-0.1, 0.02)),
                     ("BROWN", (-0.28, 0.03, 0.001, -0.0002, 0.14, 0.01))):
        clip = clip_settings(K, SIZE, model, p)
        K_back, name, p_back = lens_from_clip(clip, SIZE)
        assert np.allclose(K_back, K, atol=1e-12) and np.allclose(p_back, p, atol=1e-15)
    with pytest.raises(InputError, match="takes 2 coefficients, not 3"):
        clip_settings(K, SIZE, "NUKE", (1, 2, 3))
