"""The trusted region (core/trust/trusted_region.py): one stored grid every consumer reads, no trust far
from the data, and the model's own doubt in it.

The synthetic lens of the first two tests is brown with small tangential terms (3e-3, -2e-3: a few
pixels at the frame's edge), 0.3 px noise. Boards in the middle 60 % of the frame leave the corners to
extrapolation: whatever model auto picks, a corner where it is more than --trust-px from the truth
(after the small rotation a solve would absorb) must not be trusted. Boards all over the frame must
leave at least 90 % of it trusted.
"""
from __future__ import annotations

import numpy as np
import pytest

from zhang_calib.core.io import calibration_from_json, calibration_to_json
from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.solve.calibrate import calibrate
from zhang_calib.core.synthetic import random_scene
from zhang_calib.core.trust import trusted_region
from zhang_calib.core.trust.model_doubt import aligned_difference
from zhang_calib.core.trust.quality import frame_corners, rays, trusted_mask
from zhang_calib.core.types import Board, Calibration, Observations, View, ViewResult

TRUTH = np.array([-0.15, 0.06, 3e-3, -2e-3, -0.02, 0.0])


def centre_only_scene(seed: int):
    """15 views whose every corner lies in the middle 60 % of the frame, each way."""
    rng = np.random.default_rng(seed)
    views = []
    while len(views) < 15:
        obs, K, full = random_scene(1, 9, 6, rng, noise_px=0.3, full=TRUTH, board_fraction=0.3, spread=0.12)
        uv = obs.views[0].image_points
        w, h = obs.image_size
        if uv[:, 0].min() >= 0.2 * w and uv[:, 0].max() <= 0.8 * w and uv[:, 1].min() >= 0.2 * h and uv[:, 1].max() <= 0.8 * h:
            views.append(View(f"view{len(views):02d}", uv, obs.views[0].point_ids))
    return Observations(obs.image_size, obs.board, views), K, full


