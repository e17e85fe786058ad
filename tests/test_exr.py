"""Our EXR writer (exchange/exr.py) read back by OpenEXR's own decoder, the one inside OpenCV: every
float32 bit for bit, in every shape, and smaller than the raw floats."""
import os

import numpy as np
import pytest

from zhang_calib.core.errors import InputError
from zhang_calib.core.files import PARTIAL_MARK
from zhang_calib.exchange.exr import ZIP_LINES, read_exr, write_exr

os.environ.setdefault("OPENCV_IO_ENABLE_OPENEXR", "1")
import cv2  # noqa: E402


@pytest.mark.parametrize("shape", [(1, 1, 3), (5, 7, 4), (ZIP_LINES, 3, 4), (ZIP_LINES + 1, 9, 3), (100, 37, 4)])
def test_every_float_comes_back_bit_for_bit_through_openexr(tmp_path, shape):
    rng = np.random.default_rng(shape[0] * 100 + shape[1])
    image = rng.normal(size=shape).astype(np.float32)
    image.flat[:4] = [np.inf, -np.inf, -0.0, 1e-42]  # a denormal too
    write_exr(tmp_path / "a.exr", image)
    raw = cv2.imread(str(tmp_path / "a.exr"), cv2.IMREAD_UNCHANGED)  # OpenCV's OpenEXR, BGR(A)
    rgb = raw[..., [2, 1, 0, 3]] if shape[2] == 4 else raw[..., ::-1]
    assert rgb.dtype == np.float32 and rgb.shape == shape
    assert np.array_equal(rgb.view(np.uint32), image.view(np.uint32))
    assert np.array_equal(read_exr(tmp_path / "a.exr").view(np.uint32), image.view(np.uint32))


def test_an_st_map_compresses_and_reads_as_opencvs_own_exr_does(tmp_path):
    from test_exchange_fidelity import lens
    from zhang_calib.core.tools.stmap import build_stmap

    rgba = build_stmap(lens(), "redistort").rgba()
    write_exr(tmp_path / "ours.exr", rgba)
    assert cv2.imwrite(str(tmp_path / "opencv.exr"), rgba[..., [2, 1, 0, 3]],
                       [cv2.IMWRITE_EXR_TYPE, cv2.IMWRITE_EXR_TYPE_FLOAT])
    assert np.array_equal(read_exr(tmp_path / "ours.exr"), read_exr(tmp_path / "opencv.exr"))
    assert (tmp_path / "ours.exr").stat().st_size < 0.5 * rgba.nbytes  # lossless ZIP: a smooth map halves


def test_refusals_leave_nothing(tmp_path):
    with pytest.raises(InputError, match="give a file name ending in .exr"):
        write_exr(tmp_path / "a.png", np.zeros((2, 2, 4)))
    with pytest.raises(InputError, match=r"must be \(H, W, 3\) or \(H, W, 4\), not \(2, 2\)"):
        write_exr(tmp_path / "a.exr", np.zeros((2, 2)))
    with pytest.raises(InputError, match="the folder .* does not exist"):
        write_exr(tmp_path / "missing" / "a.exr", np.zeros((2, 2, 4)))
    assert [p.name for p in tmp_path.iterdir() if PARTIAL_MARK in p.name] == []
