"""Photos of two cameras given to a one-camera calibration: refused, or warned about, never averaged.

A single-camera calibration of two cameras' photos returns one lens between the two (a principal point
between theirs, a focal length between theirs) that fits neither, with nothing to say so. Three signs
give two cameras away, from the cheapest:

1. **Names** (`check_names`, before any work): the inputs are sibling folders named like a rig's cameras
   (left/ and right/, cam0/ and cam1/), or a folder's photos fall into groups named so (left01.jpg ...
   right01.jpg ..., as OpenCV's stereo samples are). Refused, with the rig command to use.
2. **Sizes** (`check_sizes`, after detection): one folder's photos are all of one size and another's
   all of another (not merely turned on their side). Refused the same way.
3. **The residuals** (`split_warning`, after the calibration): where the views come in groups (folders
   or name prefixes), each group is calibrated alone; intrinsics that differ by many standard
   deviations are two lenses. Warned about, with the figures.
"""
from __future__ import annotations

import os
import re
from collections import defaultdict
from pathlib import Path

from ..errors import InputError
from ..files import sequence_parts

#: Names a rig's cameras go by: left/right, l/r, cam0, camera1, cam_2, c3 (any case).
CAMERA_NAME = re.compile(r"^(left|right|l|r|(cam|camera|c)[-_]?\d+)$", re.IGNORECASE)
#: A group's differences beyond this many standard deviations are two lenses, not noise.
SPLIT_SIGMAS = 5.0
#: ... and beyond this many pixels (so a very precise calibration does not warn about a tenth of a pixel).
SPLIT_MIN_PX = 1.0
#: Each group needs this many views to be calibrated alone.
MIN_GROUP_VIEWS = 4


def looks_like_camera(name: str) -> bool:
    return bool(CAMERA_NAME.match(name.strip()))


def _prefix(file_name: str) -> str | None:
    """The name part before the number (left07.jpg -> left), stripped of separators; None without one."""
    parts = sequence_parts(file_name)
    return parts[0].rstrip("-_ .") if parts else None


def _rig_hint(labels: list[str]) -> str:
    folders = " ".join(labels)
    return (f"calibrate them together as a rig: python -m zhang_calib calibrate-rig {folders} --pattern ... "
            "-o rig.json (docs/rigs.md), or each on its own")


def _listed(path: Path) -> list[str]:
    try:
        return sorted(p.name for p in path.iterdir() if p.is_file() and not p.name.startswith("."))
    except OSError:
        return []


def check_names(inputs: list[str | os.PathLike]) -> None:
    """Refuse inputs whose names say they are two or more cameras (module docstring, 1).

    Raises:
        InputError: two or more input folders named like a rig's cameras, or one folder whose photos'
            name prefixes are (left01.jpg and right01.jpg).
    """
    paths = [Path(p) for p in inputs]
    folders = [p for p in paths if p.is_dir()]
    named = [p.name or p.resolve().name for p in folders]
    if len(folders) >= 2 and all(looks_like_camera(n) for n in named) and len({n.lower() for n in named}) >= 2:
        shown = [str(p).rstrip("/") + "/" for p in folders]
        raise InputError(f"{' and '.join(shown)} look like the folders of {len(folders)} cameras (their names); one "
                         f"calibration of them would average {len(folders)} lenses into one that fits none: "
                         f"{_rig_hint([str(p) for p in folders])}. If they really are one camera, give --one-camera")
    files = [p.name for p in paths if p.is_file()] + [n for f in folders for n in _listed(f)]
    prefixes = sorted({prefix for prefix in (_prefix(n) for n in files) if prefix})
    cameras = [p for p in prefixes if looks_like_camera(p)]
    if len(cameras) >= 2:
        raise InputError(f"the photos are named like {len(cameras)} cameras' ({', '.join(c + '*' for c in cameras)}); "
                         "one calibration of them would average the lenses into one that fits none: put each "
                         "camera's photos in a folder of its own and calibrate them together as a rig with "
                         "calibrate-rig (docs/rigs.md), or calibrate each camera on its own. If they really are one "
                         "camera, give --one-camera")


