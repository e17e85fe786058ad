"""Model doubt (core/trust/model_doubt.py): the aligned projection difference between two lenses.

Checked against differences computed by hand: a lens against itself differs by nothing; a pinhole
against the same pinhole with a small k1 differs, over a region centred on the principal point (where
the best rotation is none, by symmetry), by f k1 r^3 at normalised radius r; a principal point moved
by d pixels is mostly a small rotation, which the alignment takes out.
"""
from __future__ import annotations

import numpy as np
import pytest

from zhang_calib.core.trust.model_doubt import aligned_difference, measure
from zhang_calib.core.trust.quality import rays
from zhang_calib.core.types import Board, Calibration, ViewResult

SIZE = (800, 600)
F = 600.0


def lens(model="none", distortion=None, cx=399.5, cy=299.5, views=()):
    K = np.array([[F, 0.0, cx], [0.0, F, cy], [0.0, 0.0, 1.0]])
    return Calibration(SIZE, model, K, dict(distortion or {}), Board(np.zeros((0, 2))), 0.0, {}, list(views), {})


def centred_grid(half: float = 300.0, step: float = 20.0) -> np.ndarray:
    """Pixels on a grid symmetric about the principal point, `half` px to either side (three quarters up)."""
    nu, nv = int(half // step), int(0.75 * half // step)
    U, V = np.meshgrid(399.5 + step * np.arange(-nu, nu + 1), 299.5 + step * np.arange(-nv, nv + 1))
    return np.column_stack([U.ravel(), V.ravel()])


def test_a_lens_against_itself_differs_by_nothing():
    chosen = lens("radial2", {"k1": -0.2, "k2": 0.05})
    pixels = centred_grid()
    camera_rays, ok = rays(chosen, pixels)
    assert ok.all()
    difference = aligned_difference(chosen, camera_rays, pixels, np.ones(len(pixels), bool))
    assert np.abs(difference).max() < 1e-8


def test_a_small_k1_differs_by_f_k1_r_cubed():
    chosen = lens()
    k1 = 1e-3
    rival = lens("radial2", {"k1": k1, "k2": 0.0})
    pixels = centred_grid()
    camera_rays, _ = rays(chosen, pixels)
    difference = aligned_difference(rival, camera_rays, pixels, np.ones(len(pixels), bool))
    r = np.hypot(pixels[:, 0] - 399.5, pixels[:, 1] - 299.5) / F
    expected = F * k1 * r ** 3
    assert np.allclose(difference, expected, atol=1e-3 * expected.max() + 1e-9)


def test_a_moved_principal_point_is_mostly_a_rotation():
    chosen = lens()
    rival = lens(cx=404.5)  # 5 px to the right
    pixels = centred_grid(half=120.0)
    camera_rays, _ = rays(chosen, pixels)
    raw = np.full(len(pixels), 5.0)  # before the alignment: 5 px everywhere
    difference = aligned_difference(rival, camera_rays, pixels, np.ones(len(pixels), bool))
    # Left after the best rotation: about d x^2 at normalised x (the pinhole's tan), under 0.25 px here.
    assert difference.max() < 0.25 < raw.min()


def test_the_doubt_map_is_the_worst_rival_and_unknown_is_no_doubt():
    board = np.array([(i * 0.03, j * 0.03) for j in range(6) for i in range(9)])
    views = [ViewResult("v", np.zeros(3), np.array([-0.12, -0.075, 0.5]), 0.0, np.arange(54), np.zeros((54, 2)),
                        np.ones(54, bool))]
    chosen = lens(views=views)
    chosen.board = Board(board)
    small = lens("radial2", {"k1": 1e-3, "k2": 0.0})
    large = lens("radial2", {"k1": 3e-3, "k2": 0.0})
    folding = lens("radial2", {"k1": -0.9, "k2": 0.0})  # folds well inside the frame
    doubt = measure(chosen, {"small": small, "large": large, "folding": folding})
    values = np.array([[np.nan if v is None else v for v in row] for row in doubt["model_doubt_px"]["values"]])
    assert np.isfinite(values).all()  # past the folding rival's fold it says nothing: no NaN, no doubt from it
    alone = measure(chosen, {"large": large})
    solo = np.array(alone["model_doubt_px"]["values"], float)
    inside_fold = solo < 1e9
    assert np.all(values[inside_fold] >= solo[inside_fold] - 1e-9)
    assert set(doubt["model_doubt"]["models"]) == {"small", "large", "folding"}
    assert doubt["model_doubt"]["worst_px"]["large"] == pytest.approx(3 * doubt["model_doubt"]["worst_px"]["small"],
                                                                      rel=0.05)
    nobody = measure(chosen, {})
    assert nobody["model_doubt"]["models"] == [] and np.all(np.array(nobody["model_doubt_px"]["values"]) == 0)
