"""Circle centres (detect/circle_centres.py) on synthetic views with exact truth, against OpenCV's default.

Views are warped at 4x and area-averaged (detect/synthetic.py); truth is the homography applied to
``BoardSpec.object_points()``, the projected circle centres. OpenCV's default ``findCirclesGrid`` runs
in the same test as the baseline. Every bound below is a measured figure with some room, stated where
it is asserted.
"""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from zhang_calib.core.patterns import BoardSpec
from zhang_calib.detect import detect_in_gray
from zhang_calib.detect.circle_centres import _pole, refine_circle_centres
from zhang_calib.detect.circles import find_grid
from zhang_calib.detect.ordering import canonical_order
from zhang_calib.detect.synthetic import add_noise, apply_homography, pose_homography, render_view
from zhang_calib.targets import render_pattern
from zhang_calib.targets.layout import circle_diameter

K = np.array([[800.0, 0, 319.5], [0, 800.0, 255.5], [0, 0, 1]])
SIZE = (640, 512)
ACIRCLES = BoardSpec("acircles", 4, 11, "20mm")


def view_of(spec, tilt, roll_deg, distance, K=K):
    """Homography of a view looking at the board's centre: tilted by the rotation vector (tilt, 0),
    turned by roll_deg in the board plane."""
    centre = spec.object_points().mean(axis=0)
    R_tilt, _ = cv2.Rodrigues(np.array([tilt[0], tilt[1], 0.0]))
    R_roll, _ = cv2.Rodrigues(np.array([0, 0, np.radians(roll_deg)]))
    R = R_tilt @ R_roll
    t = np.array([0.0, 0.0, distance]) - R @ np.array([centre[0], centre[1], 0.0])
    return pose_homography(K, cv2.Rodrigues(R)[0].ravel(), t)


def opencv_default(gray, spec):
    grid = cv2.CALIB_CB_ASYMMETRIC_GRID if spec.type == "acircles" else cv2.CALIB_CB_SYMMETRIC_GRID
    found, centres = cv2.findCirclesGrid(gray, spec.pattern_size, flags=grid)
    assert found
    return canonical_order(centres.reshape(-1, 2).astype(np.float64), spec.type, spec.cols, spec.rows)


def circle_conic(centre, radius):
    x, y = centre
    return np.array([[1.0, 0, -x], [0, 1.0, -y], [-x, -y, x * x + y * y - radius * radius]])


def test_projected_centre_is_the_pole_of_the_vanishing_line():
    """The identity the refinement rests on, exactly: for the image C' = H^-T C H^-1 of a circle C, the
    pole of l = H^-T (0, 0, 1) is H applied to the circle's centre; the ellipse's own centre is not."""
    H = view_of(ACIRCLES, (0.8, -0.5), 30, 0.3)
    Hi = np.linalg.inv(H)
    line = Hi.T @ np.array([0.0, 0.0, 1.0])
    for centre in ACIRCLES.object_points()[[0, 21, 43]]:
        image_conic = Hi.T @ circle_conic(centre, 0.007) @ Hi
        projected = apply_homography(H, centre[None])[0]
        np.testing.assert_allclose(_pole(image_conic, line), projected, atol=1e-8)
        ellipse_centre = _pole(image_conic, np.array([0.0, 0.0, 1.0]))
        assert np.linalg.norm(ellipse_centre - projected) > 0.05  # what a blob detector measures


#: seeded steep views: (tilt rotation vector, roll degrees, distance m, blur px, noise grey levels)
STEEP = [((0.7, 0.3), 20, 0.50, 0.7, 2.0), ((-0.4, 0.75), -65, 0.55, 1.2, 3.0),
         ((0.85, 0.0), 170, 0.60, 0.5, 3.5), ((0.2, -0.8), 95, 0.50, 1.0, 1.5)]


@pytest.mark.parametrize("tilt, roll, distance, blur, noise", STEEP)
def test_steep_views_ours_beats_opencv_default(tilt, roll, distance, blur, noise):
    """Measured: OpenCV mean 0.057-0.084 px, max 0.10-0.14 px (its perspective bias); ours mean
    0.003-0.009, max 0.008-0.022 px."""
    image, ppm, origin = render_pattern(ACIRCLES, 64)
    H = view_of(ACIRCLES, tilt, roll, distance)
    photo = add_noise(render_view(image, ppm, origin, H, SIZE), noise, seed=roll % 97, blur_sigma=blur)
    truth = apply_homography(H, ACIRCLES.object_points())
    points, ids = detect_in_gray(photo, ACIRCLES)
    ours = np.linalg.norm(points - truth[ids], axis=1)
    theirs = np.linalg.norm(opencv_default(photo, ACIRCLES) - truth, axis=1)
    assert ours.mean() <= theirs.mean() and ours.max() <= theirs.max()
    assert ours.mean() < 0.02 and ours.max() < 0.05


