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
