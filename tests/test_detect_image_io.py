"""Reading photos as users see them: EXIF orientation, formats, depths, odd paths (detect/image_io.py)."""
import struct

import cv2
import numpy as np
import pytest

from zhang_calib.detect.image_io import (UnreadableImageError, decode_image, displayed_photo_path, exif_orientation,
                                         read_image, to_gray8)


def jpeg_with_orientation(jpeg: bytes, orientation: int) -> bytes:
    """A JPEG with an APP1 Exif block holding only IFD0's Orientation tag (what phones write)."""
    entry = struct.pack("<HHIHH", 0x0112, 3, 1, orientation, 0)
    tiff = b"II*\x00" + struct.pack("<I", 8) + struct.pack("<H", 1) + entry + struct.pack("<I", 0)
    body = b"Exif\x00\x00" + tiff
    return jpeg[:2] + b"\xff\xe1" + struct.pack(">H", len(body) + 2) + body + jpeg[2:]


@pytest.fixture(scope="module")
def blocky_jpeg():
    """A 100 x 60 picture of 10 px blocks (JPEG-safe), with no two blocks alike in any orientation."""
    blocks = np.random.default_rng(3).integers(0, 256, (6, 10, 3), np.uint8)
    image = cv2.resize(blocks, (100, 60), interpolation=cv2.INTER_NEAREST)
    ok, encoded = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, 100])
    return encoded.tobytes()


@pytest.mark.parametrize("orientation", range(1, 9))
def test_orientation_matches_opencv(blocky_jpeg, orientation):
    """Our reader applies each of the 8 EXIF orientations exactly as OpenCV's own imdecode does."""
    data = jpeg_with_orientation(blocky_jpeg, orientation)
    assert exif_orientation(data) == orientation
    reference = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    ours = decode_image(data)
    assert ours.shape == reference.shape
    assert np.array_equal(ours, reference)
    assert ours.shape[:2] == ((60, 100) if orientation <= 4 else (100, 60))


def test_rotate_90_is_the_picture_users_see(blocky_jpeg):
    """Stored sideways + "rotate 90 CW" (6) must give back the upright picture."""
    upright = cv2.imdecode(np.frombuffer(blocky_jpeg, np.uint8), cv2.IMREAD_COLOR)
    stored = cv2.rotate(upright, cv2.ROTATE_90_COUNTERCLOCKWISE)
    ok, encoded = cv2.imencode(".jpg", stored, [cv2.IMWRITE_JPEG_QUALITY, 100])
    shown = decode_image(jpeg_with_orientation(encoded.tobytes(), 6))
    assert shown.shape == upright.shape
    error = np.abs(shown.astype(int) - upright).mean()  # JPEG recompression only (about 4 levels)
    turned_wrong = np.abs(shown.astype(int) - cv2.rotate(upright, cv2.ROTATE_180)).mean()
    assert error < 8 and turned_wrong > 5 * error


def test_upright_copy_for_blender(blocky_jpeg, tmp_path):
    plain = tmp_path / "plain.jpg"
    plain.write_bytes(blocky_jpeg)
    assert displayed_photo_path(plain, tmp_path / "up") == plain
    turned = tmp_path / "turned.jpg"
    turned.write_bytes(jpeg_with_orientation(blocky_jpeg, 8))
    copy = displayed_photo_path(turned, tmp_path / "up")
    assert copy != turned
    stored = cv2.imdecode(np.fromfile(str(copy), np.uint8), cv2.IMREAD_UNCHANGED)  # what an EXIF-blind loader sees
    assert np.array_equal(stored, read_image(turned))


def test_formats_depths_and_unicode_paths(tmp_path):
    gray16 = (np.arange(40 * 50, dtype=np.uint32).reshape(40, 50) * 20 + 1000).astype(np.uint16)
    colour = np.dstack([np.full((40, 50), v, np.uint8) for v in (10, 120, 250)])
    folder = tmp_path / "Fotos mit Umlaut äöü 写真"
    folder.mkdir()
    cases = {"sixteen.png": gray16, "sixteen.tif": gray16, "colour.png": colour, "colour.tiff": colour,
             "colour.jpg": colour}
    for name, image in cases.items():
        ok, encoded = cv2.imencode("." + name.split(".")[1], image)
        encoded.tofile(str(folder / name))
    for name, image in cases.items():
        read = read_image(folder / name)
        assert read.shape == image.shape and read.dtype == image.dtype, name
        gray = to_gray8(read)
        assert gray.dtype == np.uint8 and gray.shape == (40, 50)
    stretched = to_gray8(read_image(folder / "sixteen.png"))
    assert stretched.min() == 0 and stretched.max() == 255  # 16-bit is stretched over its own range


def test_unreadable_files_say_so(tmp_path):
    (tmp_path / "notes.txt").write_text("not a photo")
    (tmp_path / "empty.jpg").write_bytes(b"")
    with pytest.raises(UnreadableImageError, match="notes.txt is not an image"):
        read_image(tmp_path / "notes.txt")
    with pytest.raises(UnreadableImageError, match="empty.jpg is empty"):
        read_image(tmp_path / "empty.jpg")
    with pytest.raises(UnreadableImageError, match="cannot read missing.jpg"):
        read_image(tmp_path / "missing.jpg")
