"""What the sidebar's panels share: their place, the stored result they show, the state of the work."""
from __future__ import annotations

import bpy

from ...core.errors import CalibrationError
from .. import result_store
from ..properties import NOT_YET
from ..scene import ownership


#: What the main panel says when the built scene shows an earlier calibration.
STALE_BUILD = "The scene was built from an earlier calibration: Rebuild"


class SidebarPanel:
    """A sub-panel of the 3D Viewport's sidebar tab "Calibrate"."""

    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Calibrate"

    @classmethod
    def poll(cls, context):
        return context.scene is not None and hasattr(context.scene, "zhang_calib")


_cache: dict = {"key": None, "value": None, "fingerprint": None}


def _stored(name: str) -> dict:
    """The stored calibration and its fingerprint, parsed again only when the text changes (draw runs
    often). Keyed on the whole text, so any edit, by Calibrate or by hand, is seen."""
    text = bpy.data.texts.get(result_store.result_text_name(name))
    if text is None:
        return {"value": None, "fingerprint": None}
    key = (name, text.as_pointer(), hash(text.as_string()))
    if _cache["key"] != key:
        try:
            _cache["value"] = result_store.load_result(name)[0]
        except CalibrationError:
            _cache["value"] = None
        _cache["fingerprint"] = result_store.stored_fingerprint(name)
        _cache["key"] = key
    return _cache


def stored_result(name: str):
    """The stored calibration for the panel (None without one, or when it cannot be read)."""
    return _stored(name)["value"]


def built_collection(name: str):
    """The collection Build Scene made for `name`, if it has objects."""
    collection = ownership.find(bpy.data.collections, name, "collection")
    return collection if collection is not None and len(collection.objects) else None


def build_is_stale(name: str) -> bool:
    """The built scene was made from another calibration than the one stored now (Calibrate ran after
    Build Scene, or a Ctrl-Z took a calibration back)."""
    collection = built_collection(name)
    if collection is None:
        return False
    current = _stored(name)
    built = collection.get(ownership.BUILT_FROM_KEY)
    if built is not None and current["fingerprint"] is not None:
        return built != current["fingerprint"]
    rms = collection.get("zhang_calib_rms_px")  # a build made before the fingerprint was kept
    return current["value"] is not None and rms is not None and abs(rms - current["value"].rms_px) > 1e-9


def next_step(context) -> str:
    """One sentence: what to do next, from the source (photos or a clip), the photo list, the result
    and the build."""
    settings = context.scene.zhang_calib
    clip = settings.source == "CLIP"
    if settings.busy:
        if settings.rendering:
            return "Rendering the overscan frames: then F12 gives the CG bent like the lens"
        return f"Detecting in the background: Esc or Cancel stops after the current {'frame' if clip else 'photo'}"
    before = _clip_detection_step(settings) if clip else _photo_detection_step(list(settings.photos))
    if before:
        return before
    if stored_result(settings.name) is None:
        return "Next: press Calibrate"
    if built_collection(settings.name) is None:
        made = "the clip's lens" if clip else "the movie clip"
        return f"Next: press Build Scene for the cameras, the board and {made}"
    if build_is_stale(settings.name):
        return STALE_BUILD
    if clip:
        return "Next: look through a frame's camera with the eye on its row, or scrub the timeline through the views camera"
    return "Next: look through a photo's camera with the eye on its row; the board must sit on the photo"


def _photo_detection_step(photos) -> str | None:
    """What to do before photos are detected, or None once they are."""
    if not photos:
        return "Next: add photos of the board with + beside the photo list (no selection adds the folder)"
    new = sum(p.status == NOT_YET for p in photos)
    if new == len(photos):
        return "Next: check the pattern (counts are inner corners for a chessboard), then press Detect"
    if new:
        return f"Next: press Detect again for the {new} photo(s) not looked at yet"
    if not any(p.point_count for p in photos):
        return "No photo showed the pattern: check the pattern's counts and square size, then Detect again"
    return None


def _clip_detection_step(settings) -> str | None:
    """What to do before a clip's frames are chosen (Detect fills the list with them), or None once they are."""
    if settings.clip is None:
        return "Next: choose the clip to calibrate (or Use Photos)"
    if not len(settings.photos):
        return "Next: set the scene's frame range over the board's shot, then press Detect to choose frames"
    return None
