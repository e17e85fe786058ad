"""Printable pattern sheets: physical size, pitch, DPI, refusal, and the board.json round trip to detection."""
import json
import re
import xml.etree.ElementTree as ET

import cv2
import numpy as np
import pytest

from zhang_calib.cli import main
from zhang_calib.core.errors import InputError
from zhang_calib.core.patterns import BoardSpec, load_board_json
from zhang_calib.detect import detect_photos
from zhang_calib.detect.charuco import make_board
from zhang_calib.targets import PatternTooLargeError, layout_sheet, render_pattern, write_pattern
from zhang_calib.targets.raster import png_dpi

SVG = "{http://www.w3.org/2000/svg}"


def test_svg_physical_size_and_square_pitch(tmp_path):
    spec = BoardSpec("chessboard", 9, 6, "25mm")
    sheet_path, json_path = write_pattern(spec, tmp_path / "board.svg", paper="A4")
    root = ET.parse(sheet_path).getroot()
    assert (root.get("width"), root.get("height")) == ("297mm", "210mm")  # A4, turned to landscape to fit
    assert root.get("viewBox") == "0 0 297 210"  # one unit = one millimetre
    squares = [r for r in root.iter(SVG + "rect") if r.get("width") == "25" and r.get("height") == "25"]
    assert len(squares) == 35  # (9+1) x (6+1) = 70 squares, half of them black
    xs = sorted({float(r.get("x")) for r in squares})
    ys = sorted({float(r.get("y")) for r in squares})
    assert np.allclose(np.diff(xs), 25) and len(xs) == 10 and np.allclose(np.diff(ys), 25) and len(ys) == 7
    text = " ".join(t.text for t in root.iter(SVG + "text"))
    assert "chessboard 9 x 6 inner corners, square 25 mm" in text and "--cols 9 --rows 6 --square 25mm" in text
    bar = [r for r in root.iter(SVG + "rect") if r.get("width") == "100"]
    assert len(bar) == 1  # the 100 mm scale bar
    assert load_board_json(json_path) == spec


def test_charuco_sheet_matches_opencv_board():
    """Our area-exact raster of a ChArUco board equals OpenCV's generateImage, marker bit for bit."""
    spec = BoardSpec("charuco", 5, 7, "30mm", "24mm", "DICT_4X4_50")
    ours, px_per_m, origin = render_pattern(spec, 60, margin_squares=0)
    theirs = make_board(spec).generateImage((300, 420), marginSize=0, borderBits=1)
    assert ours.shape == theirs.shape and origin == (0.0, 0.0)
    assert np.mean(ours != theirs) < 1e-3


def test_png_has_its_dpi_and_is_detected_with_its_own_board_json(tmp_path):
    """Print-ready PNG of a ChArUco board, read back by detection with the settings from board.json."""
    spec = BoardSpec("charuco", 6, 5, "30mm", "22mm", "DICT_5X5_100")
    png, board_json = write_pattern(spec, tmp_path / "charuco.png", paper="A4", dpi=150)
    assert png_dpi(png.read_bytes()) == pytest.approx(150, abs=0.02)  # PNG stores whole px per metre
    image = cv2.imread(str(png), cv2.IMREAD_GRAYSCALE)
    sheet = layout_sheet(spec, "A4")
    assert image.shape == (round(sheet.height / 25.4 * 150), round(sheet.width / 25.4 * 150))
    assert {sheet.width, sheet.height} == {210, 297}
    report = detect_photos([png], load_board_json(board_json), workers=1)
    view = report.observations.views[0]
    assert len(view.point_ids) == spec.point_count
    # Where the sheet says the corners are: board origin + object points, in px at 150 dpi.
    truth = (np.asarray(sheet.board_origin) + spec.object_points()[view.point_ids] * 1000) * 150 / 25.4 - 0.5
    assert np.abs(view.image_points - truth).max() < 0.1


@pytest.mark.parametrize("spec", [BoardSpec("chessboard", 9, 6, "20mm"), BoardSpec("acircles", 4, 11, "12mm")])
def test_rendered_sheet_detected_at_printed_positions(spec, tmp_path):
    png, board_json = write_pattern(spec, tmp_path / "sheet.png", paper="A4", dpi=200)
    view = detect_photos([png], load_board_json(board_json), workers=1).observations.views[0]
    sheet = layout_sheet(spec, "A4")
    truth = (np.asarray(sheet.board_origin) + spec.object_points() * 1000 + (
        spec.square * 1000 if spec.type != "charuco" else 0)) * 200 / 25.4 - 0.5
    assert np.abs(view.image_points - truth[view.point_ids]).max() < 0.15


