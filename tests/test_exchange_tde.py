"""3DEqualizer lens files, checked against an independent implementation of LDPK's formulas.

The independent side reads only the file's numbers and follows LDPK as published: pixel -> unit
coordinates (y up) -> diagonally normalised (map_unit_to_dn, with filmback and lens centre offset) ->
the model's undistortion -> back (map_dn_to_unit) -> pixel. Our lens's ideal pixel comes from OpenCV.
"""
import math

import numpy as np
import pytest

from test_exchange_fidelity import K, SIZE, every_pixel, lens, opencv_ideal
from zhang_calib.core.errors import InputError
from zhang_calib.exchange.fidelity import convert
from zhang_calib.exchange.load import load_any
from zhang_calib.exchange.tde import parse_tde_lens, read_tde_lens, tde_lens_text, write_tde_lens


def read_file(text):
    lines = text.splitlines()
    camera = [float(x) for x in lines[1].split()]
    params = dict(zip(lines[4::2], (float(v) for v in lines[5::2])))
    return lines[3], camera, params


def ldpk_undistort(text, pixels, size):
    """LDPK undistort of our pixels (integer centres, y down), from the file's numbers only."""
    model, (w_fb, h_fb, focal, _aspect, lco_x, lco_y, _pa), p = read_file(text)
    w, h = size
    r_fb = math.sqrt(w_fb**2 + h_fb**2) / 2
    x_unit = (pixels[:, 0] + 0.5) / w
    y_unit = 1 - (pixels[:, 1] + 0.5) / h
    x = ((x_unit - 0.5) * w_fb - lco_x) / r_fb
    y = ((y_unit - 0.5) * h_fb - lco_y) / r_fb
    if model == "3DE4 Radial - Standard, Degree 4":
        c2, u1, v1 = p["Distortion - Degree 2"], p["U - Degree 2"], p["V - Degree 2"]
        c4, u3, v3 = p["Quartic Distortion - Degree 4"], p["U - Degree 4"], p["V - Degree 4"]
        x2, y2, xy = x * x, y * y, x * y
        r2 = x2 + y2
        r4 = r2 * r2
        xu = x * (1 + c2 * r2 + c4 * r4) + (r2 + 2 * x2) * (u1 + u3 * r2) + 2 * xy * (v1 + v3 * r2)
        yu = y * (1 + c2 * r2 + c4 * r4) + (r2 + 2 * y2) * (v1 + v3 * r2) + 2 * xy * (u1 + u3 * r2)
    else:
        ld, sq, cx, cy, qu = (p[n] for n in ("Distortion", "Anamorphic Squeeze", "Curvature X", "Curvature Y",
                                             "Quartic Distortion"))
        x2, y2 = x * x, y * y
        xu = x * (1 + ld / sq * x2 + (ld + cx) / sq * y2 + qu / sq * x2 * x2 + 2 * qu / sq * x2 * y2 + qu / sq * y2 * y2)
        yu = y * (1 + (ld + cy) * x2 + ld * y2 + qu * x2 * x2 + 2 * qu * x2 * y2 + qu * y2 * y2)
    x_unit = (xu * r_fb + w_fb / 2 + lco_x) / w_fb
    y_unit = (yu * r_fb + h_fb / 2 + lco_y) / h_fb
    return np.column_stack([x_unit * w - 0.5, (1 - y_unit) * h - 0.5])


@pytest.mark.parametrize("fmt", ["3de-radial4", "3de-classic"])
def test_lens_file_undistorts_like_ldpk_and_the_reported_fidelity_matches(fmt):
    cal = lens()
    text, conversion = tde_lens_text(cal, fmt, fit_over="frame")
    pixels = every_pixel(SIZE)
    theirs = ldpk_undistort(text, pixels, SIZE)
    # Our reading of the model agrees with LDPK's to float precision ...
    from zhang_calib.core.lens.projection import normalised_from_pixels
    ours, _ = conversion.model.undistort(normalised_from_pixels(cal.K, pixels), conversion.values, conversion.scale)
    ours = ours * [cal.fx, cal.fy] + [cal.cx, cal.cy]
    assert np.abs(theirs - ours).max() < 1e-9
    # ... and the undistortion error the engine reports is what LDPK's formula measures on every pixel.
    errors = np.hypot(*(theirs - opencv_ideal(cal, pixels)).T)
    assert conversion.frame.undistort_max == pytest.approx(errors.max(), rel=0.01)
    assert conversion.frame.undistort_rms == pytest.approx(np.sqrt(np.mean(errors**2)), rel=0.01)


