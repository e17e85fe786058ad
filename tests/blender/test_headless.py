"""The headless commands with the bpy module: `blend` (photos to .blend) and `build-scene` (a saved
calibration to .blend). Each .blend is opened again and checked: one collection, a camera per photo,
the stored result; failures exit non-zero with one sentence."""
import re

import bpy
import pytest

from conftest import SAMPLES
from zhang_calib.cli import main

BOARD = ["--pattern", "chessboard", "--cols", "9", "--rows", "6", "--square", "25mm"]


def _open(path):
    bpy.ops.wm.open_mainfile(filepath=str(path))
    return [c for c in bpy.data.collections if c.get("zhang_calib")]


def test_blend_writes_a_scene_that_reopens(addon, tmp_path, capsys):
    out, result = tmp_path / "shot.blend", tmp_path / "cal.json"
    assert main(["blend", str(SAMPLES), *BOARD, "--model", "brown", "--out", str(out), "--json", str(result)]) == 0
    printed = capsys.readouterr().out
    assert "RMS reprojection 0.1" in printed and "saved" in printed
    # Blender's focal length of the calibration: fx * sensor / width (a 36 mm sensor; a landscape frame fits it across).
    from zhang_calib.exchange.load import load_any

    cal = load_any(result)
    (lens,) = re.findall(r"lens (\d+\.\d+) mm at a 36 mm sensor ", printed)
    assert float(lens) == pytest.approx(cal.fx * 36 / cal.image_size[0], abs=6e-4)
    assert any(line.startswith("fx ") and " px +/- " in line for line in printed.splitlines())  # with its std
    (collection,) = _open(out)
    assert collection.name == "opencv-left"
    cameras = [o for o in collection.objects if o.type == "CAMERA"]
    assert len(cameras) == 14  # 12 photos, the animated camera and the overscan render camera
    assert "opencv-left.calibration.json" in bpy.data.texts
    assert len(bpy.context.scene.zhang_calib.photos) == 12  # SOURCE.md is not a photo: passed over
    assert bpy.context.scene.render.resolution_x == 640

    # build-scene from the JSON, its photos gone: cameras and board, no clip, and the fix said.
    import json

    data = json.loads(result.read_text())
    assert sorted(data["photos"]) == sorted(p.name for p in SAMPLES.glob("*.jpg"))  # --json records them
    data["photos"] = {name: str(tmp_path / "gone" / name) for name in data["photos"]}
    result.write_text(json.dumps(data))
    out2 = tmp_path / "from-json.blend"
    assert main(["build-scene", str(result), "--out", str(out2), "--name", "again"]) == 0
    printed = capsys.readouterr().out
    assert "warning: 12 photo(s) not found" in printed and "--photos FOLDER" in printed
    (collection,) = _open(out2)
    assert collection.name == "again" and len([o for o in collection.objects if o.type == "CAMERA"]) == 14
    assert len(bpy.data.movieclips) == 0
    # The scene build-scene makes lets plates through untouched.
    assert bpy.context.scene.view_settings.view_transform == "Standard"
    assert bpy.context.scene.render.dither_intensity == 0


def test_build_scene_finds_the_photos_where_they_were_next_to_the_result_or_in_photos(addon, tmp_path, capsys):
    import json
    import shutil

    result = tmp_path / "cal.json"
    assert main(["calibrate", str(SAMPLES), *BOARD, "-o", str(result)]) == 0  # it records the photos
    for where, extra in (("recorded", []), ("given", ["--photos", str(SAMPLES)]), ("beside", [])):
        if where == "beside":  # moved with its photos: the recorded paths are gone, the folder is next to it
            folder = tmp_path / "shoot"
            shutil.copytree(SAMPLES, folder)
            data = json.loads((tmp_path / "cal.json").read_text())
            data["photos"] = {name: f"/gone/{name}" for name in data["photos"]}
            result = folder / "cal.json"
            result.write_text(json.dumps(data))
        out = tmp_path / f"{where}.blend"
        capsys.readouterr()
        assert main(["build-scene", str(result), "--out", str(out), *extra]) == 0
        assert "not found" not in capsys.readouterr().out, where
        _open(out)
        assert len(bpy.data.movieclips) == 1, where


@pytest.mark.parametrize("args,message", [
    (["--sensor-width", "inf"], "--sensor-width must lie between 1 and 1000 mm, not inf"),
    (["--sensor-width", "nan"], "--sensor-width must lie between 1 and 1000 mm, not nan"),
])
def test_build_scene_refuses_what_blender_cannot_show(tmp_path, capsys, args, message):
    result = tmp_path / "cal.json"
    assert main(["calibrate", str(SAMPLES / "left01.jpg"), str(SAMPLES / "left02.jpg"), str(SAMPLES / "left03.jpg"),
                 *BOARD, "-o", str(result)]) == 0
    capsys.readouterr()
    assert main(["build-scene", str(result), "--out", str(tmp_path / "x.blend"), *args]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x.blend").exists()


def test_blend_keeps_the_previous_file(tmp_path):
    out = tmp_path / "shot.blend"
    args = ["blend", str(SAMPLES / "left01.jpg"), str(SAMPLES / "left02.jpg"), str(SAMPLES / "left03.jpg"),
            *BOARD, "--out", str(out)]
    assert main(args) == 0
    assert main(args) == 0
    assert (tmp_path / "shot.blend1").exists()  # Blender's save versions: nothing lost


@pytest.mark.parametrize("args,message", [
    (["blend", str(SAMPLES), *BOARD, "--out", "/nonexistent/folder/x.blend"], "does not exist"),
    (["blend", str(SAMPLES), *BOARD, "--out", "x.txt"], "must be a .blend"),
    (["blend", str(SAMPLES), "--pattern", "chessboard", "--cols", "14", "--rows", "6", "--square", "25mm",
      "--out", "OUT"], "found in none"),
    (["build-scene", "/nonexistent.json", "--out", "OUT"], "cannot read"),
])
def test_failures_exit_non_zero_with_a_sentence(tmp_path, capsys, args, message):
    args = [str(tmp_path / "x.blend") if a == "OUT" else a for a in args]
    assert main(args) == 2
    assert message in capsys.readouterr().err
