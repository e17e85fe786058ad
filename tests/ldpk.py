"""LDPK's own lens distortion classes, compiled once and evaluated on arrays: 3DE's side of every test
of a 3DE lens file.

`evaluate(model, direction, points, parameters)` runs LDPK 1.9.2's plugin class for the model named as
3DE names it ("3DE4 Radial - Standard, Degree 4", "3DE4 Anamorphic - Standard, Degree 4", ...) on
(N, 2) points in 3DE's unit coordinates. The evaluator (tests/ldpk_eval.cpp) is built from the kit's
headers in tests/data/ldpk-1.9.2 (tests only: never shipped) with the system C++ compiler, into a cache
folder keyed by the source, the headers and the compiler, so it is compiled once per machine. Without a
compiler the calling test is skipped, saying so (CI installs g++: .ci/run).

Unit coordinates: (0, 0) the frame's lower-left corner, (1, 1) its upper-right; our pixel (u, v)
(integer centres, y down) of a W x H frame is ((u + 0.5) / W, 1 - (v + 0.5) / H) (`unit_from_pixels`).
"""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
SOURCE = HERE / "ldpk_eval.cpp"
KIT = HERE / "data" / "ldpk-1.9.2"
HEADERS = KIT / "include"
#: LDPK's built-in parameters of every model (tde4_ld_plugin.h).
BUILTIN = ("tde4_focal_length_cm", "tde4_filmback_width_cm", "tde4_filmback_height_cm",
           "tde4_lens_center_offset_x_cm", "tde4_lens_center_offset_y_cm", "tde4_pixel_aspect",
           "tde4_custom_focus_distance_cm")


def compiler() -> str | None:
    """The C++ compiler: $CXX, else g++ or c++ on the PATH; None without one."""
    for name in (os.environ.get("CXX"), "g++", "c++"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


def cache_folder() -> Path:
    root = os.environ.get("ZHANG_CALIB_TEST_CACHE") or os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(root) / "zhang_calib"


def evaluator() -> Path:
    """The compiled evaluator, built on first use; skips the test without a compiler."""
    cxx = compiler()
    if cxx is None:
        pytest.skip("no C++ compiler (set CXX, or install g++) to build LDPK's plugin classes")
    digest = hashlib.sha256()
    digest.update(SOURCE.read_bytes())
    for header in sorted(HEADERS.rglob("*.h")):
        digest.update(header.name.encode() + header.read_bytes())
    digest.update(subprocess.run([cxx, "--version"], capture_output=True, check=True).stdout)
    exe = cache_folder() / f"ldpk_eval-{digest.hexdigest()[:16]}"
    if exe.is_file():
        return exe
    exe.parent.mkdir(parents=True, exist_ok=True)
    tmp = exe.with_name(f"{exe.name}.{os.getpid()}.tmp")
    build = subprocess.run([cxx, "-std=c++11", "-O2", "-w", "-I", str(HEADERS), str(SOURCE), "-o", str(tmp),
                            "-lpthread"], capture_output=True, text=True)
    if build.returncode != 0:
        tmp.unlink(missing_ok=True)
        raise AssertionError(f"could not build LDPK's evaluator with {cxx}:\n{build.stderr}")
    os.replace(tmp, exe)  # atomic: a concurrent run sees the old state or the whole program
    return exe


def evaluate(model: str, direction: str, points, parameters: dict) -> tuple[np.ndarray, np.ndarray]:
    """LDPK's `undistort` or `distort` of (N, 2) unit-coordinate points.

    Args:
        model: the model as 3DE (LDPK's getModelName) names it.
        direction: "undistort" or "distort" (LDPK's own inverse: a lookup table's start, then Newton).
        points: (N, 2) unit coordinates.
        parameters: {name: value}: the BUILTIN ones and the model's own.
    Returns:
        ((N, 2) mapped unit coordinates, (N,) bool: the plugin returned true).
    """
    assert direction in ("undistort", "distort"), direction
    points = np.ascontiguousarray(np.asarray(points, dtype="<f8").reshape(-1, 2))
    header = "".join(f"{name}\t{float(value)!r}\n" for name, value in parameters.items()) + f"points {len(points)}\n"
    run = subprocess.run([str(evaluator()), model, direction], input=header.encode() + points.tobytes(),
                         capture_output=True)
    if run.returncode != 0:
        raise AssertionError(f"LDPK's evaluator failed: {run.stderr.decode().strip()}")
    n = len(points)
    out = np.frombuffer(run.stdout[: 16 * n], dtype="<f8").reshape(n, 2)
    ok = np.frombuffer(run.stdout[16 * n:], dtype=np.uint8).astype(bool)
    return out, ok


def unit_from_pixels(pixels, size) -> np.ndarray:
    """(N, 2) 3DE unit coordinates of our pixels in a frame of size (W, H)."""
    pixels = np.asarray(pixels, dtype=float)
    return np.column_stack([(pixels[:, 0] + 0.5) / size[0], 1.0 - (pixels[:, 1] + 0.5) / size[1]])


def pixels_from_unit(unit, size) -> np.ndarray:
    """The inverse of `unit_from_pixels`."""
    unit = np.asarray(unit, dtype=float)
    return np.column_stack([unit[:, 0] * size[0] - 0.5, (1.0 - unit[:, 1]) * size[1] - 0.5])
