"""When the panel's operators can run: the conditions several of them share."""


def scene_idle(context) -> bool:
    """A scene, and no detection running in the background for it."""
    return context.scene is not None and not context.scene.zhang_calib.busy


def has_active_photo(context) -> bool:
    """The photo list has an active row."""
    settings = context.scene.zhang_calib
    return 0 <= settings.photos_index < len(settings.photos)