def test_filmback_focal_and_lens_centre_as_3de_defines_them():
    cal = lens()
    text, _ = tde_lens_text(cal, "3de-radial4", sensor_mm=24.0)
    name, (w_fb, h_fb, focal, aspect, lco_x, lco_y, pa), params = read_file(text)
    w, h = SIZE
    assert name == "3DE4 Radial - Standard, Degree 4"
    assert w_fb == 2.4 and pa == pytest.approx(K[1, 1] / K[0, 0], rel=1e-15)
    assert h_fb == pytest.approx(w_fb * h / (w * pa), rel=1e-15) and aspect == pytest.approx(w_fb / h_fb)
    assert focal == pytest.approx(K[0, 0] * w_fb / w, rel=1e-15)
    # The lens centre offset is the principal point's distance from the frame centre, y up, in cm.
    assert lco_x == pytest.approx(((K[0, 2] + 0.5) - w / 2) * w_fb / w, rel=1e-13)
    assert lco_y == pytest.approx((h / 2 - (K[1, 2] + 0.5)) * h_fb / h, rel=1e-13)
    assert params["Phi - Cylindric Direction"] == 0.0 and params["B - Cylindric Bending"] == 0.0


def test_read_back(tmp_path):
    cal = lens()
    write_tde_lens(cal, tmp_path / "lens.txt")
    back = load_any(tmp_path / "lens.txt")
    assert np.abs(back.K - cal.K).max() < 1e-9 and back.image_size == SIZE
    assert back.model == "brown" and "fitted with our brown model" in back.warnings[0]
    # Exact where the mapping is: a lens without distortion comes back without distortion.
    pinhole = lens("none", {})
    write_tde_lens(pinhole, tmp_path / "pinhole.txt", "3de-classic")
    again = read_tde_lens(tmp_path / "pinhole.txt")
    assert again.model == "none" and np.abs(again.K - pinhole.K).max() < 1e-9 and not again.warnings
    assert convert(pinhole, "3de-classic").badge == "exact"


def test_refusals(tmp_path):
    text, _ = tde_lens_text(lens(), "3de-radial4")
    with pytest.raises(InputError, match="uses 3DE's '3DE4 Radial - Beam Splitter' model; we read"):
        parse_tde_lens(text.replace("3DE4 Radial - Standard, Degree 4", "3DE4 Radial - Beam Splitter"))
    # An anamorphic lens file is read (docs/anamorphic.md), but only with the anamorphic model's parameters.
    relabelled = tmp_path / "relabelled.txt"
    relabelled.write_text(text.replace("3DE4 Radial - Standard, Degree 4", "3DE4 Anamorphic - Standard, Degree 4"))
    with pytest.raises(InputError, match=r"relabelled.txt lacks the parameter\(s\) Cx02 - Degree 2, "):
        read_tde_lens(relabelled)
    with pytest.raises(InputError, match="lacks the parameter"):
        parse_tde_lens("\n".join(text.splitlines()[:6]))
    bent = text.replace("B - Cylindric Bending\n0.0", "B - Cylindric Bending\n0.01")
    with pytest.raises(InputError, match="B - Cylindric Bending = 0.01"):
        parse_tde_lens(bent)
    with pytest.raises(InputError, match="does not say the image size"):
        parse_tde_lens(text.replace("zhang_calib 320x240", "my lens"))
    with pytest.raises(InputError, match="unknown 3DE lens format"):
        tde_lens_text(lens(), "3de-anamorphic")
    skewed = lens()
    skewed.K = skewed.K.copy()
    skewed.K[0, 1] = 1.0
    with pytest.raises(InputError, match="K has skew 1 px, which 3DEqualizer.s camera cannot show"):
        tde_lens_text(skewed)
    (tmp_path / "notes.txt").write_text("hello\n")
    with pytest.raises(InputError, match="cannot tell what this .txt is"):
        load_any(tmp_path / "notes.txt")
