"""Build Scene refuses, before building anything, what Blender would show wrong without a word, and
says by name what it changes in the user's scene or cannot do: a photo of another size, photos not
found (and the fix), the user's object hiding the build, the new render size, the clip's lens model
and what it loses, colour management that alters the plate."""
from __future__ import annotations

from dataclasses import replace

import bpy
import cv2
import numpy as np
import pytest

from zhang_calib.blender.scene.build import build_scene
from zhang_calib.core.errors import InputError


def _nothing_built():
    return not bpy.data.collections and not bpy.data.objects and not bpy.data.texts and not bpy.data.cameras


@pytest.mark.parametrize("change, match", [
    # The core's checks of every calibration (core/validation.check_calibration) come first ...
    (lambda c: replace(c, image_size=(100_000, 100_000), K=c.K * [[156.25], [208.33], [1]]),
     r"image_size 100000 x 100000 is larger than any photo"),
    (lambda c: replace(c, views=[replace(c.views[0], rvec=np.array([1e200, 0.0, 0.0]))] + c.views[1:]),
     r"view 'left01.jpg' has a rotation of (inf|1e\+200) rad"),
    (lambda c: replace(c, views=c.views[:2] + [replace(c.views[2], tvec=-c.views[2].tvec)] + c.views[3:]),
     r"in view 'left03.jpg' the board is behind the camera"),
    # ... then what Blender itself would change: a lens under 1 mm, a camera beyond float32.
    (lambda c: replace(c, K=np.array([[15.0, 0, 320], [0, 15.0, 240], [0, 0, 1]])),
     r"640x480 px calibration at a 36 mm sensor would need Focal Length = 0.84375, outside what Blender keeps "
     r"\(1 to"),
    (lambda c: replace(c, views=c.views[:3] + [replace(c.views[3], tvec=np.array([0.0, 0.0, 1e300]))]),
     r"view 'left04.jpg': its pose puts the camera [0-9.]+e\+299 m away, more than Blender can hold"),
])
def test_what_blender_would_clamp_or_cannot_hold_is_refused_before_anything_is_built(addon, opencv_calibration,
                                                                                    change, match):
    with pytest.raises(InputError, match=match):
        build_scene(bpy.context.scene, "bad", change(opencv_calibration), {})
    assert _nothing_built()


@pytest.mark.parametrize("sensor, match", [  # core/validation.check_sensor_mm, the command line's rule too
    (float("inf"), "the sensor width must lie between 1 and 1000 mm, not inf"),
    (float("nan"), "the sensor width must lie between 1 and 1000 mm, not nan"),
    (0.0, "the sensor width must lie between 1 and 1000 mm, not 0"),
    (-36.0, "the sensor width must lie between 1 and 1000 mm, not -36"),
    (0.5, "the sensor width must lie between 1 and 1000 mm, not 0.5"),
])
def test_a_sensor_width_blender_cannot_hold_is_refused(addon, opencv_calibration, sensor, match):
    with pytest.raises(InputError, match=match):
        build_scene(bpy.context.scene, "bad", opencv_calibration, {}, sensor_mm=sensor)
    assert _nothing_built()


def test_a_render_size_blender_would_clamp_is_named(addon):
    from zhang_calib.blender.scene.limits import check_camera_settings
    from zhang_calib.core.tools.blender_camera import camera_from_intrinsics

    settings = camera_from_intrinsics([[5e4, 0, 35e3], [0, 5e4, 1e3], [0, 0, 1]], (70_000, 2_000))
    with pytest.raises(InputError, match=r"the overscan camera would need Resolution X = 70000, outside what "
                                         r"Blender keeps \(4 to 65536\)"):
        check_camera_settings("the overscan camera", settings)


def test_photos_of_another_size_and_photos_not_found_are_named(addon, opencv_calibration, sample_photos, tmp_path):
    small = tmp_path / "left03.jpg"
    cv2.imwrite(str(small), cv2.resize(cv2.imread(sample_photos["left03.jpg"]), (320, 240)))
    photos = dict(sample_photos, **{"left03.jpg": str(small), "left05.jpg": str(tmp_path / "gone" / "left05.jpg")})
    report = build_scene(bpy.context.scene, "sizes", opencv_calibration, photos, plate_dir=tmp_path / "plates")
    text = "\n".join(report.warnings)
    assert ("left03.jpg: left03.jpg is 320x240 px, but the calibration is 640x480; its camera has no background "
            "and the clip skips it") in text
    assert "1 photo(s) not found (looked in" in text and "left05.jpg" in text and "--photos FOLDER" in text
    cameras = {o["zhang_calib_view"]: o for o in report.cameras}
    assert not cameras["left03.jpg"].data.show_background_images
    assert not cameras["left05.jpg"].data.show_background_images
    assert cameras["left04.jpg"].data.show_background_images