def test_pdf_page_is_the_paper(tmp_path):
    pdf, _ = write_pattern(BoardSpec("acircles", 4, 11, "15mm"), tmp_path / "a.pdf", paper="Letter")
    data = pdf.read_bytes()
    assert data.startswith(b"%PDF-1.4") and data.rstrip().endswith(b"%%EOF")
    box = [float(v) for v in re.search(rb"/MediaBox \[([^\]]+)\]", data).group(1).split()]
    assert box[2] == pytest.approx(215.9 * 72 / 25.4, abs=0.01) and box[3] == pytest.approx(279.4 * 72 / 25.4, abs=0.01)
    assert b"asymmetric circles 4 x 11" in data
    xref = int(data.rsplit(b"startxref", 1)[1].split()[0])
    assert data[xref:xref + 4] == b"xref"  # the cross-reference table is where the trailer says


def test_too_large_is_refused_with_the_largest_square(tmp_path):
    with pytest.raises(PatternTooLargeError, match=r"the largest square that fits is 26\.0 mm"):
        write_pattern(BoardSpec("chessboard", 9, 6, "40mm"), tmp_path / "big.svg", paper="A4")
    assert not list(tmp_path.iterdir())  # nothing half-written
    # And that square does fit.
    write_pattern(BoardSpec("chessboard", 9, 6, "26mm"), tmp_path / "ok.svg", paper="A4")


def test_existing_files_are_not_overwritten(tmp_path):
    write_pattern(BoardSpec("circles", 5, 4, "20mm"), tmp_path / "c.svg")
    # Our own sheet of the same board is replaced (it carries our mark) ...
    write_pattern(BoardSpec("circles", 5, 4, "20mm"), tmp_path / "c.svg")
    # ... a file of someone else's is not, without --force.
    (tmp_path / "d.svg").write_text("<svg>a drawing of the user's</svg>")
    with pytest.raises(InputError, match=r"d.svg holds an SVG image and zhang_calib did not write it; pass --force "
                                         r"to replace it, or choose another name"):
        write_pattern(BoardSpec("circles", 5, 4, "20mm"), tmp_path / "d.svg")
    assert (tmp_path / "d.svg").read_text() == "<svg>a drawing of the user's</svg>" and not (tmp_path / "d.json").exists()
    write_pattern(BoardSpec("circles", 5, 4, "20mm"), tmp_path / "d.svg", overwrite=True)
    # The PNG and PDF of the same board share its board.json (c.json): an identical one is no conflict ...
    write_pattern(BoardSpec("circles", 5, 4, "20mm"), tmp_path / "c.png")
    write_pattern(BoardSpec("circles", 5, 4, "20mm"), tmp_path / "c.pdf")
    # ... but a board.json of another board is: it may describe a sheet printed already.
    with pytest.raises(InputError, match=r"c.json describes another board \(circles 5 x 4, spacing 20 mm\), maybe one printed "
                                         r"already; pass --force to replace it"):
        write_pattern(BoardSpec("circles", 6, 4, "20mm"), tmp_path / "c.png")
    assert json.loads((tmp_path / "c.json").read_text())["cols"] == 5
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.json", "c.pdf", "c.png", "c.svg", "d.json", "d.svg"]


def test_pattern_cli(tmp_path, capsys):
    out = tmp_path / "board.svg"
    assert main(["pattern", "chessboard", "--cols", "9", "--rows", "6", "--square", "25mm", "--paper", "A4",
                 "-o", str(out)]) == 0
    assert json.loads((tmp_path / "board.json").read_text())["cols"] == 9
    assert main(["pattern", "charuco", "--squares-x", "5", "--squares-y", "7", "--square", "30mm", "--marker",
                 "22mm", "--dictionary", "DICT_5X5_100", "-o", str(tmp_path / "ch.pdf")]) == 0
    assert main(["pattern", "acircles", "--cols", "4", "--rows", "11", "--square", "80mm", "-o",
                 str(tmp_path / "ac.png")]) == 2
    assert "the largest square that fits is" in capsys.readouterr().err
