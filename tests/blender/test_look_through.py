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
