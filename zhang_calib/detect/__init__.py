"""Pattern detection on photos (OpenCV): folders of photos in, ``Observations`` and per-photo statuses out.

    report = detect_photos(["shots/"], BoardSpec("chessboard", 9, 6, 0.025), progress=cb, cache_dir=dir)
    report.observations   # zhang_calib.core.types.Observations, views named by core.views.view_names
    report.photos         # [PhotoRecord(view_name, path, status, reason, image_size, points, ids), ...]

Never imports bpy. The Blender layer reads photos through ``read_image`` so that it applies the same
EXIF-orientation rule (image_io.py, docs/detection.md).
"""
from .batch import detect_photos, list_photos
from .cache import default_cache_dir
from .errors import BoardNotFoundError, DetectionCancelledError, NoUsablePhotosError
from .image_io import UnreadableImageError, displayed_photo_path, exif_orientation, needs_reorientation, read_image
from .photo import detect_in_gray, detect_photo
from .report import DetectionReport

__all__ = [
    "detect_photos", "list_photos", "default_cache_dir", "BoardNotFoundError", "DetectionCancelledError",
    "NoUsablePhotosError", "UnreadableImageError", "displayed_photo_path", "exif_orientation", "needs_reorientation", "read_image",
    "detect_in_gray", "detect_photo", "DetectionReport",
]
