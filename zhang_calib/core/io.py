"""Reading and writing observations and calibration results as JSON (docs/formats.md)."""
from __future__ import annotations

import itertools
import math
import os
from typing import Any

import numpy as np

from .lens import image_circle
from .lens.distortion import MODELS
from .errors import InputError
from .files import fixed_point_texts, read_json, repeated_texts, write_json
from .types import Board, Calibration, Observations, View, ViewResult
from .validation import check_calibration, check_image_size

OBSERVATIONS_FORMAT = "zhang_calib.observations/1"
CALIBRATION_FORMAT = "zhang_calib.calibration/1"
#: What a .blend stores (blender/result_store.py): {"format", "calibration": <calibration JSON>,
#: "photos": {view name: path}}; every reader of a calibration takes it too.
BLENDER_RESULT_FORMAT = "zhang_calib.blender_result/1"
_NUMBER_TYPES = {int, float}


def _read_json(path: str | os.PathLike, expected_format: str) -> dict[str, Any]:
    data = read_json(path)
    if not isinstance(data, dict) or data.get("format") != expected_format:
        found = data.get("format") if isinstance(data, dict) else type(data).__name__
        raise InputError(f"{path} is not a {expected_format} file (its format is {found!r})")
    return data


def _board_to_json(board: Board) -> dict[str, Any]:
    out: dict[str, Any] = {"object_points": board.object_points.tolist()}
    if board.spec:
        out["spec"] = board.spec
    return out


def _numbers(value: Any, where: str, field: str, columns: int | None = None) -> np.ndarray:
    """A JSON list (of lists) of numbers as a float array: no strings, booleans or nulls.

    Args:
        columns: each row must hold this many numbers ((N, columns) result); None for a flat list.
    """
    shape = "a list of [x, y] pairs" if columns == 2 else (
        f"a list of rows of {columns} numbers" if columns else "a list of numbers")
    if not isinstance(value, list) or (columns and not set(map(type, value)) <= {list}
                                       and not all(isinstance(row, list) for row in value)):
        raise InputError(f"{where}: {field} must be {shape}, not {type(value).__name__}")
    flat = list(itertools.chain.from_iterable(value)) if columns else value
    # The types present are gathered in C first: an isinstance loop over 400 views' points is slow.
    if not set(map(type, flat)) <= _NUMBER_TYPES:
        for x in flat:
            if isinstance(x, bool) or not isinstance(x, (int, float)):
                raise InputError(f"{where}: {field} must hold numbers only, not {x!r}")
    if columns:
        if value and set(map(len, value)) != {columns}:
            raise InputError(f"{where}: {field} must be {shape}")
        array = np.array(flat, dtype=float).reshape(-1, columns)  # a flat list converts faster than nested ones
    else:
        array = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(array)):
        raise InputError(f"{where}: {field} must hold finite numbers (no NaN or infinity)")
    return array


def _whole_numbers(value: Any, where: str, field: str) -> np.ndarray:
    """A JSON list of whole numbers (ids) as an int array: 0.9 is not an id."""
    if not isinstance(value, list):
        raise InputError(f"{where}: {field} must be a list of whole numbers, not {type(value).__name__}")
    if not set(map(type, value)) <= {int}:
        for x in value:
            if isinstance(x, bool) or not isinstance(x, int):
                raise InputError(f"{where}: {field} must hold whole numbers only, not {x!r}")
    return np.asarray(value, dtype=int).reshape(-1)


def _image_size(data: dict, where: str) -> tuple[int, int]:
    if "image_size" not in data:
        raise InputError(f"{where}: image_size [W, H] is missing")
    return check_image_size(tuple(data["image_size"]) if isinstance(data["image_size"], list) else data["image_size"],
                            f"{where}: image_size")


def _views(data: dict, where: str) -> list[dict]:
    views = data.get("views") or []
    if not isinstance(views, list) or not all(isinstance(v, dict) for v in views):
        raise InputError(f"{where}: views must be a list of objects, one per view")
    return views


def _photos(data: dict, where: str) -> dict[str, str]:
    photos = data.get("photos") or {}
    if not isinstance(photos, dict) or not all(isinstance(k, str) and isinstance(v, str) for k, v in photos.items()):
        raise InputError(f"{where}: photos must be an object of view name: file path")
    return dict(photos)


def _image_circle(data: dict, where: str) -> dict | None:
    try:
        return image_circle.check(data.get("image_circle"), f"{where}: image_circle")
    except ValueError as error:
        raise InputError(str(error)) from None


