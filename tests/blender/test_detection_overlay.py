"""Show Detection's picture (blender/detection_overlay.py): the marks where the points are, the residual
arrows magnified by the factor written in the legend, the untrusted region shaded."""
import numpy as np

from zhang_calib.blender.detection_overlay import GREEN, RED, UNTRUSTED, YELLOW, arrow_scale, draw_detection


def test_the_arrow_scale_is_a_round_number_that_makes_a_typical_residual_readable():
    residuals = np.full((50, 2), [0.3, 0.4])  # 0.5 px each
    # 2 % of a 640 x 480 diagonal is 16 px; 16 / 0.5 = 32, rounded down to 1, 2 or 5 times 10^k: 20.
    assert arrow_scale(residuals, (640, 480)) == 20
    assert arrow_scale(np.full((5, 2), 30.0), (640, 480)) == 1  # already large: never shrunk
    assert arrow_scale(np.zeros((5, 2)), (640, 480)) == 1


def test_marks_arrows_and_shading_are_where_they_belong():
    picture = np.full((480, 640), 128, np.uint8)
    model = np.array([[200.0, 150.0], [300.0, 200.0]])
    seen = model + [[0.5, 0.0], [0.0, 0.5]]  # 0.5 px residuals: drawn x20 (2 % of 800 px / 0.5 = 32)
    trusted = np.ones((480, 640), bool)
    trusted[:, 590:] = False
    image, scale = draw_detection(picture, "v.jpg", seen, model, None, 0.5, trusted)
    assert scale == 20
    bgr = image.astype(int)

    def near(colour, x, y, radius=1):
        patch = bgr[y - radius:y + radius + 1, x - radius:x + radius + 1].reshape(-1, 3)
        return np.min(np.abs(patch - colour).sum(axis=1)) < 60

    assert near(GREEN, 200, 150 + 5)          # the detected cross's arm (half-length 6 at 640 px)
    assert near(RED, 197, 147)                # the reprojected circle (radius 4), off the cross
    assert near(YELLOW, 200 + 8, 150)         # the arrow, beyond the cross, towards 200 + 20 * 0.5
    assert not near(YELLOW, 200 + 16, 150 + 8, 0)
    assert near(YELLOW, 300, 200 + 8)
    # Shaded where untrusted: 55 % of the photo plus 45 % of the tint, away from the border line.
    np.testing.assert_allclose(bgr[250, 620], 0.55 * 128 + 0.45 * np.array(UNTRUSTED), atol=1)
    assert np.all(bgr[250, 100] == 128)       # trusted and unmarked: the photo
    assert bgr[:30, :150].mean() < 80         # the legend's box
