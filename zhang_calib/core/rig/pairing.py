"""Which views the rig's cameras took at one instant: the pairing rule, stated once.

Each camera's views are named as detection named them (core/views.py: photos by file name, a clip's
frames `clip.mp4#0120`). An instant is the views that share a key:

- ``number`` (the default): the last run of digits in the file name: left07.jpg and right07.jpg
  (and cam1/07.png) are instant 7; a clip's frame number for clips, so two clips recorded in sync
  pair frame by frame.
- ``stem``: the whole file name without its extension: cam0/1403636579763555584.png and
  cam1/1403636579763555584.png.
- ``timestamp``: the file name's number is a time in nanoseconds (the EuRoC, Kalibr and ROS bag
  exports' naming); views within `max_offset_ms` of each other are one instant, each camera at most
  once.

A camera need not see every instant; an instant seen by one camera still refines that camera's lens.
"""
from __future__ import annotations

import os
from dataclasses import dataclass

from ..errors import InputError
from ..files import sequence_parts

RULES = ("number", "stem", "timestamp")
DEFAULT_RULE = "number"
#: Views of one instant may be this far apart under the timestamp rule, milliseconds: half a frame at 100
#: frames a second.
DEFAULT_MAX_OFFSET_MS = 5.0


@dataclass
class Pairing:
    """What the rule made of the views.

    Attributes:
        instants: [(instant name, {camera name: view name})], in order of the key.
        rule: the rule's name; max_offset_ms: its tolerance (timestamp only).
    """

    instants: list[tuple[str, dict[str, str]]]
    rule: str
    max_offset_ms: float | None = None

    def to_json(self) -> dict:
        out = {"rule": self.rule}
        if self.max_offset_ms is not None:
            out["max_offset_ms"] = self.max_offset_ms
        return out


def _file_part(view_name: str) -> str:
    """The part of a view name the rules read: the file name, or a clip frame's number."""
    clip, sep, frame = view_name.rpartition("#")
    return frame if sep else os.path.basename(view_name)


def _number(view_name: str, camera: str) -> tuple[int, str]:
    """(the number, its digits as written) of a view name: the last digits before the extension."""
    part = _file_part(view_name)
    name = part if os.path.splitext(part)[1] else part + ".x"  # a clip frame, or a name without extension
    parts = sequence_parts(name)
    if parts is None:
        raise InputError(f"camera {camera}'s view {view_name!r} has no number in its name, so it cannot be paired "
                         "by number; pair by --pair stem, or name the photos left01.jpg, right01.jpg ...")
    prefix, number, digits, _ = parts
    return number, name[len(prefix):len(prefix) + digits]


def _stem(view_name: str) -> str:
    return os.path.splitext(_file_part(view_name))[0]


def _keyed(cameras: list[tuple[str, list[str]]], key_of) -> dict[str, dict]:
    """{camera: {key: (sort key, label, view name)}}, one view per key and camera."""
    out = {}
    for camera, views in cameras:
        keyed: dict = {}
        for view in views:
            sort_key, label = key_of(view, camera)
            if sort_key in keyed:
                raise InputError(f"camera {camera} has two views of one instant ({keyed[sort_key][2]!r} and "
                                 f"{view!r}); each camera may see each instant once: remove one, or pair by "
                                 "another rule (--pair)")
            keyed[sort_key] = (sort_key, label, view)
        out[camera] = keyed
    return out


def pair_views(cameras: list[tuple[str, list[str]]], rule: str = DEFAULT_RULE,
               max_offset_ms: float = DEFAULT_MAX_OFFSET_MS) -> Pairing:
    """The instants of a rig's views (module docstring).

    Args:
        cameras: [(camera name, [view names])], the reference camera first.
        rule: one of RULES.
        max_offset_ms: the timestamp rule's tolerance, milliseconds.
    Returns:
        the Pairing.
    Raises:
        InputError: an unknown rule, a view the rule cannot key, or one camera with two views of one instant.
    """
    if rule not in RULES:
        raise InputError(f"unknown pairing rule {rule!r}; choose {', '.join(RULES)}")
    if rule == "timestamp":
        if not max_offset_ms > 0:
            raise InputError(f"the timestamp pairing's tolerance must be a positive number of ms, not {max_offset_ms!r}")
        return _pair_by_time(cameras, max_offset_ms)
    if rule == "number":
        keyed = _keyed(cameras, _number)
    else:
        keyed = _keyed(cameras, lambda view, camera: (_stem(view), _stem(view)))
    labels: dict = {}
    for camera, _ in cameras:
        for sort_key, label, _ in keyed[camera].values():
            labels.setdefault(sort_key, label)
    instants = [(labels[key], {camera: keyed[camera][key][2] for camera, _ in cameras if key in keyed[camera]})
                for key in sorted(labels)]
    return Pairing(instants, rule)


def _pair_by_time(cameras: list[tuple[str, list[str]]], max_offset_ms: float) -> Pairing:
    keyed = _keyed(cameras, _number)
    tolerance_ns = max_offset_ms * 1e6
    events = sorted((time, order, camera, view) for order, (camera, _) in enumerate(cameras)
                    for time, _, view in keyed[camera].values())
    instants: list[tuple[int, str, dict[str, str]]] = []
    for time, _, camera, view in events:
        if instants and time - instants[-1][0] <= tolerance_ns and camera not in instants[-1][2]:
            instants[-1][2][camera] = view
        else:
            instants.append((time, str(time), {camera: view}))
    order = [c for c, _ in cameras]
    return Pairing([(label, {c: views[c] for c in order if c in views}) for _, label, views in instants],
                   "timestamp", max_offset_ms)