def _view_name(raw: dict, i: int, where: str) -> str:
    name = raw.get("name", f"view{i}")
    if not isinstance(name, str) or not name:
        raise InputError(f"{where}: view {i}'s name must be text, not {name!r}")
    return name


def _board_from_json(data: Any, where: str) -> Board:
    if not isinstance(data, dict) or "object_points" not in data:
        raise InputError(f"{where}: board.object_points must be a list of [X, Y] pairs")
    points = _numbers(data["object_points"], where, "board.object_points", 2)
    spec = data.get("spec")
    if spec is not None:  # checked now, not when a scene is built from it much later
        from .patterns import BoardSpec

        BoardSpec.from_json(spec, f"{where}: board.spec")
    return Board(points, spec)


def observations_to_json(obs: Observations) -> dict[str, Any]:
    return {
        "format": OBSERVATIONS_FORMAT,
        "image_size": [int(obs.image_size[0]), int(obs.image_size[1])],
        "board": _board_to_json(obs.board),
        "views": [
            {
                "name": v.name,
                "image_points": v.image_points.tolist(),
                "point_ids": v.point_ids.tolist(),
                **({"point_std_px": v.point_std_px.tolist()} if v.point_std_px is not None else {}),
            }
            for v in obs.views
        ],
        **({"photos": dict(obs.photos)} if obs.photos else {}),
        **({"image_circle": dict(obs.image_circle)} if obs.image_circle else {}),
    }


def _every_view_arrays(raws: list[dict]) -> tuple[list, list] | None:
    """(each view's image points (n_i, 2), each view's point ids or None where it gives none), checked
    and converted for all views at once: the types gathered in C over every view's numbers, one
    conversion. None when some view's would be refused (or are not plainly lists): each view is then
    read on its own, in order, for the message naming the first problem (`_numbers`, `_whole_numbers`)."""
    if not all(type(raw.get("image_points")) is list for raw in raws):
        return None
    rows = list(itertools.chain.from_iterable(raw["image_points"] for raw in raws))
    if not set(map(type, rows)) <= {list} or (rows and set(map(len, rows)) != {2}):
        return None
    flat = list(itertools.chain.from_iterable(rows))
    given = [raw.get("point_ids") for raw in raws]
    lists = [ids for ids in given if ids is not None]
    if not all(type(ids) is list for ids in lists):
        return None
    every = list(itertools.chain.from_iterable(lists))
    if not (set(map(type, flat)) <= _NUMBER_TYPES and set(map(type, every)) <= {int}):
        return None
    try:
        points, ids = np.array(flat, dtype=float).reshape(-1, 2), np.array(every, dtype=int)
    except (OverflowError, ValueError):  # an integer beyond what numpy holds: each view's own message
        return None
    if not np.all(np.isfinite(points)):
        return None
    points = np.split(points, np.cumsum([len(raw["image_points"]) for raw in raws])[:-1]) if raws else []
    by_view = iter(np.split(ids, np.cumsum([len(i) for i in lists])[:-1]) if lists else [])
    return points, [None if i is None else next(by_view) for i in given]


def observations_from_json(data: dict[str, Any], where: str = "observations") -> Observations:
    """Observations from their JSON, every field checked for its type (InputError naming the field)."""
    width, height = _image_size(data, where)
    board = _board_from_json(data.get("board"), where)
    views = []
    raws = _views(data, where)
    known = _every_view_arrays(raws)
    for i, raw in enumerate(raws):
        name = _view_name(raw, i, where)
        if "image_points" not in raw:
            raise InputError(f"{where}: view {name!r} has no list of [u, v] image_points")
        points = _numbers(raw["image_points"], where, f"view {name!r} image_points", 2) if known is None \
            else known[0][i]
        if raw.get("point_ids") is not None:
            ids = _whole_numbers(raw["point_ids"], where, f"view {name!r} point_ids") if known is None \
                else known[1][i]
        else:
            if len(points) != len(board.object_points):
                raise InputError(
                    f"{where}: view {name!r} has {len(points)} points and no point_ids, but the board "
                    f"has {len(board.object_points)}; give point_ids or all the board's points"
                )
            ids = np.arange(len(points))
        std = None
        if raw.get("point_std_px") is not None:
            std = _numbers(raw["point_std_px"], where, f"view {name!r} point_std_px")
            if len(std) != len(points) or not np.all(std > 0):
                raise InputError(f"{where}: view {name!r} point_std_px must hold one positive number per image point")
        views.append(View(name, points, ids, std))
    return Observations((width, height), board, views, _photos(data, where), _image_circle(data, where))


