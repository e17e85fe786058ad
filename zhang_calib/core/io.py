"""Reading and writing observations and calibration results as JSON (docs/formats.md)."""
from __future__ import annotations

import math
import os
from typing import Any

import numpy as np

from .distortion import MODELS
from .errors import InputError
from .files import read_json, write_json
from .types import Board, Calibration, Observations, View, ViewResult

OBSERVATIONS_FORMAT = "zhang_calib.observations/1"
CALIBRATION_FORMAT = "zhang_calib.calibration/1"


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


def _board_from_json(data: Any, where: str) -> Board:
    try:
        points = np.asarray(data["object_points"], dtype=float)
    except (KeyError, TypeError, ValueError):
        raise InputError(f"{where}: board.object_points must be a list of [X, Y] pairs") from None
    if points.size == 0:  # a calibration imported from another tool has no board
        points = points.reshape(0, 2)
    if points.ndim != 2 or points.shape[1] != 2:
        raise InputError(f"{where}: board.object_points must be a list of [X, Y] pairs")
    return Board(points, data.get("spec"))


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
            }
            for v in obs.views
        ],
    }


def observations_from_json(data: dict[str, Any], where: str = "observations") -> Observations:
    try:
        width, height = (int(x) for x in data["image_size"])
    except (KeyError, TypeError, ValueError):
        raise InputError(f"{where}: image_size must be [W, H]") from None
    board = _board_from_json(data.get("board"), where)
    views = []
    for i, raw in enumerate(data.get("views") or []):
        name = str(raw.get("name", f"view{i}"))
        try:
            points = np.asarray(raw["image_points"], dtype=float)
        except (KeyError, TypeError, ValueError):
            raise InputError(f"{where}: view {name!r} has no list of [u, v] image_points") from None
        if points.ndim != 2 or points.shape[1] != 2:
            raise InputError(f"{where}: view {name!r} image_points must be [u, v] pairs")
        if "point_ids" in raw and raw["point_ids"] is not None:
            ids = np.asarray(raw["point_ids"], dtype=int)
        else:
            if len(points) != len(board.object_points):
                raise InputError(
                    f"{where}: view {name!r} has {len(points)} points and no point_ids, but the board "
                    f"has {len(board.object_points)}; give point_ids or all the board's points"
                )
            ids = np.arange(len(points))
        views.append(View(name, points, ids))
    return Observations((width, height), board, views)


def save_observations(obs: Observations, path: str | os.PathLike) -> None:
    write_json(path, observations_to_json(obs))


def load_observations(path: str | os.PathLike) -> Observations:
    return observations_from_json(_read_json(path, OBSERVATIONS_FORMAT), str(path))


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def calibration_to_json(cal: Calibration) -> dict[str, Any]:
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
                "point_ids": np.asarray(v.point_ids).tolist(),
                "residuals": np.asarray(v.residuals).tolist(),
                "inlier": np.asarray(v.inlier).tolist(),
                **({"pose_std": np.asarray(v.pose_std).tolist()} if v.pose_std is not None else {}),
            }
            for v in cal.views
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
    return out


def calibration_from_json(data: dict[str, Any], where: str = "calibration") -> Calibration:
    try:
        width, height = (int(x) for x in data["image_size"])
        model = str(data["model"])
        K = np.asarray(data["K"], dtype=float)
        distortion = {str(k): float(v) for k, v in (data.get("distortion") or {}).items()}
    except (KeyError, TypeError, ValueError):
        raise InputError(f"{where}: needs image_size [W, H], model, K (3x3) and distortion") from None
    if model not in MODELS:
        raise InputError(f"{where}: unknown distortion model {model!r}; we know {', '.join(MODELS)}")
    if K.shape != (3, 3) or not np.all(np.isfinite(K)):
        raise InputError(f"{where}: K must be a finite 3x3 matrix")
    unknown = set(distortion) - set(MODELS[model])
    if unknown:
        raise InputError(f"{where}: model {model!r} has no coefficient(s) {', '.join(sorted(unknown))}")
    board = _board_from_json(data["board"], where) if data.get("board") else Board(np.zeros((0, 2)))
    views = []
    for raw in data.get("views") or []:
        ids = np.asarray(raw.get("point_ids", []), dtype=int)
        residuals = np.asarray(raw.get("residuals", np.zeros((len(ids), 2))), dtype=float).reshape(-1, 2)
        inlier = np.asarray(raw.get("inlier", np.ones(len(ids), bool)), dtype=bool)
        views.append(
            ViewResult(
                name=str(raw["name"]),
                rvec=np.asarray(raw["rvec"], dtype=float),
                tvec=np.asarray(raw["tvec"], dtype=float),
                rms_px=float(raw.get("rms_px", float("nan"))),
                point_ids=ids,
                residuals=residuals,
                inlier=inlier,
                pose_std=np.asarray(raw["pose_std"], dtype=float) if "pose_std" in raw else None,
            )
        )
    closed = data.get("closed_form") or {}
    return Calibration(
        image_size=(width, height),
        model=model,
        K=K,
        distortion={n: distortion.get(n, 0.0) for n in MODELS[model]},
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
    )


def save_calibration(cal: Calibration, path: str | os.PathLike) -> None:
    write_json(path, calibration_to_json(cal))


def load_calibration(path: str | os.PathLike) -> Calibration:
    return calibration_from_json(_read_json(path, CALIBRATION_FORMAT), str(path))
