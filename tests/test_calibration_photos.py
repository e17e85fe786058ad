"""A calibration made from photos records where each view's photo was, so a scene can be built from the
result alone; the field round-trips, is absent when unknown, and a malformed one is refused."""
import json
from pathlib import Path

import pytest

from zhang_calib.cli import main
from zhang_calib.core.errors import InputError
from zhang_calib.core.io import calibration_from_json, calibration_to_json, load_calibration

SAMPLES = Path(__file__).parent / "data" / "opencv-left"
BOARD = ["--pattern", "chessboard", "--cols", "9", "--rows", "6", "--square", "25mm"]


def test_calibrate_records_each_views_photo(tmp_path):
    out = tmp_path / "cal.json"
    photos = [SAMPLES / f"left0{i}.jpg" for i in (1, 2, 3, 4)]
    assert main(["calibrate", *map(str, photos), *BOARD, "--model", "radial2", "-o", str(out)]) == 0
    cal = load_calibration(out)
    assert cal.photos == {p.name: str(p.resolve()) for p in photos}
    again = calibration_from_json(json.loads(json.dumps(calibration_to_json(cal))))
    assert again.photos == cal.photos
    cal.photos = {}
    assert "photos" not in calibration_to_json(cal)  # unknown: absent, as in older files


def test_a_malformed_photos_field_is_refused(tmp_path):
    out = tmp_path / "cal.json"
    assert main(["calibrate", *(str(SAMPLES / f"left0{i}.jpg") for i in (1, 2, 3)), *BOARD, "--model", "radial2",
                 "-o", str(out)]) == 0
    data = json.loads(out.read_text())
    data["photos"] = ["left01.jpg"]
    with pytest.raises(InputError, match="photos must be an object of view name: file path"):
        calibration_from_json(data, "cal.json")
