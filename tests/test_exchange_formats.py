"""The one table of export formats, and `python -m zhang_calib export` built on it."""
import numpy as np
import pytest

from test_exchange_colmap import with_views
from test_exchange_fidelity import BROWN, lens
from zhang_calib.cli import build_parser, main
from zhang_calib.core.errors import InputError
from zhang_calib.core.io import save_calibration
from zhang_calib.exchange.formats import FORMATS, format_from_name, save

ISSUE_FORMATS = ["nuke", "chan", "3de-radial4", "3de-classic", "colmap", "opencv-yaml", "opencv-json", "json", "text"]


def test_the_table_holds_every_format_once():
    assert set(ISSUE_FORMATS) <= set(FORMATS)
    for row in FORMATS.values():
        assert row.label and row.description and callable(row.writer)
    assert FORMATS["colmap"].is_folder
    export = next(a for a in build_parser()._subparsers._group_actions[0].choices["export"]._actions
                  if a.dest == "format")
    from zhang_calib.exchange.rig_formats import RIG_FORMATS

    assert export.choices == list(dict.fromkeys([*FORMATS, *RIG_FORMATS]))  # the CLI reads the tables
    for name in FORMATS:
        assert name in export.help


@pytest.mark.parametrize("name,fmt", [("a.nk", "nuke"), ("a.chan", "chan"), ("a.yaml", "opencv-yaml"),
                                      ("a.yml", "opencv-yaml"), ("a.xml", "opencv-xml"), ("a.json", "json"),
                                      ("cameras/", "colmap")])
def test_format_from_an_unambiguous_suffix(name, fmt):
    assert format_from_name(name) == fmt


def test_a_txt_is_a_3de_lens_or_a_summary_so_the_name_alone_is_refused(tmp_path):
    with pytest.raises(InputError, match=r"lens.txt: cannot tell the format from .txt: it is the suffix of "
                                         r"3de-radial4, 3de-classic, 3de-fisheye8, 3de-anamorphic4, text; give --format "
                                         r"3de-radial4 or --format 3de-classic or --format 3de-fisheye8 or --format "
                                         r"3de-anamorphic4 or --format text"):
        format_from_name(tmp_path / "lens.txt")
    with pytest.raises(InputError, match=r"cannot tell the format from no suffix; give --format, one of json, "
                                         r"opencv-yaml, .* \(a name ending in / is a COLMAP folder\)"):
        format_from_name(tmp_path / "lens")
    (tmp_path / "existing").mkdir()
    assert format_from_name(tmp_path / "existing") == "colmap"


def test_colmap_makes_its_folder_and_its_missing_parents(tmp_path):
    cal = with_views(lens())
    fmt, written = save(cal, str(tmp_path / "new" / "cameras") + "/")
    assert fmt == "colmap" and sorted(p.name for p in written) == ["cameras.txt", "images.txt", "points3D.txt"]
    assert all(p.parent == tmp_path / "new" / "cameras" for p in written)
    (tmp_path / "plain").write_text("x")
    with pytest.raises(InputError, match=r"cannot write the COLMAP folder .*plain/sub: .*plain is not a folder"):
        save(cal, tmp_path / "plain" / "sub" / "cameras", "colmap")


def test_every_format_writes(tmp_path):
    cal = with_views(lens())
    for name in ISSUE_FORMATS:
        row = FORMATS[name]
        path = tmp_path / (name if row.is_folder else f"out_{name}{row.suffixes[0]}")
        fmt, written = save(cal, path, name)
        assert fmt == name and all(p.exists() for p in written)
        if row.reader is not None and name != "opencv-json":
            back = row.reader(path)
            assert back.image_size == cal.image_size and np.abs(back.K - cal.K).max() < 1e-9


