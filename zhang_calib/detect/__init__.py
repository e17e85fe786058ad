"""Pattern detection on photos (OpenCV): folders of photos in, ``Observations`` and per-photo statuses out.

    report = detect_photos(["shots/"], BoardSpec("chessboard", 9, 6, 0.025), progress=cb, cache_dir=dir)
    report.observations   # zhang_calib.core.types.Observations, views named by core.views.view_names
    report.photos         # [PhotoRecord(view_name, path, status, reason, image_size, points, ids), ...]

    report = detect_clip("shot.mp4", spec, every=1, max_frames=60)   # a video or image sequence
    report.observations   # the chosen frames, views named shot.mp4#0120

Never imports bpy. The Blender layer reads photos through ``read_image`` so that it applies the same
EXIF-orientation rule (image_io.py, docs/detection.md).
"""
from .batch import detect_photos, list_photos
from .cache import default_cache_dir
from .clip_source import ClipInfo, frame_view_name, is_clip_input, open_clip, sequence_pattern_of
from .errors import BoardNotFoundError, DetectionCancelledError, NoUsablePhotosError
from .image_io import UnreadableImageError, displayed_photo_path, exif_orientation, needs_reorientation, read_image
from .photo import detect_in_gray, detect_photo
from .report import DetectionReport

__all__ = [
    "detect_photos", "list_photos", "default_cache_dir", "BoardNotFoundError", "DetectionCancelledError",
    "NoUsablePhotosError", "UnreadableImageError", "displayed_photo_path", "exif_orientation", "needs_reorientation", "read_image",
    "detect_in_gray", "detect_photo", "DetectionReport",
    "ClipInfo", "frame_view_name", "is_clip_input", "open_clip", "sequence_pattern_of", "ClipDetectionReport",
    "detect_clip",
]


def __getattr__(name: str):
    """The clip readers' names, imported when first asked for: a calibration from photos never needs
    detect/video.py (frame choice, tracking)."""
    if name in ("ClipDetectionReport", "detect_clip"):
        from . import video

        return getattr(video, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
