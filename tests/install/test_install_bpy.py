"""Install the linux_x64 zip into a clean user folder with the bpy module, in 5.0.1 and in 4.2 LTS.

Each check runs Blender in a subprocess (in_blender_check.py): installing an extension changes
Blender's global state (preferences, sys.path, sys.modules), and two bpy versions cannot share one
interpreter anyway. BLENDER_USER_RESOURCES points at a temporary folder, so the real user folder is
never touched; the test asserts that too.
"""
from __future__ import annotations

import json
import os
import subprocess
import tomllib
import zipfile
from pathlib import Path

import pytest

from extension_zip import REPO, SAMPLE_PHOTOS
from opencv_reference import assert_close_to_opencv

CHECK_SCRIPT = Path(__file__).with_name("in_blender_check.py")
BPY_PYTHONS = {"bpy-5.0.1": REPO / ".venv/bin/python", "bpy-4.2": REPO / ".venv-bpy42/bin/python"}
# What a user must find after installing: the add-on's buttons (the panel's operators) and its panel.
REQUIRED_OPERATORS = {"detect", "calibrate", "build_scene"}


def run_in_bpy(python: Path, user_dir: Path, *args: str, timeout: float = 600) -> dict:
    """Run in_blender_check.py under `python` (a venv with bpy), return its result JSON."""
    if not python.exists():
        pytest.fail(f"{python} is missing: run `make venv` (it builds .venv and .venv-bpy42)")
    # Build Scene's plate cache (upright copies, clip sequences) goes into the user folder too.
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(user_dir), XDG_CACHE_HOME=str(user_dir / "cache"))
    env.pop("ZHANG_CALIB_ZIP", None)
    proc = subprocess.run([str(python), str(CHECK_SCRIPT), *args], capture_output=True, text=True,
                          env=env, timeout=timeout, cwd=user_dir)
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("ZHANG_CALIB_RESULT ")]
    assert lines, f"no result line (exit {proc.returncode}):\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    result = json.loads(lines[-1].split(" ", 1)[1])
    assert "error" not in result, f"{result['error']}\n{result.get('traceback', '')}\n{proc.stderr[-2000:]}"
    assert proc.returncode == 0, proc.stderr[-3000:]
    return result


def test_zip_ships_only_the_extension_and_its_own_wheels(extension_zip):
    with zipfile.ZipFile(extension_zip) as archive:
        names = archive.namelist()
        manifest = tomllib.loads(archive.read("blender_manifest.toml").decode())
    tops = {name.split("/", 1)[0] for name in names}
    assert tops == {"__init__.py", "blender_manifest.toml", "LICENSE", "zhang_calib", "wheels"}
    assert not any(name.startswith("zhang_calib/") and "__pycache__" in name for name in names)
    # The test kits (LDPK's headers, its evaluator, the .nk parser) are for the tests only.
    assert not [n for n in names if "ldpk" in n.lower() or n.endswith((".h", ".cpp")) or "nkparser" in n]
    wheels = sorted(n[len("wheels/"):] for n in names if n.startswith("wheels/"))
    # Blender's numpy must stay the only numpy; one opencv (abi3) and scipy for 3.11 and 3.13.
    assert not [w for w in wheels if w.startswith("numpy")]
    assert [w.split("-")[0] for w in wheels] == ["opencv_python_headless", "scipy", "scipy"]
    assert {w.split("-")[2] for w in wheels} == {"cp37", "cp311", "cp313"}
    assert all("manylinux" in w and w.endswith("x86_64.whl") for w in wheels)

    assert manifest["id"] == "zhang_calib"
    assert manifest["blender_version_min"] == "4.2.0"
    assert manifest["license"] == ["SPDX:GPL-3.0-or-later"]
    assert len(manifest["tagline"]) <= 64 and (manifest["tagline"][-1].isalnum() or manifest["tagline"][-1] == ")")
    assert set(manifest["tags"]) <= {"Camera", "Tracking", "Compositing"}
    assert set(manifest["permissions"]) == {"files"}, "the add-on must not ask for network access"
    assert manifest["build"]["generated"]["platforms"] == ["linux-x64"]


@pytest.mark.parametrize("bpy_name", sorted(BPY_PYTHONS))
def test_installs_into_a_clean_user_folder_and_enables(bpy_name, extension_zip, tmp_path):
    result = run_in_bpy(BPY_PYTHONS[bpy_name], tmp_path, "--install", str(extension_zip))

    assert Path(result["user_resources"]).resolve() == tmp_path.resolve()
    assert result["enabled"] and result["loaded"] and result["module_in_sys_modules"]
    missing = REQUIRED_OPERATORS - set(result["operators"])
    assert not missing, f"operators missing after install: {sorted(missing)} (have {result['operators']})"
    assert result["panels"], "no ZHANGCALIB_PT_* panel registered"
    # Blender unpacked the bundled wheels for its own Python only (cp311), into the temporary folder.
    site = tmp_path / "extensions/.local/lib/python3.11/site-packages"
    assert [str(site)] == result["extensions_site_packages"]
    assert (site / "scipy").is_dir() and (site / "cv2").is_dir()
    assert not (site / "numpy").exists()
    compiled = [p.name for p in (site / "scipy/linalg").glob("_flapack*.so")]
    assert compiled and all("cpython-311" in name for name in compiled), compiled


@pytest.mark.parametrize("bpy_name", sorted(BPY_PYTHONS))
def test_calibrates_the_sample_photos_through_the_operators(bpy_name, extension_zip, tmp_path):
    result = run_in_bpy(BPY_PYTHONS[bpy_name], tmp_path, "--install", str(extension_zip),
                        "--photos", str(SAMPLE_PHOTOS))
    calibration = result["calibration"]
    photos = sorted(p.stem for p in SAMPLE_PHOTOS.glob("*.jpg"))
    assert calibration["photos_in_list"] == len(photos)
    # OpenCV finds the board in all 12 sample photos; so must we, with one camera each, named after it.
    assert sorted(Path(v).stem for v in calibration["views"]) == photos
    assert set(photos) <= set(calibration["cameras"]), calibration["cameras"]
    # Blender's cameras reproduce the calibration's pinhole projection (see projection_errors).
    worst = max(calibration["projection_error_px"].values())
    assert worst < 0.01, calibration["projection_error_px"]
    assert calibration["rms_px"] < 1.0
    assert_close_to_opencv(calibration["K"], SAMPLE_PHOTOS)
