"""Reading photos the way users see them: the one EXIF-orientation rule of the project.

**The rule** (docs/detection.md): a photo is always used *as displayed*, that is with its EXIF
orientation tag applied. A phone photo stored sideways with "rotate 90 CW" in its EXIF is detected, and
its image size reported, as the upright picture. Pixel coordinates in the observations are coordinates
in that upright picture.

OpenCV's ``imread``/``imdecode`` apply the tag on their own for some formats and Blender's image loader
never does, so we decode with ``IMREAD_IGNORE_ORIENTATION`` and apply the tag here, ourselves, from our
own EXIF reader: one implementation for detection and for Blender. The Blender layer calls
``read_image`` (or ``exif_orientation``/``needs_reorientation``) and loads those pixels, so the
background plate it shows is the picture the points were measured in.

Files are read with ``np.fromfile`` + ``cv2.imdecode``, never ``cv2.imread``, which fails on Windows on
paths with non-ASCII characters.
"""
from __future__ import annotations

import os
import struct
from pathlib import Path

import cv2
import numpy as np

from ..core.errors import InputError
from ..core.files import atomic_path

#: EXIF orientation value -> what it means, for messages and docs.
ORIENTATIONS = {
    1: "upright",
    2: "mirrored left-right",
    3: "rotated 180",
    4: "mirrored top-bottom",
    5: "transposed",
    6: "rotated 90 clockwise to display",
    7: "transversed",
    8: "rotated 90 counter-clockwise to display",
}

_DECODE_FLAGS = cv2.IMREAD_ANYDEPTH | cv2.IMREAD_ANYCOLOR | cv2.IMREAD_IGNORE_ORIENTATION


class UnreadableImageError(InputError):
    """A file that is not an image we can decode (corrupt, truncated, not an image at all)."""


def _orientation_from_tiff(tiff: bytes) -> int:
    """The Orientation tag (0x0112) of IFD0 in a TIFF structure (an EXIF block is one), or 1."""
    if len(tiff) < 8 or tiff[:2] not in (b"II", b"MM"):
        return 1
    order = "<" if tiff[:2] == b"II" else ">"
    if struct.unpack(order + "H", tiff[2:4])[0] != 42:
        return 1
    ifd = struct.unpack(order + "I", tiff[4:8])[0]
    if ifd + 2 > len(tiff):
        return 1
    count = struct.unpack(order + "H", tiff[ifd:ifd + 2])[0]
    for i in range(count):
        entry = ifd + 2 + 12 * i
        if entry + 12 > len(tiff):
            break
        tag, kind = struct.unpack(order + "HH", tiff[entry:entry + 4])
        if tag == 0x0112 and kind == 3:  # SHORT, stored in the first 2 bytes of the value field
            value = struct.unpack(order + "H", tiff[entry + 8:entry + 10])[0]
            return value if value in ORIENTATIONS else 1
    return 1


def _exif_from_jpeg(data: bytes) -> bytes | None:
    pos = 2
    while pos + 4 <= len(data) and data[pos] == 0xFF:
        marker = data[pos + 1]
        if marker in (0xD9, 0xDA):  # end of image, start of scan: no metadata after this
            break
        length = struct.unpack(">H", data[pos + 2:pos + 4])[0]
        body = data[pos + 4:pos + 2 + length]
        if marker == 0xE1 and body[:6] == b"Exif\x00\x00":
            return body[6:]
        pos += 2 + length
    return None


def _exif_from_png(data: bytes) -> bytes | None:
    pos = 8
    while pos + 8 <= len(data):
        length = struct.unpack(">I", data[pos:pos + 4])[0]
        kind = data[pos + 4:pos + 8]
        if kind == b"eXIf":
            return data[pos + 8:pos + 8 + length]
        if kind in (b"IDAT", b"IEND"):
            break
        pos += 12 + length
    return None


def exif_tiff(data: bytes) -> bytes | None:
    """The EXIF block (a TIFF structure) of an encoded JPEG, PNG or TIFF file's bytes, or None."""
    try:
        if data[:2] == b"\xff\xd8":
            return _exif_from_jpeg(data)
        if data[:8] == b"\x89PNG\r\n\x1a\n":
            return _exif_from_png(data)
    except struct.error:  # truncated metadata: no EXIF
        return None
    return data if data[:4] in (b"II*\x00", b"MM\x00*") else None


def exif_orientation(data: bytes) -> int:
    """The EXIF orientation (1..8) of an encoded JPEG, PNG or TIFF file's bytes; 1 when there is none."""
    try:
        return _orientation_from_tiff(exif_tiff(data) or b"")
    except struct.error:  # truncated metadata: treat as upright, the decoder will judge the pixels
        return 1


def apply_orientation(image: np.ndarray, orientation: int) -> np.ndarray:
    """Turn stored pixels (H, W[, C]) into the displayed picture for an EXIF orientation 1..8."""
    if orientation == 2:
        return image[:, ::-1].copy()
    if orientation == 3:
        return image[::-1, ::-1].copy()
    if orientation == 4:
        return image[::-1].copy()
    if orientation == 5:
        return np.ascontiguousarray(np.swapaxes(image, 0, 1))
    if orientation == 6:
        return np.ascontiguousarray(np.swapaxes(image, 0, 1)[:, ::-1])
    if orientation == 7:
        return np.ascontiguousarray(np.swapaxes(image, 0, 1)[::-1, ::-1])
    if orientation == 8:
        return np.ascontiguousarray(np.swapaxes(image, 0, 1)[::-1])
    return image


