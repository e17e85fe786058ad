"""The rig file, `zhang_calib.rig/1` (docs/formats.md, docs/rigs.md), and choosing one camera of it.

    {"format": "zhang_calib.rig/1",
     "reference": "left",
     "pairing": {"rule": "number"},
     "rms_px": 0.41, "iterations": 6, "termination": "...",
     "cameras": [{"name": "left", "rvec": [0, 0, 0], "tvec": [0, 0, 0], ...the camera's calibration...},
                 {"name": "right", "rvec": [...], "tvec": [...],
                  "pose_std": {"rvec": [3 rad], "tvec": [3 m], "rotation_deg": [3], "translation_mm": [3]},
                  "baseline_mm": 120.1, "baseline_std_mm": 0.07, ...the camera's calibration...}],
     "instants": [{"name": "07", "views": {"left": "left07.jpg", "right": "right07.jpg"},
                   "rvec": [...], "tvec": [...], "pose_std": [6]}],
     "epipolar": [{"cameras": ["left", "right"], "rms_px": 0.3, "instants": 12, "points": 648}],
     "warnings": [...]}

Each camera's entry is a whole `zhang_calib.calibration/1` calibration (core/io.py), its own "format"
key included, with the camera's name and its pose in the rig (T_cam_ref, metres) beside it: any tool
that reads our calibration reads a camera of the rig, and `--camera NAME` chooses which.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..files import read_json, write_json
from ..io import CALIBRATION_FORMAT, calibration_from_json, calibration_to_json
from .record import Instant, Rig, RigCamera

RIG_FORMAT = "zhang_calib.rig/1"
RIG_KIND = f"a {RIG_FORMAT} file"


def _vector(value: Any, where: str, field: str, n: int) -> np.ndarray:
    if not isinstance(value, list) or len(value) != n or not all(
            isinstance(x, (int, float)) and not isinstance(x, bool) for x in value):
        raise InputError(f"{where}: {field} must be a list of {n} numbers")
    array = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(array)):
        raise InputError(f"{where}: {field} must hold finite numbers")
    return array


def _camera_to_json(camera: RigCamera, reference: bool) -> dict[str, Any]:
    out: dict[str, Any] = {"name": camera.name, "rvec": camera.rvec.tolist(), "tvec": camera.tvec.tolist()}
    if camera.pose_std is not None:
        out["pose_std"] = {"rvec": camera.pose_std[:3].tolist(), "tvec": camera.pose_std[3:].tolist(),
                           "rotation_deg": np.degrees(camera.pose_std[:3]).tolist(),
                           "translation_mm": (1000 * camera.pose_std[3:]).tolist()}
    if not reference:
        out["baseline_mm"] = 1000 * camera.baseline_m
        if camera.baseline_std_m is not None:
            out["baseline_std_mm"] = 1000 * camera.baseline_std_m
    return {**out, **calibration_to_json(camera.calibration)}


def rig_to_json(rig: Rig) -> dict[str, Any]:
    """The rig file's content (module docstring); "format" first, so `core/files.file_kind` reads it."""
    return {
        "format": RIG_FORMAT,
        "reference": rig.reference.name,
        "pairing": dict(rig.pairing),
        "rms_px": float(rig.rms_px),
        "iterations": int(rig.iterations),
        "termination": rig.termination,
        "cameras": [_camera_to_json(c, k == 0) for k, c in enumerate(rig.cameras)],
        "instants": [{"name": i.name, "views": dict(i.views), "rvec": i.rvec.tolist(), "tvec": i.tvec.tolist(),
                      **({"pose_std": np.asarray(i.pose_std).tolist()} if i.pose_std is not None else {})}
                     for i in rig.instants],
        "epipolar": [dict(row) for row in rig.epipolar],
        "warnings": list(rig.warnings),
    }


def is_rig(data: Any) -> bool:
    return isinstance(data, dict) and data.get("format") == RIG_FORMAT


def is_rig_file(path: str | os.PathLike) -> bool:
    """True for a readable .json file holding a rig; False for anything else (whose reader says why)."""
    path = Path(path)
    if path.suffix.lower() != ".json" or not path.is_file():
        return False
    try:
        return is_rig(read_json(path))
    except InputError:
        return False


