"""32-bit float EXR files for ST maps: written here in chunks, read through OpenCV.

The writer is OpenEXR's scanline file written directly (the layout of OpenEXR's "Technical
Introduction" and file-layout documents): a header (channels, ZIP compression, data and display
windows, line order, pixel aspect, screen window), a table of chunk offsets, then the image in chunks
of 16 scanlines, each chunk's channels stored one scanline at a time in name order (A, B, G, R) as
little-endian float32 and compressed the way OpenEXR's ZIP compression does it: the bytes split into
even and odd halves, each byte replaced by its difference from the one before (plus 128), then zlib.
ZIP is lossless, so every float32 comes back bit for bit (tests/test_exr.py reads our files with
OpenCV's OpenEXR and Blender's).

Writing it here rather than through cv2.imwrite does three things for a 12-megapixel map: the chunks
compress on every core at once (zlib releases the GIL), the compression level is chosen for speed, and
the write can stop between any two chunks, so Ctrl-C ends a long write within a fraction of a second
(cv2.imwrite holds Python until it returns, several seconds at that size). Channels are given and
returned in RGBA order.

OpenCV reads EXR only when OPENCV_IO_ENABLE_OPENEXR is set before its codecs first run, so this module
sets it (unless the user chose a value) before `read_exr` imports cv2.
"""
from __future__ import annotations

import os
import struct
import zlib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

os.environ.setdefault("OPENCV_IO_ENABLE_OPENEXR", "1")

from ..core.errors import InputError  # noqa: E402
from ..core.files import atomic_path  # noqa: E402

#: Scanlines per chunk of OpenEXR's ZIP compression.
ZIP_LINES = 16
#: zlib's level for the chunks: 1 compresses an ST map almost as well as 6, several times faster.
ZLIB_LEVEL = 1
_MAGIC = 20000630
_FLOAT = 2
_ZIP = 3


def _attribute(name: str, kind: str, value: bytes) -> bytes:
    return name.encode() + b"\0" + kind.encode() + b"\0" + struct.pack("<i", len(value)) + value


def _header(width: int, height: int, channels: list[str]) -> bytes:
    chlist = b"".join(c.encode() + b"\0" + struct.pack("<iB3xii", _FLOAT, 0, 1, 1) for c in channels) + b"\0"
    window = struct.pack("<iiii", 0, 0, width - 1, height - 1)
    return (struct.pack("<ii", _MAGIC, 2)
            + _attribute("channels", "chlist", chlist)
            + _attribute("compression", "compression", bytes([_ZIP]))
            + _attribute("dataWindow", "box2i", window)
            + _attribute("displayWindow", "box2i", window)
            + _attribute("lineOrder", "lineOrder", b"\0")
            + _attribute("pixelAspectRatio", "float", struct.pack("<f", 1.0))
            + _attribute("screenWindowCenter", "v2f", struct.pack("<ff", 0.0, 0.0))
            + _attribute("screenWindowWidth", "float", struct.pack("<f", 1.0))
            + b"\0")


def _zip_chunk(block: np.ndarray, order: list[int], y: int) -> bytes:
    """One chunk: (n, W, C) float32 rows as OpenEXR stores them, ZIP-compressed (raw if that is smaller)."""
    raw = np.ascontiguousarray(block[..., order].transpose(0, 2, 1), dtype="<f4").view(np.uint8).ravel()
    split = np.concatenate([raw[0::2], raw[1::2]])
    predicted = np.empty_like(split)
    predicted[0] = split[0]
    np.subtract(split[1:], split[:-1], out=predicted[1:])
    predicted[1:] += 128  # uint8 arithmetic wraps: (d + 128) mod 256, OpenEXR's predictor
    packed = zlib.compress(predicted.tobytes(), ZLIB_LEVEL)
    data = packed if len(packed) < len(raw) else raw.tobytes()
    return struct.pack("<ii", y, len(data)) + data


def write_exr(path: str | os.PathLike, image: np.ndarray) -> None:
    """Write a float image as a 32-bit float, ZIP-compressed EXR, atomically (a failed or interrupted
    write leaves no half file).

    Args:
        path: the target, ending in .exr.
        image: (H, W, 3) RGB or (H, W, 4) RGBA; stored as float32. Row 0 is the top row.
    Raises:
        InputError: a bad shape or suffix; the folder cannot be written.
    """
    path = Path(path)
    if path.suffix.lower() != ".exr":
        raise InputError(f"{path}: an ST map is written as OpenEXR; give a file name ending in .exr")
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] not in (3, 4) or 0 in image.shape:
        raise InputError(f"an EXR image must be (H, W, 3) or (H, W, 4), not {image.shape}")
    height, width, count = image.shape
    names = ["R", "G", "B", "A"][:count]
    channels = sorted(names)  # OpenEXR stores channels in name order
    order = [names.index(c) for c in channels]
    header = _header(width, height, channels)
    starts = range(0, height, ZIP_LINES)
    workers = max(1, min(8, os.cpu_count() or 1))
    with atomic_path(path) as tmp, open(tmp, "wb") as out:
        out.write(header)
        table_at = out.tell()
        out.write(bytes(8 * len(starts)))  # the offset table, filled in at the end
        offsets = []
        pool = ThreadPoolExecutor(max_workers=workers)
        try:
            pending = []
            for y in starts:
                pending.append(pool.submit(_zip_chunk, image[y:y + ZIP_LINES], order, y))
                if len(pending) >= 2 * workers:  # a bounded window: memory stays a few chunks
                    offsets.append(out.tell())
                    out.write(pending.pop(0).result())
            for future in pending:
                offsets.append(out.tell())
                out.write(future.result())
        finally:
            # On Ctrl-C (raised here, between chunks) the queued chunks are dropped at once.
            pool.shutdown(wait=True, cancel_futures=True)
        out.seek(table_at)
        out.write(struct.pack(f"<{len(offsets)}Q", *offsets))


def read_exr(path: str | os.PathLike) -> np.ndarray:
    """Read an EXR file as float32, (H, W, C) in RGB(A) order, row 0 the top row.

    Raises:
        InputError: the file is missing or not an image OpenCV can read.
    """
    import cv2  # here: writing needs no OpenCV

    path = Path(path)
    if not path.is_file():
        raise InputError(f"cannot read {path}: no such file")
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise InputError(f"{path} is not an EXR image OpenCV can read (is OPENCV_IO_ENABLE_OPENEXR=1?)")
    image = image.astype(np.float32, copy=False)
    if image.ndim == 2:
        return image[..., None]
    if image.shape[2] == 4:
        return image[..., [2, 1, 0, 3]]
    return image[..., ::-1]