def test_the_render_size_change_and_a_hiding_object_are_said(addon, opencv_calibration, sample_photos, tmp_path):
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 1920, 1080, 50
    bpy.ops.mesh.primitive_cube_add(size=2.0)  # Blender's default cube, around the 25 cm board
    report = build_scene(scene, "seen", opencv_calibration, sample_photos, plate_dir=tmp_path / "plates")
    # The sample's fy/fx is 1.00023: Blender's pixel aspect says so. Each change is said with what it was.
    assert ("the scene now renders at 640 x 480 px (it was 1920 x 1080), at 100 % (it was 50 %), with pixel "
            "aspect 1.00023:1 (it was 1:1): the photos' size and pixel aspect, for every camera" in report.notes), \
        report.notes
    assert any(w.startswith("'Cube' (not ours) encloses the board and its cameras") for w in report.warnings)
    assert "Cube" in bpy.data.objects  # never deleted
    again = build_scene(scene, "seen", opencv_calibration, sample_photos, plate_dir=tmp_path / "plates")
    assert not any("now renders" in n for n in again.notes)  # nothing changed the second time
    # Only what changed: the size is the photos' already, the percentage is not.
    scene.render.resolution_percentage = 50
    third = build_scene(scene, "seen", opencv_calibration, sample_photos, plate_dir=tmp_path / "plates")
    assert [n for n in third.notes if "now renders" in n] == [
        "the scene now renders at 100 % (it was 50 %): the photos' size and pixel aspect, for every camera"]


def test_the_clip_gets_the_best_allowed_lens_model_and_says_what_it_loses(addon, opencv_calibration, sample_photos,
                                                                          tmp_path):
    from zhang_calib.core.tools.blender_clip import lens_from_clip
    from zhang_calib.core.tools.blender_camera import ClipCameraSettings
    from zhang_calib.core.tools.lens_models import lens_model
    from zhang_calib.blender.scene.movie_clip import COEFFICIENTS
    from zhang_calib.exchange.fidelity import plate_samples, measure_errors

    scene = bpy.context.scene
    report = build_scene(scene, "exact", opencv_calibration, sample_photos, plate_dir=tmp_path / "plates")
    assert report.clip.tracking.camera.distortion_model == "BROWN"
    assert "movie clip lens: BROWN holds this lens exactly" in report.notes

    report = build_scene(scene, "fitted", opencv_calibration, sample_photos, plate_dir=tmp_path / "plates",
                         clip_models={"POLYNOMIAL", "DIVISION"})
    choice = report.clip_choice
    camera = report.clip.tracking.camera
    assert camera.distortion_model == choice.model == "POLYNOMIAL"
    warning = next(w for w in report.warnings if w.startswith("movie clip lens: POLYNOMIAL is the closest allowed"))
    assert "use the ST map for exact distortion" in warning
    # What Blender holds (float32), evaluated with libmv's POLYNOMIAL formula, costs what was reported.
    held = ClipCameraSettings(camera.focal_length_pixels, tuple(camera.principal_point_pixels), camera.pixel_aspect,
                              camera.sensor_width, camera.distortion_model, {n: getattr(camera, n) for n in COEFFICIENTS})
    _, name, values = lens_from_clip(held, (640, 480))
    distort, undistort = measure_errors(lens_model(name), values, 1.0, plate_samples(opencv_calibration))
    assert max(distort.max(), undistort.max()) == pytest.approx(choice.conversion.frame.worst, rel=0.01)


def test_colour_management_that_alters_the_plate_is_said_and_our_scenes_pass_it_through(addon, opencv_calibration,
                                                                                         sample_photos, tmp_path):
    scene = bpy.context.scene
    assert scene.view_settings.view_transform != "Standard"  # Blender's default (AgX, Filmic before 4.0)
    report = build_scene(scene, "colour", opencv_calibration, sample_photos, plate_dir=tmp_path / "plates")
    warning = next(w for w in report.warnings if w.startswith("the scene's colour management"))
    assert f"view transform {scene.view_settings.view_transform}" in warning and "Standard View button" in warning
    assert scene.view_settings.view_transform != "Standard"  # the user's scene is theirs
    overscan = report.overscan_scene
    assert (overscan.view_settings.view_transform, overscan.view_settings.look) == ("Standard", "None")
    assert overscan.display_settings.display_device == "sRGB" and overscan.render.dither_intensity == 0
    assert bpy.ops.zhangcalib.use_standard_view() == {"FINISHED"}
    again = build_scene(scene, "colour", opencv_calibration, sample_photos, plate_dir=tmp_path / "plates")
    assert not any("colour management" in w for w in again.warnings)
