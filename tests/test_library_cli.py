"""`python -m zhang_calib library build|at|export|show` end to end on synthetic stations, the settings read
from EXIF, and every refusal as one line with exit code 2."""
from __future__ import annotations

import json
import struct

import cv2
import numpy as np
import pytest

from zhang_calib.cli import main
from zhang_calib.core.io import load_calibration, save_observations
from zhang_calib.detect.lens_settings import photo_lens
from zhang_calib.core.library.synthetic import zoom_station


def jpeg_with_lens_exif(focal_mm: float, distance_m: float | None = None, f_number: float | None = None,
                        camera=("Canon", "EOS 80D")) -> bytes:
    """A small JPEG whose APP1 Exif block holds Make and Model in IFD0 and, in the Exif sub-IFD,
    FocalLength, SubjectDistance and FNumber as RATIONALs (EXIF 2.3's tags and types)."""
    ok, encoded = cv2.imencode(".jpg", np.full((16, 16, 3), 128, np.uint8))
    jpeg = encoded.tobytes()
    make, model = (camera[0] + "\0").encode(), (camera[1] + "\0").encode()
    exif_tags = [(0x920A, focal_mm)] + ([(0x9206, distance_m)] if distance_m else []) + \
        ([(0x829D, f_number)] if f_number else [])
    ifd0_count, exif_count = 3, len(exif_tags)
    ifd0_at = 8
    exif_at = ifd0_at + 2 + 12 * ifd0_count + 4
    data_at = exif_at + 2 + 12 * exif_count + 4
    data = b""

    def place(blob):
        nonlocal data
        offset = data_at + len(data)
        data += blob
        return offset

    ifd0 = struct.pack("<H", ifd0_count)
    ifd0 += struct.pack("<HHII", 0x010F, 2, len(make), place(make))
    ifd0 += struct.pack("<HHII", 0x0110, 2, len(model), place(model))
    ifd0 += struct.pack("<HHII", 0x8769, 4, 1, exif_at) + struct.pack("<I", 0)
    exif = struct.pack("<H", exif_count)
    for tag, value in exif_tags:
        exif += struct.pack("<HHII", tag, 5, 1, place(struct.pack("<II", round(value * 1000), 1000)))
    exif += struct.pack("<I", 0)
    tiff = b"II*\x00" + struct.pack("<I", ifd0_at) + ifd0 + exif + data
    body = b"Exif\x00\x00" + tiff
    return jpeg[:2] + b"\xff\xe1" + struct.pack(">H", len(body) + 2) + body + jpeg[2:]


def test_exif_lens_settings():
    lens = photo_lens(jpeg_with_lens_exif(35.0, 2.5, 5.6))
    assert (lens.settings.focal_mm, lens.settings.focus_m, lens.settings.iris) == (35.0, 2.5, 5.6)
    assert lens.camera == "Canon EOS 80D"
    ok, plain = cv2.imencode(".jpg", np.zeros((8, 8), np.uint8))
    assert photo_lens(plain.tobytes()).settings.focal_mm is None


@pytest.fixture(scope="module")
def stations(tmp_path_factory):
    """Four observations files of the synthetic zoom; the 30 mm one names photos whose EXIF says 30 mm."""
    folder = tmp_path_factory.mktemp("stations")
    rng = np.random.default_rng(5)
    paths = {}
    for focal in (18, 30, 42, 55):
        _, obs = zoom_station(float(focal), rng, n_views=8)
        if focal == 30:
            for view in obs.views:
                photo = folder / f"{view.name}.jpg"
                photo.write_bytes(jpeg_with_lens_exif(30.0))
                obs.photos[view.name] = str(photo)
        paths[focal] = folder / f"obs{focal}.json"
        save_observations(obs, paths[focal])
    return paths


@pytest.fixture(scope="module")
def built(stations, tmp_path_factory):
    out = tmp_path_factory.mktemp("lib") / "kitzoom.json"
    args = ["library", "build", f"{stations[18]}@focal=18mm,focus=2m", f"{stations[30]}@focus=2m",
            f"{stations[42]}@focal=42mm,focus=2m", f"{stations[55]}@focal=55,focus=200cm", "--model", "radial3",
            "-o", str(out)]
    assert main(args) == 0
    return out


def test_build_writes_the_library_and_its_table(built, capsys):
    data = json.loads(built.read_text())
    assert data["format"] == "zhang_calib.lens_library/1" and data["name"] == "kitzoom"
    assert data["camera"] == "Canon EOS 80D"
    station = next(s for s in data["stations"] if s["focal_mm"] == 30.0)
    assert station["settings_from"] == {"focal": "EXIF", "focus": "given"}
    assert main(["library", "show", str(built)]) == 0
    shown = capsys.readouterr().out
    assert "30mm@2m" in shown and "focal EXIF, focus given" in shown and "end of the range" in shown


