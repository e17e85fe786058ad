"""When the panel's operators can run: the conditions several of them share."""

from . import result_store


def scene_idle(context) -> bool:
    """A scene, and no detection running in the background for it."""
    return context.scene is not None and not context.scene.zhang_calib.busy


def has_active_photo(context) -> bool:
    """The photo list has an active row."""
    settings = context.scene.zhang_calib
    return 0 <= settings.photos_index < len(settings.photos)


def has_result(context) -> bool:
    """The scene's calibration has a stored result (Calibrate has run)."""
    scene = context.scene
    return scene is not None and hasattr(scene, "zhang_calib") and result_store.has_result(scene.zhang_calib.name)
