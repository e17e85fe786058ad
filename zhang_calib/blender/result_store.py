"""Detections and calibration results kept in the .blend as JSON text datablocks.

A text datablock saves and reloads with the file, users can read it in the Text Editor, and Build
Scene can run again from it without the photos. Two texts per calibration name:

- ``<name>.observations.json``: the detections (core/io.py's observations format) plus the photos that
  failed and why;
- ``<name>.calibration.json``: ``{"format": RESULT_FORMAT, "calibration": <calibration JSON>,
  "photos": {view name: absolute path}}``.
"""
from __future__ import annotations

import json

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


def store_result(name: str, cal: Calibration, photos: dict[str, str]) -> bpy.types.Text:
    """Keep a calibration (and where each view's photo is) in the .blend."""
    return _write_text(result_text_name(name), {
        "format": RESULT_FORMAT,
        "calibration": calibration_to_json(cal),
        "photos": dict(photos),
    })


def result_from_dict(data: dict, where: str) -> tuple[Calibration, dict[str, str]]:
    """(calibration, photos) from a stored result dict, or from a bare calibration JSON file's dict."""
    return calibration_and_photos_from_json(data, where)


def load_result(name: str) -> tuple[Calibration, dict[str, str]]:
    """(calibration, photos) stored by store_result."""
    text_name = result_text_name(name)
    return result_from_dict(_read_text(text_name, "calibration"), f"text {text_name!r}")


def has_result(name: str) -> bool:
    return result_text_name(name) in bpy.data.texts
