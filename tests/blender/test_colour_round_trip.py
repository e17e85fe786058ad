"""A plate passes through the exact undistort and redistort paths untouched, under the colour settings
Build Scene gives its own scenes (scene/colour.py); Blender's defaults, the AgX view transform and
8-bit dither, alter it.

The plate enters the compositor from Build Scene's movie clip (sRGB photos), goes through the built
exact undistort group and then the exact redistort group, and is written as an 8-bit PNG, as a user
writes a plate. A smooth plate (full-range colour ramps) isolates the colour: two bilinear resamplings
of a ramp change nothing. On a real photo the same round trip also blurs its sharp edges; that figure
is printed, not asserted.
"""
from __future__ import annotations

import bpy
import cv2
import numpy as np
import pytest

from clip_probe import render_clip_through
from zhang_calib.blender.scene.build import build_scene

#: Pixels left out at the frame's edge, where a bilinear lookup reaches past the plate.
BORDER = 4


def srgb_to_linear(levels: np.ndarray) -> np.ndarray:
    c = levels / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def linear_to_srgb(linear: np.ndarray) -> np.ndarray:
    c = np.clip(linear, 0, 1)
    return 255 * np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1 / 2.4) - 0.055)


def _exact_groups(name: str):
    by_name = {g.name: g for g in bpy.data.node_groups}
    return by_name[f"{name}: exact undistort (ST map)"], by_name[f"{name}: exact redistort (ST map)"]


def _difference(got: np.ndarray, plate_rgb: np.ndarray) -> np.ndarray:
    return np.abs(got.astype(int) - plate_rgb.astype(int))[BORDER:-BORDER, BORDER:-BORDER]


@pytest.fixture
def smooth_plate(tmp_path):
    v, u = np.mgrid[0:480, 0:640].astype(float)
    rgb = np.dstack([255 * u / 639, 255 * v / 479, 255 * (0.5 + 0.5 * np.sin(2 * np.pi * (u + v) / 1120))])
    path = tmp_path / "plate.png"
    cv2.imwrite(str(path), np.rint(rgb[..., ::-1]).astype(np.uint8))
    return path, cv2.imread(str(path))[..., ::-1]


def test_the_plate_comes_out_as_it_went_in_through_both_exact_paths(addon, opencv_calibration, smooth_plate,
                                                                     tmp_path):
    path, plate = smooth_plate
    photos = {v.name: str(path) for v in opencv_calibration.views}
    report = build_scene(bpy.context.scene, "round", opencv_calibration, photos, plate_dir=tmp_path / "plates")
    groups = _exact_groups("round")
    standard = _difference(render_clip_through(report.clip, groups, tmp_path / "standard.png"), plate)
    agx = _difference(render_clip_through(report.clip, groups, tmp_path / "agx.png", "AgX"), plate)
    dither = _difference(render_clip_through(report.clip, groups, tmp_path / "dither.png", dither=1.0), plate)
    print(f"round trip of a smooth plate, levels of 255: Standard, no dither: mean {standard.mean():.3f}, max "
          f"{standard.max()}; with Blender's default dither 1: mean {dither.mean():.2f}, max {dither.max()}; AgX: mean "
          f"{agx.mean():.2f}, 99th percentile {np.percentile(agx, 99):.0f}")
    assert standard.mean() < 0.05 and standard.max() <= 1
    assert dither.mean() > 0.1  # Blender's default dither adds noise to every 8-bit plate
    assert agx.mean() > 5.0  # and its default view transform alters every plate it touches


def test_a_real_photo_round_trip_is_only_the_resampling(addon, opencv_calibration, sample_photos, tmp_path):
    from zhang_calib.blender.scene.undistorted_photos import remap_bilinear
    from zhang_calib.core.tools.overscan import overscan_camera
    from zhang_calib.core.tools.stmap import build_stmap, pixels_from_st

    report = build_scene(bpy.context.scene, "photo", opencv_calibration, sample_photos, plate_dir=tmp_path / "plates")
    got = render_clip_through(report.clip, _exact_groups("photo"), tmp_path / "photo.png")
    plate = cv2.imread(sample_photos["left01.jpg"])[..., ::-1]
    # The same two resamplings in float64, in linear light as Blender's compositor works, colour
    # untouched otherwise: what the paths must give.
    oc = overscan_camera(opencv_calibration, "auto")
    undistort, redistort = build_stmap(opencv_calibration, "undistort", oc), build_stmap(opencv_calibration, "redistort", oc)
    ideal = remap_bilinear(srgb_to_linear(plate), pixels_from_st(undistort.st, undistort.source_size), undistort.valid)
    expected = linear_to_srgb(remap_bilinear(ideal, pixels_from_st(redistort.st, redistort.source_size),
                                             redistort.valid))
    against_plate = _difference(got, plate)
    against_resampled = _difference(got, np.rint(expected))
    print(f"round trip of left01.jpg, levels of 255: against the photo mean {against_plate.mean():.2f} (99th "
          f"percentile {np.percentile(against_plate, 99):.0f}: the edges, blurred by two bilinear resamplings); "
          f"against the same resamplings in float64 mean {against_resampled.mean():.3f}, 99th percentile "
          f"{np.percentile(against_resampled, 99):.0f}, max {against_resampled.max()}")
    assert against_resampled.mean() < 0.05 and against_resampled.max() <= 1