def test_at_gives_a_calibration_every_command_takes(built, tmp_path, capsys):
    out = tmp_path / "cal24.json"
    assert main(["library", "at", str(built), "--focal", "24mm", "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "interpolated between stations 18mm@2m and 30mm@2m" in printed
    cal = load_calibration(out)
    assert cal.model == "radial3" and 18 < cal.fx * 23.5 / 1200 < 30
    stmap = tmp_path / "map.exr"
    assert main(["stmap", str(out), "--direction", "undistort", "-o", str(stmap)]) == 0
    assert stmap.stat().st_size > 0


def test_exports(built, tmp_path):
    ulens = tmp_path / "kitzoom.ulens"
    assert main(["library", "export", str(built), "--format", "ulens", "-o", str(ulens)]) == 0
    assert json.loads(ulens.read_text())["metadata"]["type"] == "LensFile"
    samples = tmp_path / "otio"
    assert main(["library", "export", str(built), "--format", "opentrackio", "-o", str(samples)]) == 0
    assert sorted(p.name for p in samples.iterdir()) == ["18mm_2m.json", "30mm_2m.json", "42mm_2m.json", "55mm_2m.json"]
    frames = tmp_path / "shot.csv"
    frames.write_text("frame,focal_mm\n1001,20\n1002,21.5\n1003,23\n")
    per_frame = tmp_path / "frames"
    assert main(["library", "export", str(built), "--format", "opentrackio", "--frames", str(frames),
                 "-o", str(per_frame)]) == 0
    sample = json.loads((per_frame / "frame001002.json").read_text())
    assert sample["tracker"]["notes"] == "frame 1002"


@pytest.mark.parametrize("args, message", [
    (["at", "{lib}", "--focal", "70mm", "-o", "{tmp}/x.json"],
     "error: focal length 70 mm is outside the library's range (18-55 mm); calibrate a station there"),
    (["at", "{lib}", "--focal", "35mm", "--focus", "1m", "-o", "{tmp}/x.json"],
     "error: the library's stations were all shot at focus 2 m: it does not vary focus; leave out --focus"),
    (["export", "{lib}", "--format", "ulens", "-o", "{tmp}/x.json"], "error: {tmp}/x.json: Unreal reads lens files named .ulens"),
    (["at", "{obs18}", "--focal", "35mm", "-o", "{tmp}/x.json"], "is not a zhang_calib.lens_library/1 file"),
])
def test_refusals_are_one_line(built, stations, tmp_path, capsys, args, message):
    fill = {"lib": str(built), "tmp": str(tmp_path), "obs18": str(stations[18])}
    assert main(["library"] + [a.format(**fill) for a in args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message.format(**fill) in err[0]


def test_a_station_without_a_focal_length_is_refused(stations, tmp_path, capsys):
    assert main(["library", "build", str(stations[18]), f"{stations[42]}@focal=42mm", "--model", "radial2",
                 "-o", str(tmp_path / "l.json")]) == 2
    assert capsys.readouterr().err.strip() == (
        f"error: station {stations[18]}: no focal length: its photos' EXIF records none; give it as PATH@focal=35mm")


def test_library_outputs_replace_only_their_own_files(built, tmp_path, capsys):
    """A .ulens of ours is replaced without --force, another's is not; OpenTrackIO samples carry no
    mark of who wrote them, so existing ones are replaced only with --force, and nothing is written
    before every name is checked."""
    ulens = tmp_path / "kitzoom.ulens"
    for _ in range(2):
        assert main(["library", "export", str(built), "--format", "ulens", "-o", str(ulens)]) == 0
    theirs = tmp_path / "theirs.ulens"
    theirs.write_text('{"metadata": {"type": "LensFile", "name": "from Unreal"}}\n')
    capsys.readouterr()
    assert main(["library", "export", str(built), "--format", "ulens", "-o", str(theirs)]) == 2
    assert capsys.readouterr().err.strip() == (f"error: {theirs} holds an Unreal lens file and zhang_calib did not "
                                               "write it; pass --force to replace it, or choose another name")
    assert "from Unreal" in theirs.read_text()
    samples = tmp_path / "otio"
    assert main(["library", "export", str(built), "--format", "opentrackio", "-o", str(samples)]) == 0
    first = (samples / "18mm_2m.json").read_bytes()
    (samples / "18mm_2m.json").write_bytes(first.replace(b'"sourceNumber": 0', b'"sourceNumber": 7'))
    capsys.readouterr()
    assert main(["library", "export", str(built), "--format", "opentrackio", "-o", str(samples)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "18mm_2m.json holds an OpenTrackIO sample and such files carry no mark" in err
    assert b'"sourceNumber": 7' in (samples / "18mm_2m.json").read_bytes()
    assert main(["library", "export", str(built), "--format", "opentrackio", "-o", str(samples), "--force"]) == 0
    assert (samples / "18mm_2m.json").read_bytes() == first
