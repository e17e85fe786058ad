"""Detections and calibration results kept in the .blend as JSON text datablocks.

A text datablock saves and reloads with the file, users can read it in the Text Editor, and Build
Scene can run again from it without the photos. Two texts per calibration name:

- ``<name>.observations.json``: the detections (core/io.py's observations format) plus the photos that
  failed and why;
- ``<name>.calibration.json``: ``{"format": RESULT_FORMAT, "calibration": <calibration JSON>,
  "photos": {view name: absolute path}, "fidelity": [<row>, ...]}``. The fidelity rows are what each
  export target's lens conversion costs (exchange/fidelity.py), measured once when the result is
  stored, for the panel: ``{"target", "label", "badge", "trusted": [rms, max] or null, "frame": [rms,
  max]}`` in pixels, the worse of the two directions.
"""
from __future__ import annotations

import hashlib
import json
import math
from dataclasses import replace

import bpy

from ..core.errors import InputError
from ..core.io import (
    BLENDER_RESULT_FORMAT,
    calibration_and_photos_from_json,
    calibration_to_json,
    observations_from_json,
    observations_to_json,
)
from ..core.types import Calibration, Observations

RESULT_FORMAT = BLENDER_RESULT_FORMAT


def result_text_name(name: str) -> str:
    return f"{name}.calibration.json"


def observations_text_name(name: str) -> str:
    return f"{name}.observations.json"


def _write_text(text_name: str, data: dict) -> bpy.types.Text:
    text = bpy.data.texts.get(text_name) or bpy.data.texts.new(text_name)
    text.clear()
    text.write(json.dumps(data, indent=1, allow_nan=False) + "\n")
    return text


def _read_text(text_name: str, what: str) -> dict:
    text = bpy.data.texts.get(text_name)
    if text is None:
        raise InputError(f"this .blend has no {what} named {text_name!r}; run the earlier step first")
    try:
        return json.loads(text.as_string())
    except json.JSONDecodeError as error:
        raise InputError(f"the text {text_name!r} is not valid JSON any more (line {error.lineno}); "
                         "it may have been edited by hand") from None


def store_observations(name: str, obs: Observations, failures: dict[str, str], photos: dict[str, str]) -> None:
    """Keep detections; `failures` maps photo name -> reason, `photos` view name -> absolute path."""
    data = observations_to_json(obs)
    data["failures"] = dict(failures)
    data["photos"] = dict(photos)
    _write_text(observations_text_name(name), data)


def load_observations(name: str) -> tuple[Observations, dict[str, str], dict[str, str]]:
    """(observations, failures, photos) stored by store_observations."""
    data = _read_text(observations_text_name(name), "detections")
    where = f"text {observations_text_name(name)!r}"
    return observations_from_json(data, where), dict(data.get("failures", {})), dict(data.get("photos", {}))


def fidelity_rows(cal: Calibration) -> list[dict]:
    """The fidelity table of every export target as plain rows (module docstring); [] when the lens
    cannot be converted at all."""
    from ..core.errors import CalibrationError
    from ..exchange.fidelity import fidelity_table
    from .scene.clip_lens import trusted_region

    def pair(stats):
        return None if stats is None else [_finite_or_none(stats.rms), _finite_or_none(stats.worst)]

    if len(cal.board.object_points) == 0 and cal.views:  # nowhere to tell where the board was
        cal = replace(cal, views=[])
    try:
        rows = fidelity_table(cal, trusted_region(cal))
    except CalibrationError:
        return []
    return [{"target": r.target, "label": r.label, "badge": r.badge, "trusted": pair(r.trusted),
             "frame": pair(r.frame)} for r in rows]


def _finite_or_none(x: float):
    return float(x) if math.isfinite(x) else None  # a target that cannot invert a point: "fails"


def store_result(name: str, cal: Calibration, photos: dict[str, str]) -> bpy.types.Text:
    """Keep a calibration (and where each view's photo is, and its fidelity table) in the .blend.

    The fidelity table is measured again only when the calibration changed (it takes about a second).
    """
    calibration = calibration_to_json(cal)
    fidelity = None
    text = bpy.data.texts.get(result_text_name(name))
    if text is not None:
        try:
            old = json.loads(text.as_string())
            if old.get("calibration") == json.loads(json.dumps(calibration)) and "fidelity" in old:
                fidelity = old["fidelity"]
        except (json.JSONDecodeError, AttributeError):
            pass
    return _write_text(result_text_name(name), {
        "format": RESULT_FORMAT,
        "calibration": calibration,
        "photos": dict(photos),
        "fidelity": fidelity_rows(cal) if fidelity is None else fidelity,
    })


def load_fidelity(name: str) -> list[dict]:
    """The stored fidelity rows of the result `name` ([] when none are stored)."""
    text = bpy.data.texts.get(result_text_name(name))
    if text is None:
        return []
    try:
        rows = json.loads(text.as_string()).get("fidelity") or []
    except (json.JSONDecodeError, AttributeError):
        return []
    return [r for r in rows if isinstance(r, dict) and {"label", "badge", "frame"} <= set(r)]


def result_from_dict(data: dict, where: str) -> tuple[Calibration, dict[str, str]]:
    """(calibration, photos) from a stored result dict, or from a bare calibration JSON file's dict
    (whose photos are the ones it recorded when it was calibrated from photos)."""
    return calibration_and_photos_from_json(data, where)


def load_result(name: str) -> tuple[Calibration, dict[str, str]]:
    """(calibration, photos) stored by store_result."""
    text_name = result_text_name(name)
    return result_from_dict(_read_text(text_name, "calibration"), f"text {text_name!r}")


def has_result(name: str) -> bool:
    return result_text_name(name) in bpy.data.texts


def fingerprint(calibration_json: dict) -> str:
    """A short digest of a calibration's JSON (core/io.py's calibration format): equal for the same
    calibration, different after any change of the lens, the poses or the views."""
    text = json.dumps(calibration_json, sort_keys=True, allow_nan=False)
    return hashlib.sha1(text.encode()).hexdigest()[:16]


def calibration_fingerprint(cal: Calibration) -> str:
    """`fingerprint` of `cal` as store_result keeps it (so it equals `stored_fingerprint` after)."""
    return fingerprint(json.loads(json.dumps(calibration_to_json(cal), allow_nan=False)))


def stored_fingerprint(name: str) -> str | None:
    """`fingerprint` of the result stored for `name`, or None when there is none (or it is unreadable)."""
    text = bpy.data.texts.get(result_text_name(name))
    if text is None:
        return None
    try:
        calibration = json.loads(text.as_string()).get("calibration")
    except (json.JSONDecodeError, AttributeError):
        return None
    return fingerprint(calibration) if isinstance(calibration, dict) else None