@pytest.mark.parametrize("distance", [0.4, 0.8, 1.2])
@pytest.mark.parametrize("noise, blur", [(0.0, 0.0), (3.0, 0.8)])
def test_small_circles(distance, noise, blur):
    """Circles of 9, 5 and 3 px radius (12 mm spacing from 0.4-1.2 m): measured ours mean 0.006-0.026,
    max 0.012-0.039 px; OpenCV mean 0.014-0.049, max 0.032-0.078 px."""
    spec = BoardSpec("acircles", 4, 11, "12mm")
    image, ppm, origin = render_pattern(spec, 48)
    K_wide = np.array([[900.0, 0, 319.5], [0, 900.0, 239.5], [0, 0, 1]])
    H = view_of(spec, (0.25, -0.2), 20, distance, K_wide)
    photo = add_noise(render_view(image, ppm, origin, H, (640, 480)), noise, seed=3, blur_sigma=blur)
    truth = apply_homography(H, spec.object_points())
    points, _ = detect_in_gray(photo, spec)
    ours = np.linalg.norm(points - truth, axis=1)
    theirs = np.linalg.norm(opencv_default(photo, spec) - truth, axis=1)
    assert ours.mean() <= theirs.mean() and ours.max() <= theirs.max()
    assert ours.max() < 0.05


def test_a_circle_that_cannot_be_fitted_keeps_its_centre():
    """Half a circle hidden under paper-white: its rays start light, too few cross an edge, and the
    detector's centre stays; every other circle is refined."""
    image, ppm, origin = render_pattern(ACIRCLES, 64)
    H = view_of(ACIRCLES, (0.3, 0.2), 10, 0.5)
    photo = render_view(image, ppm, origin, H, SIZE)
    found = opencv_default(photo, ACIRCLES)
    x, y = np.round(found[21]).astype(int)
    radius = circle_diameter(ACIRCLES) / 2 * 800 / 0.5
    photo[y - int(radius) - 3:y + int(radius) + 4, x:x + int(radius) + 4] = np.percentile(photo, 95)
    refined_centres, refined = refine_circle_centres(photo, found, ACIRCLES.object_points())
    assert not refined[21] and refined.sum() == ACIRCLES.point_count - 1
    np.testing.assert_array_equal(refined_centres[21], found[21])


def test_a_blank_picture_changes_nothing():
    found = apply_homography(view_of(ACIRCLES, (0.3, 0.2), 10, 0.5), ACIRCLES.object_points())
    centres, refined = refine_circle_centres(np.full((512, 640), 200, np.uint8), found, ACIRCLES.object_points())
    assert not refined.any()
    np.testing.assert_array_equal(centres, found)


def test_large_photo_found_on_a_copy_is_refined_at_full_size():
    """A 2560 x 1920 photo is searched on a 2400 px copy, where its circles (85 px across there) exceed the
    default blob area limit and the large-circle detector finds them. Refined at full size, the
    centres go from the copy's (measured mean 0.30, max 0.44 px off) to mean 0.003, max 0.006 px."""
    K_big = np.array([[3200.0, 0, 1279.5], [0, 3200.0, 959.5], [0, 0, 1]])
    image, ppm, origin = render_pattern(ACIRCLES, 96)
    H = view_of(ACIRCLES, (0.5, 0.3), 40, 0.5, K_big)
    photo = add_noise(render_view(image, ppm, origin, H, (2560, 1920), supersample=2), 2.0, seed=7,
                      blur_sigma=1.0)
    truth = apply_homography(H, ACIRCLES.object_points())
    copy_centres = np.linalg.norm(find_grid(photo, ACIRCLES) - truth, axis=1)
    points, _ = detect_in_gray(photo, ACIRCLES)
    ours = np.linalg.norm(points - truth, axis=1)
    assert ours.mean() < 0.1 * copy_centres.mean() and ours.max() < 0.02