def save_observations(obs: Observations, path: str | os.PathLike) -> None:
    write_json(path, observations_to_json(obs))


def load_observations(path: str | os.PathLike) -> Observations:
    return observations_from_json(_read_json(path, OBSERVATIONS_FORMAT), str(path))


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


#: A result file's residuals are written to this many decimals of a pixel (docs/formats.md): they are
#: derived figures, and corners are found to a hundredth of a pixel at best.
RESIDUAL_DECIMALS = 6


def calibration_to_json(cal: Calibration, residual_decimals: int | None = None) -> dict[str, Any]:
    """The calibration as JSON data (docs/formats.md). With `residual_decimals`, each view's residuals
    are the JSON text of them rounded to that many decimals (files.fixed_point_texts), and their point ids
    and inlier flags their JSON text too (made once for the views that share them), for `write_json`;
    else lists of the numbers themselves."""
    texts = residual_decimals is not None and bool(cal.views)
    residuals = fixed_point_texts([v.residuals for v in cal.views], residual_decimals) if texts else None
    ids = repeated_texts([v.point_ids for v in cal.views]) if texts else None
    inliers = repeated_texts([v.inlier for v in cal.views]) if texts else None
    out: dict[str, Any] = {
        "format": CALIBRATION_FORMAT,
        "image_size": [int(cal.image_size[0]), int(cal.image_size[1])],
        "model": cal.model,
        "K": np.asarray(cal.K).tolist(),
        "distortion": {k: float(v) for k, v in cal.distortion.items()},
        "board": _board_to_json(cal.board),
        "rms_px": _finite(cal.rms_px),  # null when unknown (an imported OpenCV file may not say)
        "std": {k: _finite(v) for k, v in cal.std.items()},
        "views": [
            {
                "name": v.name,
                "rvec": np.asarray(v.rvec).tolist(),
                "tvec": np.asarray(v.tvec).tolist(),
                "rms_px": float(v.rms_px),
                "point_ids": np.asarray(v.point_ids).tolist() if ids is None else ids[i],
                "residuals": np.asarray(v.residuals).tolist() if residuals is None else residuals[i],
                "inlier": np.asarray(v.inlier).tolist() if inliers is None else inliers[i],
                **({"pose_std": np.asarray(v.pose_std).tolist()} if v.pose_std is not None else {}),
            }
            for i, v in enumerate(cal.views)
        ],
        "closed_form": {
            "K": np.asarray(cal.closed_form["K"]).tolist(),
            "distortion": {k: float(v) for k, v in cal.closed_form["distortion"].items()},
        },
        "iterations": int(cal.iterations),
        "termination": cal.termination,
        "rejected": [[name, int(pid)] for name, pid in cal.rejected],
        "warnings": list(cal.warnings),
        "options": cal.options,
    }
    if cal.theta_deg is not None:
        out["theta_deg"] = float(cal.theta_deg)
    if cal.rms_px_all is not None:
        out["rms_px_all"] = _finite(cal.rms_px_all)
    if cal.quality is not None:
        out["quality"] = cal.quality
    if cal.photos:
        out["photos"] = dict(cal.photos)
    return out


def _view_result(raw: dict, i: int, where: str) -> ViewResult:
    name = _view_name(raw, i, where)
    for key in ("rvec", "tvec"):
        if key not in raw:
            raise InputError(f"{where}: view {name!r} has no {key} (3 numbers)")
    rvec = _numbers(raw["rvec"], where, f"view {name!r} rvec")
    tvec = _numbers(raw["tvec"], where, f"view {name!r} tvec")
    if rvec.shape != (3,) or tvec.shape != (3,):
        raise InputError(f"{where}: view {name!r} rvec and tvec must hold 3 numbers each")
    ids = _whole_numbers(raw.get("point_ids", []), where, f"view {name!r} point_ids")
    residuals = (_numbers(raw["residuals"], where, f"view {name!r} residuals", 2) if "residuals" in raw
                 else np.zeros((len(ids), 2)))
    inlier = raw.get("inlier", [True] * len(ids))
    if not isinstance(inlier, list) or not set(map(type, inlier)) <= {bool}:
        raise InputError(f"{where}: view {name!r} inlier must be a list of true/false")
    if len(residuals) != len(ids) or len(inlier) != len(ids):
        raise InputError(f"{where}: view {name!r} needs one residual and one inlier flag per point id")
    rms = raw.get("rms_px")
    return ViewResult(
        name=name, rvec=rvec, tvec=tvec,
        rms_px=float("nan") if rms is None else float(_numbers([rms], where, f"view {name!r} rms_px")[0]),
        point_ids=ids, residuals=residuals, inlier=np.asarray(inlier, dtype=bool),
        pose_std=_numbers(raw["pose_std"], where, f"view {name!r} pose_std") if "pose_std" in raw else None,
    )


