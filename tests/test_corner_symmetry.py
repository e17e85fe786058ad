"""Chessboard corners by point symmetry (detect/corner_symmetry.py) against Cycles renders with known
corners (tests/data/corner-renders, SOURCE.md there), and its precision estimate against the true noise.

The peers are measured in the same test on the same found boards: cornerSubPix as detection placed
corners before (the window scaled to the square, detect/refine.py) and findChessboardCornersSB's own
corners with CALIB_CB_ACCURACY.
"""
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from zhang_calib.core.patterns import BoardSpec
from zhang_calib.detect.chessboard import find_chessboard_corners, chessboard_half_window, SB_FLAGS
from zhang_calib.detect.corner_symmetry import refine_grid
from zhang_calib.detect.ordering import canonical_order
from zhang_calib.detect.refine import refine_corners, square_size_px

RENDERS = Path(__file__).parent / "data" / "corner-renders"
TRUTH = json.loads((RENDERS / "truth.json").read_text())
SPEC = BoardSpec.from_json(TRUTH["spec"])


def group(name):
    return [(RENDERS / photo, np.array(entry["corners"])) for photo, entry in TRUTH["photos"].items()
            if entry["group"] == name]


@pytest.mark.parametrize("name", ["blur0", "blur1", "blur2", "bloom", "defocus"])
def test_symmetry_beats_cornersubpix_and_sb_on_every_render_group(name):
    errors = {"ours": [], "cornerSubPix": [], "SB": []}
    for path, truth in group(name):
        gray = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        ours, std = find_chessboard_corners(gray, SPEC)
        assert np.all(np.isfinite(std[np.isfinite(std)])) and np.isfinite(std).mean() > 0.9
        half = chessboard_half_window(square_size_px(SPEC.object_points(), ours, SPEC.square))
        errors["ours"].append(np.hypot(*(ours - truth).T))
        errors["cornerSubPix"].append(np.hypot(*(refine_corners(gray, ours, half) - truth).T))
        found, sb = cv2.findChessboardCornersSB(gray, SPEC.pattern_size, flags=SB_FLAGS | cv2.CALIB_CB_ACCURACY)
        if found:
            sb = canonical_order(sb.reshape(-1, 2).astype(float), "chessboard", SPEC.cols, SPEC.rows, gray)
            errors["SB"].append(np.hypot(*(sb - truth).T))
    median = {k: np.median(np.concatenate(v)) for k, v in errors.items() if v}
    assert median["ours"] <= min(median.values()), median
    if name == "blur1":
        assert median["ours"] <= 0.03, median
    # measured (bench/corners.py): ours 0.012-0.019 px on blur and bloom, 0.044 on defocus
    assert median["ours"] < (0.06 if name == "defocus" else 0.025), median


def test_precision_estimate_matches_the_true_noise():
    """The clean render, blurred by 1 px, with 12 draws of 2 grey levels of noise: each corner's
    estimated std against the spread of its position over the draws (per coordinate), within 30 %."""
    clean = cv2.imread(str(RENDERS / "clean-01.png"), cv2.IMREAD_UNCHANGED).astype(np.float64) / 257.0
    truth = np.array(TRUTH["clean"]["clean-01.png"]["corners"])
    blurred = cv2.GaussianBlur(clean, (0, 0), 1.0)
    rng = np.random.default_rng(5)
    points, stds = [], []
    for _ in range(12):
        noisy = np.clip(np.round(blurred + rng.normal(0.0, 2.0, blurred.shape)), 0, 255).astype(np.uint8)
        fit = refine_grid(noisy, truth, SPEC.rows, SPEC.cols)
        assert fit.fitted.all()
        points.append(fit.points)
        stds.append(fit.std_px)
    points, stds = np.array(points), np.array(stds)
    true_std = np.sqrt(points.var(axis=0, ddof=1).mean(axis=1))
    ratio = np.median(stds) / np.median(true_std)
    assert 0.7 < ratio < 1.3, ratio


def test_a_corner_found_pixels_off_is_fitted_from_its_neighbours():
    """A detector corner 4 px off (SB on a blurred photo does this) is refitted from where its
    neighbours put it, not kept where it was."""
    path, truth = group("blur1")[0]
    gray = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    start = truth.copy()
    start[20] += (4.0, -3.0)
    fit = refine_grid(gray, start, SPEC.rows, SPEC.cols)
    assert np.hypot(*(fit.points[20] - truth[20])) < 0.05


def _checker(width, height, x0, y0, sx, sy):
    """A chessboard picture with corners at (x0 + i sx, y0 + j sy) (pixel centres at integers): each
    pixel the exact mean of the board over its area, blurred by half a pixel; and its corners,
    (rows * cols, 2) row-major, rows and cols."""
    def mean_over_pixels(size, origin, side):
        # the integral of sign(sin(pi (x - origin) / side)) is side times a triangle wave of period 2
        u = (np.arange(size + 1) - 0.5 - origin) / side
        integral = side * (1 - np.abs(np.mod(u, 2) - 1))
        return np.diff(integral)

    board = mean_over_pixels(height, y0, sy)[:, None] * mean_over_pixels(width, x0, sx)[None, :]
    picture = cv2.GaussianBlur(120 + 80 * board, (0, 0), 0.5)
    cols = int((width - 1 - x0) // sx) + 1
    rows = int((height - 1 - y0) // sy) + 1
    gx, gy = np.meshgrid(x0 + sx * np.arange(cols), y0 + sy * np.arange(rows))
    return np.round(picture).astype(np.uint8), np.column_stack([gx.ravel(), gy.ravel()]), rows, cols


@pytest.mark.parametrize("x0, y0, sx, sy", [(2.6, 2.3, 19.3, 20.6), (11.2, 10.7, 17.7, 18.5)])
def test_corners_at_the_picture_s_edges(x0, y0, sx, sy):
    """Corners 2-3.5 px from each edge (their window cannot fit: kept where they started, no std), and
    9-11 px from each edge (a window of the usual radius would not fit: fitted in a smaller one, as
    exactly as the corners inside)."""
    from zhang_calib.detect.corner_symmetry import MIN_RADIUS, WINDOW_SHARE

    gray, truth, rows, cols = _checker(200, 150, x0, y0, sx, sy)
    height, width = gray.shape
    edge = np.minimum(truth.min(axis=1), np.min([width - 1 - truth[:, 0], height - 1 - truth[:, 1]], axis=0))
    refused = edge < MIN_RADIUS + 4
    # the picture has the case meant: corners too close for any window, or for the usual one
    assert refused.any() if x0 < 5 else (not refused.any() and edge.min() < WINDOW_SHARE * sx + 4)
    start = truth + np.random.default_rng(3).uniform(-0.3, 0.3, truth.shape)
    fit = refine_grid(gray, start, rows, cols)
    assert not fit.fitted[refused].any()
    assert np.array_equal(fit.points[refused], start[refused]) and np.isnan(fit.std_px[refused]).all()
    placed = ~refused
    assert fit.fitted[placed].all()
    error = np.hypot(*(fit.points - truth).T)
    # measured: at most 0.034 px inside, 0.039 px in the smaller windows (this sharp render locks a
    # little to the pixels); the smaller window's std says it is less sure (0.021 against 0.010 px)
    assert error[placed].max() < 0.05, error[placed].max()
    assert np.all(np.isfinite(fit.std_px[placed]))
    near = placed & (edge < 12)
    if near.any():
        assert np.median(fit.std_px[near]) > np.median(fit.std_px[edge >= 12])
