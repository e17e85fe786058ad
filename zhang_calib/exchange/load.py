"""Open or save a calibration in any format we understand, chosen by content and file name.

Reads ours (zhang_calib.calibration/1), OpenCV's FileStorage (YAML, JSON, XML), our Nuke scripts (.nk),
3DE lens files (.txt) and COLMAP text models (a folder or its cameras.txt). The export formats and their
writers are one table, exchange/formats.py.
"""
from __future__ import annotations

import os
from pathlib import Path

from ..core.errors import InputError
from ..core.files import read_json
from ..core.io import calibration_and_photos_from_json
from ..core.rig.rig_file import camera_calibration, is_rig, is_rig_file
from ..core.types import Calibration
from .opencv_files import read_opencv


def load_any(path: str | os.PathLike, camera: str | None = None) -> Calibration:
    """Read our JSON, an OpenCV YAML/JSON/XML calibration, a Nuke script, a 3DE lens or a COLMAP model;
    from a rig file (calibrate-rig's), the calibration of the camera called `camera`.

    A .json file is ours if its "format" says zhang_calib.calibration/1, else it is read as OpenCV's.
    A .txt file is read as a 3DE lens file; a folder (or a file called cameras.txt) as a COLMAP model.
    Raises:
        InputError: unreadable, unknown suffix, or a model we cannot represent.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if camera is not None and not is_rig_file(path):
        raise InputError(f"--camera {camera} chooses a camera of a rig file (calibrate-rig's); {path} is not one")
    if path.is_dir() or path.name == "cameras.txt":
        from .colmap import read_colmap

        return read_colmap(path)
    if suffix == ".nk":
        from .nuke import read_nuke

        return read_nuke(path)
    if suffix == ".txt":
        from .tde import looks_like_tde_lens, read_tde_lens

        if not path.is_file():
            raise InputError(f"{path}: cannot tell what it is: no such file")
        if path.read_bytes().startswith(b"zhang_calib calibration summary"):
            raise InputError(f"{path} is a text summary, for people; read the calibration .json it was made from")
        if not looks_like_tde_lens(path):
            raise InputError(f"{path}: cannot tell what this .txt is; the .txt we read is a 3DE lens file")
        return read_tde_lens(path)
    if suffix == ".json":
        try:
            head = read_json(path)
        except InputError as error:
            # FileStorage's own JSON may carry // comments; let OpenCV have a go before giving up.
            if not path.is_file():
                raise
            try:
                return read_opencv(path)
            except InputError:
                raise error from None
        if is_rig(head):
            return camera_calibration(head, camera, str(path))
        if isinstance(head, dict) and "format" in head:
            return calibration_and_photos_from_json(head, str(path))[0]
        if not isinstance(head, dict):
            raise InputError(f"{path} is not a calibration: it holds a JSON {type(head).__name__}, not an object")
        return read_opencv(path)
    if suffix in (".yaml", ".yml", ".xml"):
        return read_opencv(path)
    raise InputError(
        f"{path}: a calibration file is our .json, OpenCV's .yaml/.yml/.json/.xml, a Nuke .nk, a 3DE lens .txt "
        f"or a COLMAP folder; cannot tell what {suffix or 'a file without a suffix'} is"
    )