def calibration_from_json(data: dict[str, Any], where: str = "calibration") -> Calibration:
    """A calibration from its JSON, every field checked (InputError naming it), and the camera it
    describes checked too (validation.check_calibration)."""
    width, height = _image_size(data, where)
    model = data.get("model")
    if not isinstance(model, str) or model not in MODELS:
        raise InputError(f"{where}: unknown distortion model {model!r}; we know {', '.join(MODELS)}")
    if "K" not in data:
        raise InputError(f"{where}: K (3x3) is missing")
    K = _numbers(data["K"], where, "K", 3)
    if K.shape != (3, 3):
        raise InputError(f"{where}: K must be a 3x3 matrix")
    raw_distortion = data.get("distortion") or {}
    if not isinstance(raw_distortion, dict):
        raise InputError(f"{where}: distortion must be an object of name: value")
    distortion = {str(k): float(_numbers([v], where, f"distortion {k}")[0]) for k, v in raw_distortion.items()}
    unknown = set(distortion) - set(MODELS[model])
    if unknown:
        raise InputError(f"{where}: model {model!r} has no coefficient(s) {', '.join(sorted(unknown))}")
    missing = [n for n in MODELS[model] if n not in distortion]
    if missing:
        # A zero would be a guess: a truncated or hand-edited file would load as another lens.
        raise InputError(f"{where}: distortion is missing {', '.join(missing)} of model {model!r}")
    board = _board_from_json(data["board"], where) if data.get("board") else Board(np.zeros((0, 2)))
    views = [_view_result(raw, i, where) for i, raw in enumerate(_views(data, where))]
    closed = data.get("closed_form") or {}
    cal = Calibration(
        image_size=(width, height),
        model=model,
        K=K,
        distortion={n: distortion[n] for n in MODELS[model]},
        board=board,
        rms_px=float("nan") if data.get("rms_px") is None else float(data["rms_px"]),
        std={k: (float("nan") if v is None else float(v)) for k, v in (data.get("std") or {}).items()},
        views=views,
        closed_form={
            "K": np.asarray(closed.get("K", K), dtype=float),
            "distortion": dict(closed.get("distortion", {})),
        },
        theta_deg=data.get("theta_deg"),
        iterations=int(data.get("iterations", 0)),
        termination=str(data.get("termination", "")),
        rejected=[(str(n), int(p)) for n, p in data.get("rejected", [])],
        warnings=list(data.get("warnings", [])),
        options=dict(data.get("options", {})),
        rms_px_all=None if data.get("rms_px_all") is None else float(data["rms_px_all"]),
        quality=data.get("quality"),
        photos=_photos(data, where),
    )
    check_calibration(cal, where)
    return cal


def save_calibration(cal: Calibration, path: str | os.PathLike) -> None:
    """Write the result file: every number as it is, but the residuals to RESIDUAL_DECIMALS decimals."""
    write_json(path, calibration_to_json(cal, RESIDUAL_DECIMALS))


def load_calibration(path: str | os.PathLike) -> Calibration:
    return calibration_from_json(_read_json(path, CALIBRATION_FORMAT), str(path))


def calibration_and_photos_from_json(data: Any, where: str = "calibration") -> tuple[Calibration, dict[str, str]]:
    """(calibration, {view name: photo path}) from our calibration JSON or a .blend's stored result.

    Raises:
        InputError: another kind of file (an observations file: "calibrate first"), or a bad calibration.
    """
    found = data.get("format") if isinstance(data, dict) else type(data).__name__
    if found == BLENDER_RESULT_FORMAT:
        cal = calibration_from_json(data.get("calibration") or {}, where)
        return cal, _photos(data, where) or dict(cal.photos)
    if found == CALIBRATION_FORMAT:
        cal = calibration_from_json(data, where)
        return cal, dict(cal.photos)
    hint = "; calibrate first" if found == OBSERVATIONS_FORMAT else ""
    raise InputError(f"{where} is a {found!r} file, not a calibration ({CALIBRATION_FORMAT}){hint}")