def read_bytes(path: str | os.PathLike) -> bytes:
    """A file's bytes through numpy (works with any path on every OS). Raises UnreadableImageError."""
    try:
        return np.fromfile(str(path), dtype=np.uint8).tobytes()
    except OSError as error:
        raise UnreadableImageError(f"cannot read {Path(path).name}: {error.strerror or error}") from None


def decode_image(data: bytes, name: str = "the image") -> np.ndarray:
    """Encoded bytes to the displayed picture: (H, W) or (H, W, 3|4) BGR[A], uint8 or uint16.

    Raises:
        UnreadableImageError: empty, corrupt or not an image.
    """
    if not data:
        raise UnreadableImageError(f"{name} is empty")
    image = cv2.imdecode(np.frombuffer(data, np.uint8), _DECODE_FLAGS)
    if image is None or image.size == 0:
        raise UnreadableImageError(f"{name} is not an image OpenCV can decode (corrupt, or another format)")
    return apply_orientation(image, exif_orientation(data))


def read_image(path: str | os.PathLike) -> np.ndarray:
    """A photo as users see it (EXIF orientation applied): (H, W) or (H, W, 3|4), BGR[A], 8 or 16 bits."""
    return decode_image(read_bytes(path), Path(path).name)


_JPEG_FRAMES = {0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF}


def _stored_size(data: bytes) -> tuple[int, int] | None:
    """(width, height) of the stored pixels from a JPEG's frame header or a PNG's IHDR, or None."""
    if data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR":
        return struct.unpack(">II", data[16:24])
    if data[:2] != b"\xff\xd8":
        return None
    pos = 2
    while pos + 4 <= len(data) and data[pos] == 0xFF:
        kind = data[pos + 1]
        if kind == 0xFF:  # fill byte
            pos += 1
            continue
        if kind in (0x01, *range(0xD0, 0xD8)):  # markers without a length
            pos += 2
            continue
        if kind == 0xDA:  # the scan starts: no frame header before it
            return None
        length = struct.unpack(">H", data[pos + 2:pos + 4])[0]
        if kind in _JPEG_FRAMES and pos + 9 <= len(data):
            height, width = struct.unpack(">HH", data[pos + 5:pos + 9])
            return width, height
        pos += 2 + length
    return None


def displayed_size(path: str | os.PathLike) -> tuple[int, int]:
    """(width, height) of a photo as displayed (EXIF orientation applied), from its header where it
    is a JPEG or PNG (a 24-megapixel photo is not decoded for it), else from its pixels.

    Raises:
        UnreadableImageError: the file cannot be read or decoded.
    """
    data = read_bytes(path)
    try:
        size = _stored_size(data)
    except struct.error:  # a truncated header: the decoder will judge
        size = None
    if size is None:
        picture = decode_image(data, Path(path).name)
        return picture.shape[1], picture.shape[0]
    return (size[1], size[0]) if exif_orientation(data) in (5, 6, 7, 8) else size


def needs_reorientation(path: str | os.PathLike) -> bool:
    """True when the stored pixels differ from the displayed picture (EXIF orientation other than 1).

    Blender's loader shows stored pixels; the Blender layer uses this to decide whether to load
    ``read_image``'s pixels instead of the file.
    """
    return exif_orientation(read_bytes(path)) != 1


def to_gray8(image: np.ndarray) -> np.ndarray:
    """Any decoded picture to (H, W) uint8 grey for the detectors.

    Colour is averaged with OpenCV's BGR weights; alpha is dropped. 16-bit and float pictures are
    stretched over their own range, so a dark 12-bit raw export still gives the detectors contrast.
    """
    if image.ndim == 3:
        if image.shape[2] == 4:
            image = cv2.cvtColor(image, cv2.COLOR_BGRA2GRAY)
        elif image.shape[2] == 3:
            image = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        else:
            image = image[:, :, 0]
    if image.dtype == np.uint8:
        return image
    values = image.astype(np.float32)
    lo, hi = float(np.nanmin(values)), float(np.nanmax(values))
    if not np.isfinite(hi - lo) or hi <= lo:
        return np.zeros(image.shape[:2], np.uint8)
    return np.clip((values - lo) * (255.0 / (hi - lo)) + 0.5, 0, 255).astype(np.uint8)


def displayed_photo_path(path: str | os.PathLike, out_dir: str | os.PathLike) -> Path:
    """A file whose *stored* pixels are the displayed picture, for loaders that ignore EXIF (Blender's).

    Returns ``path`` itself when its orientation is 1 (nothing to do); otherwise writes (once) an
    upright PNG copy in ``out_dir``, named by the photo's name and a hash of its bytes, and returns it.
    """
    path = Path(path)
    data = read_bytes(path)
    if exif_orientation(data) == 1:
        return path
    import hashlib

    digest = hashlib.sha256(data).hexdigest()[:16]
    target = Path(out_dir) / f"{path.stem}.upright-{digest}.png"
    if not target.exists():
        target.parent.mkdir(parents=True, exist_ok=True)
        ok, encoded = cv2.imencode(".png", decode_image(data, path.name))
        if not ok:
            raise UnreadableImageError(f"cannot write an upright copy of {path.name}")
        with atomic_path(target) as tmp:
            encoded.tofile(str(tmp))
    return target
