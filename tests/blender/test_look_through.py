"""Look Through, in one click: the photo's camera is the scene camera, the other view cameras are
hidden, the board's grid of loose edges (selected, so bright) is shown over the undistorted photo in
place of the opaque board; Stop Looking Through undoes it."""
import bpy
import pytest

from conftest import SAMPLES


@pytest.fixture
def built(addon):
    settings = bpy.context.scene.zhang_calib
    settings.name = "look"
    settings.pattern, settings.cols, settings.rows, settings.square = "chessboard", 9, 6, 0.025
    assert bpy.ops.zhangcalib.add_photos(directory=str(SAMPLES), whole_folder=True) == {"FINISHED"}
    assert bpy.ops.zhangcalib.do_all() == {"FINISHED"}
    return settings


def test_look_through_a_photo_and_back(built):
    settings = built
    scene = bpy.context.scene
    cameras = {o["zhang_calib_view"]: o for o in bpy.data.objects if o.get("zhang_calib_view")}
    board, grid = bpy.data.objects["look board"], bpy.data.objects["look board grid"]
    assert grid.hide_get() and not board.hide_get() and grid.hide_render  # the grid only while looking
    assert bpy.ops.zhangcalib.look_through(view_name="left05.jpg") == {"FINISHED"}
    assert scene.camera == cameras["left05.jpg"]
    assert [name for name, cam in cameras.items() if not cam.hide_get()] == ["left05.jpg"]
    assert board.hide_get() and not grid.hide_get() and grid.select_get()  # the grid over the photo, bright
    assert settings.photos[settings.photos_index].view_name == "left05.jpg" and settings.looking_through == "left05.jpg"
    background = cameras["left05.jpg"].data.background_images[0].image
    assert "undistorted" in background.filepath  # the photo undistorted with the lens, not the raw one
    # The active photo's button looks through it too.
    settings.photos_index = 0
    assert bpy.ops.zhangcalib.look_through() == {"FINISHED"}
    assert scene.camera == cameras["left01.jpg"] and cameras["left05.jpg"].hide_get()
    assert bpy.ops.zhangcalib.stop_look_through() == {"FINISHED"}
    assert not any(cam.hide_get() for cam in cameras.values()) and not board.hide_get() and grid.hide_get()
    assert settings.looking_through == ""


def test_look_through_says_what_is_missing(addon):
    settings = bpy.context.scene.zhang_calib
    settings.photos.add().filepath = str(SAMPLES / "left01.jpg")
    with pytest.raises(RuntimeError, match=r"build the scene first \(Build Scene\)"):
        bpy.ops.zhangcalib.look_through()


class _Region:
    def __init__(self, kind, x, y, width, height):
        self.type, self.x, self.y, self.width, self.height = kind, x, y, width, height


def test_the_camera_frame_fits_the_part_of_the_view_the_sidebar_leaves():
    """Blender draws the camera frame at zoom factor f as f times its zoom-1 size, centred at
    (winx/2 - 2 f dx winx, winy/2 - 2 f dy winy) for the view offset (dx, dy): the fit puts all of it
    inside the visible part (the real-Blender UI test checks the same on Blender's own drawing)."""
    from zhang_calib.blender.viewport import (camera_frame_px, camera_view_fit, visible_rect, zoom_factor,
                                              zoom_from_factor)

    for zoom in (-30.0, 0.0, 12.5, 100.0):
        assert zoom_from_factor(zoom_factor(zoom)) == pytest.approx(zoom)
    # A 1600 x 1200 screen's 3D Viewport: the toolbar over its left edge, the sidebar over its right.
    window = _Region("WINDOW", 0, 240, 1320, 820)
    area = type("Area", (), {"regions": [window, _Region("TOOLS", 0, 240, 46, 820),
                                         _Region("UI", 1030, 240, 290, 820), _Region("HUD", 50, 250, 200, 30),
                                         _Region("HEADER", 0, 1060, 1320, 26)]})()
    visible = visible_rect(area, window)
    assert visible == (46.0, 0.0, 1030.0, 820.0)
    for render in ((640, 480, 1.0, 1.00076), (480, 640, 1.0, 1.0), (1920, 800, 1.0, 1.0)):
        frame = camera_frame_px("AUTO", render, (window.width, window.height))
        zoom, (dx, dy) = camera_view_fit((window.width, window.height), visible, frame, margin_px=12)
        f = zoom_factor(zoom)
        w, h = f * frame[0], f * frame[1]
        cx, cy = window.width / 2 - 2 * f * dx * window.width, window.height / 2 - 2 * f * dy * window.height
        left, bottom, right, top = cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2
        assert visible[0] + 11.9 <= left and right <= visible[2] - 11.9, render
        assert visible[1] + 11.9 <= bottom and top <= visible[3] - 11.9, render
        # As large as the room allows: one side touches the margin.
        assert min(left - visible[0], visible[2] - right, bottom - visible[1], visible[3] - top) == pytest.approx(12)
    # A frame's drawn aspect is the render's: 640 x 480 at zoom 1 spans the viewport's width.
    assert camera_frame_px("AUTO", (640, 480, 1.0, 1.0), (1320, 820)) == (1320.0, 990.0)
    assert camera_frame_px("AUTO", (480, 640, 1.0, 1.0), (1320, 820)) == pytest.approx((990.0, 1320.0))
