"""core/files.py: atomic writes leave the target whole or untouched, outputs that would lose data are
refused, JSON reading fails with one sentence, sequence names parse one way."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from zhang_calib.core import files
from zhang_calib.core.errors import InputError


def leftovers(folder):
    return sorted(p.name for p in folder.iterdir() if files.PARTIAL_MARK in p.name)


def test_write_text_replaces_whole_and_leaves_no_partial(tmp_path):
    target = tmp_path / "a.json"
    files.write_json(target, {"x": 1})
    files.write_json(target, {"x": 2})
    assert json.loads(target.read_text()) == {"x": 2}
    assert leftovers(tmp_path) == []


def test_an_exception_inside_the_block_keeps_the_old_file(tmp_path):
    target = tmp_path / "map.exr"
    target.write_bytes(b"old")
    with pytest.raises(KeyboardInterrupt):
        with files.atomic_path(target) as tmp:
            assert tmp.parent == tmp_path and tmp.suffix == ".exr" and tmp.name.startswith(".map")
            tmp.write_bytes(b"half")
            raise KeyboardInterrupt
    assert target.read_bytes() == b"old"
    assert leftovers(tmp_path) == []


def test_a_block_that_writes_nothing_is_an_error(tmp_path):
    with pytest.raises(InputError, match="nothing was written"):
        with files.atomic_path(tmp_path / "x.txt"):
            pass
    assert not (tmp_path / "x.txt").exists()


def test_partials_of_a_killed_process_are_removed_by_the_next_write(tmp_path):
    # A process that started a write and was killed: its pid no longer runs.
    proc = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    dead_pid = int(proc.stdout)
    stale = tmp_path / f".big{files.PARTIAL_MARK}{dead_pid}-0a1b2c3d.exr"
    stale.write_bytes(b"truncated")
    mine = tmp_path / f".other{files.PARTIAL_MARK}{os.getpid()}-00ff00ff.json"
    mine.write_bytes(b"being written by a live process")
    unrelated = tmp_path / ".big.partial.exr"
    unrelated.write_bytes(b"not ours")
    files.write_text(tmp_path / "new.txt", "hello")
    assert not stale.exists()
    assert mine.exists() and unrelated.exists()


def test_missing_and_read_only_folders_are_refused_before_writing(tmp_path):
    with pytest.raises(InputError, match=r"the folder .*missing.* does not exist; create it first"):
        files.write_text(tmp_path / "missing" / "x.txt", "x")
    if os.geteuid() != 0:  # root writes anywhere; the access check is then exercised by the message only
        read_only = tmp_path / "ro"
        read_only.mkdir(mode=0o500)
        with pytest.raises(InputError, match="is not writable"):
            files.write_text(read_only / "x.txt", "x")


def test_read_json_names_each_failure(tmp_path):
    with pytest.raises(InputError, match=r"cannot read the board file .*nope.json: No such file"):
        files.read_json(tmp_path / "nope.json", "the board file")
    bad = tmp_path / "bad.json"
    bad.write_bytes(b'{"a": "\xff\xfe"}')
    with pytest.raises(InputError, match=r"bad.json is not a UTF-8 text file \(byte 7 is not text\)"):
        files.read_json(bad)
    bad.write_text("{nope")
    with pytest.raises(InputError, match=r"bad.json is not valid JSON \(line 1: "):
        files.read_json(bad)
    with pytest.raises(InputError, match="is a folder, not a file"):
        files.read_json(tmp_path)
    bad.write_text("[" * 100000)
    with pytest.raises(InputError, match="nested too deeply"):
        files.read_json(bad)


def test_check_output_refuses_what_would_lose_data(tmp_path):
    photo = tmp_path / "a.jpg"
    photo.write_bytes(b"\xff\xd8\xff\xe0rest of a jpeg")
    obs = tmp_path / "obs.json"
    obs.write_text(json.dumps({"format": "zhang_calib.observations/1"}))
    calibration = "a zhang_calib.calibration/1 file"
    with pytest.raises(InputError, match=r"obs.json is also an input; refusing to overwrite it"):
        files.check_output(tmp_path / "." / "obs.json", calibration, inputs=[obs])
    with pytest.raises(InputError, match=r"a.jpg holds a JPEG photo; refusing to replace it with a zhang_calib"):
        files.check_output(photo, calibration)
    with pytest.raises(InputError, match=r"obs.json holds a zhang_calib.observations/1 file; refusing"):
        files.check_output(obs, calibration)
    with pytest.raises(InputError, match="is also another output of this command"):
        files.check_output(tmp_path / "s.json", calibration, other_outputs=[tmp_path / "s.json"])
    with pytest.raises(InputError, match="is a folder; give a file name"):
        files.check_output(tmp_path, calibration)
    # The same kind, or a file we do not recognise, is replaced (atomically, when written).
    old = tmp_path / "old.json"
    old.write_text(json.dumps({"format": "zhang_calib.calibration/1"}))
    assert files.check_output(old, calibration) == old
    assert files.check_output(tmp_path / "new.json", calibration) == tmp_path / "new.json"


def test_sequence_parts():
    assert files.sequence_parts("left07.jpg") == ("left", 7, 2, ".jpg")
    assert files.sequence_parts("/x/frame_0012.PNG") == ("frame_", 12, 4, ".PNG")
    assert files.sequence_parts("shot2_v003.exr") == ("shot2_v", 3, 3, ".exr")
    assert files.sequence_parts("left.jpg") is None


def test_a_partial_folder_of_a_killed_process_is_removed_too(tmp_path):
    # A frame sequence is built as one folder under a partial name, then renamed (blender/scene/plates.py).
    proc = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    stale = tmp_path / f".shot-0123456789ab{files.PARTIAL_MARK}{int(proc.stdout)}-0a1b2c3d"
    stale.mkdir()
    (stale / "frame_0001.png").write_bytes(b"half a sequence")
    mine = files.partial_path(tmp_path / "shot-0123456789ab")
    mine.mkdir()
    assert files.remove_stale_partials(tmp_path) == 1
    assert not stale.exists() and mine.is_dir()


def test_fixed_point_texts_are_the_nearest_decimals_as_json():
    """Against Python's own fixed-point formatting of each number (Decimal, exact): the same digits, read
    back within half the last decimal; blocks keep their rows; an empty block is []."""
    from decimal import ROUND_HALF_EVEN, Decimal

    import numpy as np

    rng = np.random.default_rng(3)
    blocks = [rng.normal(0, 0.3, (7, 2)), np.zeros((0, 2)), rng.normal(0, 40, (5, 2)) * rng.random((5, 1)) ** 3,
              np.array([[0.0, -0.0], [-4e-7, 4e-7], [-5.0000004, 1234.5678904], [99.9999996, -1e-6]])]
    for decimals in (6, 2, 0):
        texts = files.fixed_point_texts(blocks, decimals)
        assert texts[1] == "[]" and all(isinstance(t, files.JSONText) for t in texts)
        for block, text in zip(blocks, texts):
            quantum = Decimal(1).scaleb(-decimals)
            rows = [", ".join(str(abs(q) if q == 0 else q) for q in
                              (Decimal(float(x)).quantize(quantum, ROUND_HALF_EVEN) for x in row)) for row in block]
            assert text == "[" + ", ".join(f"[{row}]" for row in rows) + "]"
            back = np.array(json.loads(text), dtype=float).reshape(block.shape)
            assert np.all(np.abs(back - block) <= 0.5 * 10.0 ** -decimals + 1e-12)
    assert json.loads(files.json_text({"r": files.fixed_point_texts([blocks[0]], 6)[0]}))["r"][0] == [
        round(float(x), 6) for x in blocks[0][0]]
    with pytest.raises(ValueError, match="not JSON compliant"):
        files.fixed_point_texts([np.array([[1.0, float("nan")]])], 6)


def test_repeated_texts_are_each_lists_json():
    """Against json.dumps of each list: shared arrays, different ones, booleans, ids, an empty one."""
    import numpy as np

    arrays = [np.arange(5), np.arange(5), np.arange(4), np.array([True, False]), np.array([True, False]),
              np.array([1, 0]), np.zeros(0, int)]
    texts = files.repeated_texts(arrays)
    assert texts == [json.dumps(a.tolist()) for a in arrays] and all(isinstance(t, files.JSONText) for t in texts)