def test_bad_inputs_are_refused(tmp_path):
    cal = lens()
    with pytest.raises(InputError, match="unknown format 'maya'"):
        save(cal, tmp_path / "a.ma", "maya")
    with pytest.raises(InputError, match="cannot tell the format from .foo"):
        save(cal, tmp_path / "a.foo")
    with pytest.raises(InputError, match="the nuke format needs a file name ending in .nk"):
        save(cal, tmp_path / "a.txt", "nuke")
    with pytest.raises(InputError, match=r"cannot tell the format from .ma; give --format"):
        save(cal, tmp_path / "a.ma")
    with pytest.raises(InputError, match="the 3de-radial4 format needs a file name ending in .txt"):
        save(cal, tmp_path / "a.nk", "3de-radial4")
    (tmp_path / "file").write_text("x")
    with pytest.raises(InputError, match="the colmap format writes a folder, and this is a file"):
        save(cal, tmp_path / "file", "colmap")
    # A lens the format cannot hold: OpenCV has no r^8 term; nothing but Blender's BROWN has one exactly.
    brown4 = lens("brown4", dict(BROWN, k4=0.05))
    with pytest.raises(InputError, match="r\\^8 term .* which OpenCV's pinhole model cannot hold"):
        save(brown4, tmp_path / "a.yaml")
    with pytest.raises(InputError, match="no views, so there are no camera poses"):
        save(cal, tmp_path / "a.chan")


def test_cli_export_and_fidelity(tmp_path, capsys):
    cal = with_views(lens())
    save_calibration(cal, tmp_path / "r.json")
    assert main(["export", str(tmp_path / "r.json"), "-o", str(tmp_path / "shot.nk")]) == 0
    assert "(nuke)" in capsys.readouterr().out and (tmp_path / "shot_redistort.exr").is_file()
    assert main(["export", str(tmp_path / "r.json"), "-o", str(tmp_path / "lens.txt"), "--format", "3de-classic"]) == 0
    assert main(["export", str(tmp_path / "r.json"), "-o", str(tmp_path / "sparse"), "--format", "colmap"]) == 0
    capsys.readouterr()
    assert main(["export", str(tmp_path / "r.json"), "--fidelity"]) == 0
    out = capsys.readouterr().out
    for label in ("Blender clip POLYNOMIAL", "Blender clip DIVISION", "Blender clip NUKE", "Blender clip BROWN",
                  "COLMAP FULL_OPENCV", "3DE4 Radial - Standard, Degree 4", "3DE Classic LD Model"):
        assert label in out
    assert out.count("exact") >= 3 and "lossy" in out
    assert main(["export", str(tmp_path / "r.json")]) == 2
    assert "give -o OUTPUT to export, or --fidelity" in capsys.readouterr().err
    assert main(["export", str(tmp_path / "r.json"), "-o", str(tmp_path / "x.foo")]) == 2
    assert "cannot tell the format from .foo" in capsys.readouterr().err


def test_the_export_command_refuses_a_txt_at_once_and_writes_colmap_into_a_new_folder(tmp_path, capsys):
    cal_path = tmp_path / "cal.json"
    save_calibration(with_views(lens()), cal_path)
    assert main(["export", str(cal_path), "-o", str(tmp_path / "lens.txt")]) == 2
    assert capsys.readouterr().err.strip() == (
        f"error: {tmp_path / 'lens.txt'}: cannot tell the format from .txt: it is the suffix of 3de-radial4, "
        "3de-classic, 3de-fisheye8, 3de-anamorphic4, text; give --format 3de-radial4 or --format 3de-classic or "
        "--format 3de-fisheye8 or --format 3de-anamorphic4 or --format text")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cal.json"]
    assert main(["export", str(cal_path), "-o", str(tmp_path / "new" / "cameras") + "/"]) == 0
    assert "(colmap)" in capsys.readouterr().out
    assert sorted(p.name for p in (tmp_path / "new" / "cameras").iterdir()) == ["cameras.txt", "images.txt", "points3D.txt"]
    assert main(["export", str(cal_path), "-o", str(tmp_path / "lens.txt"), "--format", "3de-radial4"]) == 0
    assert (tmp_path / "lens.txt").read_text().endswith("<end_of_file>\n")