def check_sizes(records) -> None:
    """Refuse photos whose folders each hold one size, and different ones (module docstring, 2).

    Args:
        records: detection's PhotoRecords (core/views.py): path and image_size are read.
    Raises:
        InputError: naming the folders and their sizes.
    """
    sizes = defaultdict(set)
    for record in records:
        if record.image_size is not None:
            sizes[str(Path(record.path).parent)].add(tuple(record.image_size))
    single = {folder: next(iter(s)) for folder, s in sizes.items() if len(s) == 1}
    if len(single) < 2 or len(single) != len(sizes):
        return
    distinct = set(single.values())
    first = next(iter(distinct))
    turned = distinct == {first, (first[1], first[0])}  # one camera held both ways: EXIF turns the photos
    if len(distinct) < 2 or turned:
        return
    listed = ", ".join(f"{folder}/ {w} x {h}" for folder, (w, h) in single.items())
    raise InputError(f"the photos are of {len(distinct)} sizes, one per folder ({listed}): that is {len(single)} cameras, "
                     f"and one calibration would use only the photos of one size: {_rig_hint(list(single))}")


def view_groups(obs) -> dict[str, list[int]]:
    """{group label: view indices}: by the photos' folders, else by the views' name prefixes; {} when the
    views form one group."""
    by_folder = defaultdict(list)
    for i, view in enumerate(obs.views):
        path = obs.photos.get(view.name)
        by_folder[str(Path(path).parent) if path else ""].append(i)
    if len(by_folder) >= 2 and "" not in by_folder:
        return dict(by_folder)
    by_prefix = defaultdict(list)
    for i, view in enumerate(obs.views):
        prefix = _prefix(os.path.basename(view.name.rpartition("#")[0] or view.name))
        by_prefix[prefix or ""].append(i)
    return dict(by_prefix) if len(by_prefix) >= 2 else {}


def split_warning(obs, cal, calibrate_group) -> str | None:
    """A sentence when the views' groups (`view_groups`) calibrate to different lenses, else None.

    Args:
        obs: the observations; cal: their calibration.
        calibrate_group: (Observations) -> Calibration with the calibration's model (the caller's solve).
    """
    from ..types import Observations

    groups = {label: idx for label, idx in view_groups(obs).items() if len(idx) >= MIN_GROUP_VIEWS}
    if len(groups) < 2:
        return None
    alone = {}
    for label, idx in groups.items():
        subset = Observations(obs.image_size, obs.board, [obs.views[i] for i in idx], obs.photos)
        try:
            alone[label] = calibrate_group(subset)
        except Exception:  # noqa: BLE001 (a group too weak to calibrate alone says nothing either way)
            continue
    if len(alone) < 2:
        return None
    worst = None
    labels = list(alone)
    for i, a in enumerate(labels):
        for b in labels[i + 1:]:
            for name, value in (("fx", lambda c: c.fx), ("fy", lambda c: c.fy), ("cx", lambda c: c.cx), ("cy", lambda c: c.cy)):
                ca, cb = alone[a], alone[b]
                sigma = (ca.std.get(name, 0.0) ** 2 + cb.std.get(name, 0.0) ** 2) ** 0.5
                diff = abs(value(ca) - value(cb))
                if sigma > 0 and diff > SPLIT_MIN_PX and diff / sigma > SPLIT_SIGMAS:
                    if worst is None or diff / sigma > worst[0]:
                        worst = (diff / sigma, name, a, b, value(ca), value(cb), diff)
    if worst is None:
        return None
    z, name, a, b, va, vb, diff = worst
    return (f"the photos of {a or 'one group'} and {b or 'another'} look like two cameras: calibrated apart, their {name} "
            f"is {va:.1f} and {vb:.1f} px, {diff:.1f} px ({z:.0f} sigma) apart, so this one lens fits neither; "
            f"{_rig_hint([a, b])}")