def truth_calibration(cal: Calibration, K: np.ndarray, full: np.ndarray) -> Calibration:
    names = ("k1", "k2", "p1", "p2", "k3")
    return Calibration(cal.image_size, "brown", K, dict(zip(names, full[[0, 1, 2, 3, 4]])), cal.board, 0.0, {}, [], {})


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_frame_corners_of_boards_in_the_middle_are_not_trusted_where_the_lens_is_wrong(seed):
    obs, K, full = centre_only_scene(500 + seed)
    cal = calibrate(obs)  # auto
    mask = trusted_mask(cal)
    corners = frame_corners(cal.image_size)
    camera_rays, ok = rays(cal, corners)
    # How far the chosen lens is from the truth at each frame corner, once a rotation aligns them over
    # the covered region (the region's points: the grid inside the hull of the corners seen).
    hull = trusted_region.grid_points(cal.quality["projection_std_aligned_px"]).reshape(-1, 2)
    from zhang_calib.core.lens.observed_hull import inside_hull, observed_pixels

    region_rays, region_ok = rays(cal, hull)
    covered = inside_hull(observed_pixels(cal), hull) & region_ok
    truth = truth_calibration(cal, K, full)
    both = np.concatenate([camera_rays[ok], region_rays[covered]])
    pixels = np.concatenate([corners[ok], hull[covered]])
    fitted_over = np.concatenate([np.zeros(int(ok.sum()), bool), np.ones(int(covered.sum()), bool)])
    off = np.full(4, np.inf)
    off[ok] = aligned_difference(truth, both, pixels, fitted_over)[: int(ok.sum())]
    assert np.any(off > cal.options["trust_px"]), off  # the scene does what it is for
    for (x, y), error in zip(corners.astype(int), off):
        if error > cal.options["trust_px"]:
            assert not mask[y, x], (seed, cal.model, error)
    assert mask[cal.image_size[1] // 2, cal.image_size[0] // 2]  # where every board was


def covering_scene(seed: int, size=(1280, 960), per_place: int = 5):
    """Boards shot the way the advice asks: `per_place` tilted views at each of nine places in the frame
    (its corners, its edges' middles, its centre), each board as close to the frame's edges as the
    whole board fits, 0.3 px noise."""
    from zhang_calib.core.lens.projection import project
    from zhang_calib.core.rotation import matrix_to_rodrigues, rodrigues_to_matrix
    from zhang_calib.core.synthetic import grid

    rng = np.random.default_rng(seed)
    w, h = size
    K = np.array([[1000.0, 0.0, w / 2 + 7.3], [0.0, 1002.0, h / 2 - 4.1], [0.0, 0.0, 1.0]])
    board = grid(9, 6, 0.03)
    centre = board.mean(axis=0)
    views = []
    for fx in (0.0, 0.5, 1.0):
        for fy in (0.0, 0.5, 1.0):
            for _ in range(per_place):
                axis = rng.normal(size=2)
                axis /= np.linalg.norm(axis)
                R = rodrigues_to_matrix(np.array([*axis, 0.0]) * np.radians(rng.uniform(20, 45)))
                R = R @ rodrigues_to_matrix(np.array([0.0, 0.0, rng.uniform(-0.3, 0.3)]))
                rvec = matrix_to_rodrigues(R)
                z = rng.uniform(0.55, 0.7)
                for pull in np.linspace(0.0, 1.0, 41):  # from the frame's edge towards its middle until it fits
                    u = (fx + (0.5 - fx) * pull) * (w - 1)
                    v = (fy + (0.5 - fy) * pull) * (h - 1)
                    t = z * np.linalg.solve(K, [u, v, 1.0]) - R @ np.array([*centre, 0.0])
                    uv = project(K, TRUTH, rvec, t, board)
                    if uv.min() >= 3 and uv[:, 0].max() <= w - 4 and uv[:, 1].max() <= h - 4:
                        break
                views.append(View(f"view{len(views):02d}", uv + rng.normal(0, 0.3, uv.shape), np.arange(54)))
    return Observations(size, Board(board), views)


@pytest.mark.slow
def test_boards_all_over_the_frame_leave_nine_tenths_of_it_trusted():
    cal = calibrate(covering_scene(7))
    assert cal.quality["coverage"]["covered_fraction"] >= 0.9  # the scene covers the frame
    assert cal.quality["trusted"]["fraction"] >= 0.90, cal.quality["trusted"]["untrusted_by"]


def one_view(square_px: float, offset=(100.0, 100.0), size=(640, 480)) -> Calibration:
    """A pinhole calibration whose one view is a fronto-parallel 9 x 6 board, `square_px` per square."""
    pitch = 0.025
    board = np.array([(i * pitch, j * pitch) for j in range(6) for i in range(9)])
    f = 500.0
    z = f * pitch / square_px
    K = np.array([[f, 0, size[0] / 2], [0, f, size[1] / 2], [0, 0, 1]])
    tvec = np.array([(offset[0] - size[0] / 2) * z / f, (offset[1] - size[1] / 2) * z / f, z])
    view = ViewResult("v", np.zeros(3), tvec, 0.0, np.arange(54), np.zeros((54, 2)), np.ones(54, bool))
    return Calibration(size, "none", K, {}, Board(board), 0.0, {}, [view], {})


def test_a_corner_vouches_for_one_and_a_half_squares_of_the_image_around_it():
    cal = one_view(20.0)
    corners, reach = trusted_region.corner_reach(cal)
    assert len(corners) == 54 and np.allclose(reach, 1.5 * 20.0)
    assert np.allclose(corners[0], [100.0, 100.0]) and np.allclose(corners[-1], [260.0, 200.0])
    probe = np.array([[100.0 - 29.9, 100.0], [100.0 - 30.1, 100.0], [180.0, 150.0], [400.0, 300.0]])
    assert trusted_region.near_data(probe, corners, reach).tolist() == [True, False, True, False]


def test_near_data_is_every_corner_compared_with_every_point():
    """The cell bounds decide only what the corners themselves would: against the pairwise distances, on
    clustered corners, equal and unequal reaches, points on corners and far outside."""
    rng = np.random.default_rng(5)
    for trial in range(60):
        corners = rng.uniform(0, 100, (int(rng.integers(1, 300)), 2))
        if trial % 3 == 0:
            corners = np.round(corners / 5) * 5 + rng.normal(0, 0.3, corners.shape)
        reach = rng.uniform(0, 20, len(corners)) if trial % 4 else np.full(len(corners), 7.0)
        points = rng.uniform(-20, 120, (int(rng.integers(1, 3000)), 2))
        points[: min(len(corners), len(points))] = corners[: len(points)]
        pairwise = np.sum((points[:, None] - corners[None]) ** 2, axis=-1) <= reach ** 2
        assert np.array_equal(trusted_region.near_data(points, corners, reach), pairwise.any(axis=1)), trial


def test_a_corners_neighbours_are_the_nearest_and_ties_go_to_the_lower_board_index():
    """Against every pair sorted by (distance, board index): regular grids (ties at every edge), grids
    with holes, and scattered points, above and below the size where the search goes by cells; and the
    pitch, the median distance to the nearest other point."""
    rng = np.random.default_rng(3)
    grid = np.stack(np.meshgrid(np.arange(80.0), np.arange(50.0)), axis=-1).reshape(-1, 2) * 12.5
    cases = [grid, grid[:54], grid[rng.random(len(grid)) < 0.6], grid[rng.random(len(grid)) < 0.02],
             rng.uniform(0, 900, (2500, 2)), np.r_[grid[:30], grid[:30] + 1e5], grid[:3]]
    for trial, points in enumerate(cases):
        ids = rng.permutation(len(points) * 2)[: len(points)]
        d = np.linalg.norm(points[:, None] - points[None], axis=-1)
        np.fill_diagonal(d, np.inf)
        pitch = float(np.median(d.min(axis=1)))
        assert trusted_region._pitch(points) == pytest.approx(pitch, rel=1e-15), trial
        k = min(trusted_region.NEIGHBOURS, len(points) - 1)
        same = np.round(d / (trusted_region.TIE_UNIT * pitch))
        expected = [sorted(range(len(points)), key=lambda j: (same[i, j], ids[j]))[:k] for i in range(0, len(points), 7)]
        got = trusted_region._nearest(points, ids, k, trusted_region.TIE_UNIT * pitch)[::7]
        assert [sorted(row) for row in got.tolist()] == [sorted(row) for row in expected], trial


def test_the_mask_is_stored_on_the_std_grid_and_every_reader_gets_the_same_answer():
    obs, _, _ = random_scene(12, 9, 6, np.random.default_rng(8), noise_px=0.3, board_fraction=0.5, spread=0.3)
    cal = calibrate(obs, CalibrationOptions(model="brown"))
    quality = cal.quality
    stored = np.array(quality["trusted"]["mask"]["values"], dtype=bool)
    std_layout = quality["projection_std_aligned_px"]
    assert stored.shape == trusted_region.grid_values(std_layout).shape
    assert quality["trusted"]["mask"]["step_px"] == std_layout["step_px"]
    assert quality["trusted"]["mask"]["origin"] == std_layout["origin"]
    pixels = trusted_mask(cal)
    points = trusted_region.grid_points(std_layout).reshape(-1, 2).astype(int)
    # At each grid point the per-pixel mask says what the grid says.
    assert np.array_equal(pixels[points[:, 1], points[:, 0]], stored.ravel())
    assert abs(pixels.mean() - quality["trusted"]["fraction"]) < 0.005
    # The radius is where the trusted pixels end.
    v, u = np.nonzero(pixels)
    assert abs(np.hypot(u - cal.cx, v - cal.cy).max() - quality["trusted"]["radius_px"]) < 2.0
    # The file holds it, and reads back to the same answer.
    again = calibration_from_json(calibration_to_json(cal))
    assert np.array_equal(trusted_mask(again), pixels)
    # Another threshold judges the same maps again: at the own threshold the stored answer.
    assert np.array_equal(trusted_region.grid_mask(cal, quality["trusted"]["threshold_px"]), stored)
    looser = trusted_region.grid_mask(cal, 5.0)
    assert looser.sum() >= stored.sum() and np.all(looser[stored])
    # Never trusted where no corner is near, whatever the threshold.
    supported = np.array(quality["trusted"]["supported"]["values"], dtype=bool)
    assert not np.any(trusted_region.grid_mask(cal, 1e6) & ~supported)


def test_a_file_from_before_the_mask_is_judged_as_it_was():
    obs, _, _ = random_scene(12, 9, 6, np.random.default_rng(8), noise_px=0.3, board_fraction=0.5, spread=0.3)
    cal = calibrate(obs, CalibrationOptions(model="brown"))
    data = calibration_to_json(cal)
    radius = 300.0
    data["quality"]["trusted"] = {"threshold_px": 1.0, "fraction": 0.5, "radius_px": radius}
    old = calibration_from_json(data)
    mask = trusted_region.grid_mask(old)
    layout = old.quality["projection_std_aligned_px"]
    points = trusted_region.grid_points(layout)
    std = trusted_region.grid_values(layout)
    with np.errstate(invalid="ignore"):
        expected = (std <= 1.0) & (np.hypot(points[..., 0] - old.cx, points[..., 1] - old.cy) <= radius)
    assert np.array_equal(mask, expected)


def test_model_doubt_joins_the_trusted_region():
    """Auto on the sample-like scene: the rivals are the candidates within noise, and where their
    aligned difference to the chosen model exceeds the threshold the lens is not trusted."""
    obs, _, _ = random_scene(15, 9, 6, np.random.default_rng(104), noise_px=0.3, full=TRUTH, board_fraction=0.4,
                             spread=0.2)
    cal = calibrate(obs)
    quality = cal.quality
    table = {row["model"]: row for row in quality["model_selection"]}
    assert set(quality["model_doubt"]["models"]) == {m for m, r in table.items() if r.get("within_noise")} - {cal.model}
    doubt = trusted_region.grid_values(quality["model_doubt_px"])
    mask = trusted_region.grid_mask(cal)
    with np.errstate(invalid="ignore"):
        assert not np.any(mask & (doubt > quality["trusted"]["threshold_px"]))
    assert quality["trusted"]["model_doubt_measured"]


def test_a_dash_cameras_photos_are_trusted_only_where_the_models_agree():
    """Udacity's dash camera (tests/data/udacity-camera-cal/SOURCE.md): four models hold out alike, and
    differ by pixels even where the board was; the trusted region keeps to where they agree. Its photos
    also disagree with each other up to 7.6 times more than pixel noise explains, so the std they give
    narrow it further, to about a tenth of the frame (the model doubt alone leaves 39%)."""
    from pathlib import Path

    from zhang_calib.core.io import load_observations

    obs = load_observations(Path(__file__).parent / "data" / "udacity-camera-cal" / "observations.json")
    cal = calibrate(obs)
    quality = cal.quality
    assert cal.model == "radial2" and {"brown", "brown4"} <= set(quality["model_doubt"]["models"])
    assert max(quality["model_doubt"]["worst_px"].values()) > 2 * quality["trusted"]["threshold_px"]
    assert min(quality["corner_model_doubt_px"]) > 50
    untrusted = quality["trusted"]["untrusted_by"]
    assert quality["view_agreement"]["reported"] == "views"
    assert 0.05 < quality["trusted"]["fraction"] < 0.2 and untrusted["model_doubt"] > 0.5 and untrusted["std"] > 0.8
    assert quality["trusted"]["fraction"] <= 1 - untrusted["model_doubt"]
    assert any(a.startswith("add photos: radial2 and brown4 differ by up to") for a in quality["advice"])


def test_the_pitch_ratios_median_and_lengths_are_numpys_to_the_bit():
    from zhang_calib.core.trust import trusted_region

    rng = np.random.default_rng(3)
    for k in range(1, 7):
        values = rng.normal(size=(5, 7, k)) * 10.0 ** rng.integers(-3, 4, size=(5, 7, 1))
        values[0, 0, 0] = np.inf
        assert np.array_equal(trusted_region._median_last(values), np.median(values, axis=-1))
    steps = rng.normal(size=(9, 11, 2)) * 1e3
    assert np.array_equal(trusted_region.lengths(steps[..., 0], steps[..., 1]), np.linalg.norm(steps, axis=-1))
    points = rng.normal(size=(40, 2))
    low, extent = trusted_region._bounds(points)
    assert np.array_equal(low, points.min(axis=0)) and np.array_equal(extent, points.max(axis=0) - points.min(axis=0))