def _camera_entries(data: dict, where: str) -> list[dict]:
    cameras = data.get("cameras")
    if not isinstance(cameras, list) or len(cameras) < 2 or not all(isinstance(c, dict) for c in cameras):
        raise InputError(f"{where}: a rig's cameras must be a list of two or more camera objects")
    names = []
    for i, entry in enumerate(cameras):
        name = entry.get("name")
        if not isinstance(name, str) or not name:
            raise InputError(f"{where}: camera {i}'s name must be text, not {name!r}")
        if name in names:
            raise InputError(f"{where}: two cameras are called {name!r}")
        names.append(name)
    return cameras


def camera_names(data: dict, where: str = "rig") -> list[str]:
    return [c["name"] for c in _camera_entries(data, where)]


def _camera_from_json(entry: dict, where: str, reference: bool) -> RigCamera:
    name = entry["name"]
    here = f"{where}: camera {name!r}"
    cal = calibration_from_json({**entry, "format": CALIBRATION_FORMAT}, here)
    rvec = _vector(entry.get("rvec"), here, "rvec", 3)
    tvec = _vector(entry.get("tvec"), here, "tvec", 3)
    if reference and (np.any(rvec != 0) or np.any(tvec != 0)):
        raise InputError(f"{here}: the reference camera (the first) sits at the rig's origin: rvec and tvec 0")
    pose_std = None
    if entry.get("pose_std") is not None:
        raw = entry["pose_std"]
        if not isinstance(raw, dict):
            raise InputError(f"{here}: pose_std must be an object with rvec and tvec")
        pose_std = np.concatenate([_vector(raw.get("rvec"), here, "pose_std rvec", 3),
                                   _vector(raw.get("tvec"), here, "pose_std tvec", 3)])
    return RigCamera(name, cal, rvec, tvec, pose_std)


def rig_from_json(data: dict, where: str = "rig") -> Rig:
    """A Rig from its JSON, every field checked (InputError naming it)."""
    if not is_rig(data):
        found = data.get("format") if isinstance(data, dict) else type(data).__name__
        raise InputError(f"{where} is not a {RIG_FORMAT} file (its format is {found!r})")
    entries = _camera_entries(data, where)
    cameras = [_camera_from_json(entry, where, k == 0) for k, entry in enumerate(entries)]
    names = [c.name for c in cameras]
    instants = []
    for i, raw in enumerate(data.get("instants") or []):
        if not isinstance(raw, dict) or not isinstance(raw.get("name"), str) or not isinstance(raw.get("views"), dict):
            raise InputError(f"{where}: instant {i} must have a name and views {{camera: view name}}")
        unknown = [c for c in raw["views"] if c not in names]
        if unknown:
            raise InputError(f"{where}: instant {raw['name']!r} names camera {unknown[0]!r}, which the rig does not have")
        here = f"{where}: instant {raw['name']!r}"
        pose_std = _vector(raw["pose_std"], here, "pose_std", 6) if raw.get("pose_std") is not None else None
        instants.append(Instant(raw["name"], {str(k): str(v) for k, v in raw["views"].items()},
                                _vector(raw.get("rvec"), here, "rvec", 3), _vector(raw.get("tvec"), here, "tvec", 3),
                                pose_std))
    pairing = data.get("pairing") if isinstance(data.get("pairing"), dict) else {}
    rms = data.get("rms_px")
    return Rig(cameras, instants, dict(pairing), float("nan") if rms is None else float(rms),
               [dict(r) for r in data.get("epipolar") or [] if isinstance(r, dict)],
               int(data.get("iterations", 0)), str(data.get("termination", "")),
               [str(w) for w in data.get("warnings") or []])


def save_rig(rig: Rig, path: str | os.PathLike) -> None:
    write_json(path, rig_to_json(rig))


def load_rig(path: str | os.PathLike) -> Rig:
    return rig_from_json(read_json(path, "the rig"), str(path))


def camera_calibration(data: dict, camera: str | None, where: str = "rig"):
    """The calibration of the rig camera `camera` in a rig file's JSON.

    Raises:
        InputError: no camera named (the message lists them and says --camera NAME), or an unknown one.
    """
    names = camera_names(data, where)
    if camera is None:
        raise InputError(f"{where} is a rig of {len(names)} cameras ({', '.join(names)}); choose one with "
                         f"--camera NAME, e.g. --camera {names[0]}")
    if camera not in names:
        raise InputError(f"{where} has no camera {camera!r}; its cameras are {', '.join(names)}")
    entries = _camera_entries(data, where)
    return _camera_from_json(entries[names.index(camera)], where, names.index(camera) == 0).calibration
