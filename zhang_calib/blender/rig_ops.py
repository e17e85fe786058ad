"""Build Rig: a rig file (calibrate-rig's) into the scene, or a rig already in the .blend built again.

The rig is kept in the .blend as the text `<name>.rig.json` (scene/rig.py), so Rebuild needs no file."""
from __future__ import annotations

import json
import os

import bpy
from bpy.props import StringProperty
from bpy.types import Operator

from ..core.errors import InputError
from ..core.files import read_json
from ..core.rig.rig_file import rig_from_json
from .polls import scene_idle
from .reporting import reports_errors
from .scene.rig import build_rig, rig_text_name
from .viewport import frame_points, redraw_all, world_points
from .wording import panel_words

RIG_SUFFIX = ".rig.json"


def stored_rigs() -> list[str]:
    """The names of the rigs kept in this .blend."""
    return sorted(t.name[: -len(RIG_SUFFIX)] for t in bpy.data.texts if t.name.endswith(RIG_SUFFIX))


def load_stored_rig(name: str):
    """(rig, photos) kept in the .blend under `name`."""
    text = bpy.data.texts.get(rig_text_name(name))
    if text is None:
        raise InputError(f"this .blend has no rig named {name!r}; build one from a rig file first")
    try:
        data = json.loads(text.as_string())
    except json.JSONDecodeError as error:
        raise InputError(f"the text {text.name!r} is not valid JSON any more (line {error.lineno})") from None
    return rig_from_json(data.get("rig") or {}, f"text {text.name!r}"), dict(data.get("photos") or {})


def _photos(rig) -> dict:
    return {c.name: {v.name: p for v, p in ((v, c.calibration.photos.get(v.name)) for v in c.calibration.views) if p}
            for c in rig.cameras}


class ZHANGCALIB_OT_build_rig(Operator):
    """Build a rig of cameras (a calibrate-rig file, or one kept in this .blend): an empty per instant with the
    cameras under it, an animated rig, and stereo 3D for a pair"""

    bl_idname = "zhangcalib.build_rig"
    bl_label = "Build Rig"
    bl_options = {"REGISTER", "UNDO"}

    filepath: StringProperty(subtype="FILE_PATH", options={"SKIP_SAVE"})
    filter_glob: StringProperty(default="*.json", options={"HIDDEN"})
    name: StringProperty(description="a rig kept in the .blend, to build again", options={"SKIP_SAVE"})

    @classmethod
    def poll(cls, context):
        return scene_idle(context)

    def invoke(self, context, event):
        if self.name:
            return self.execute(context)
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    @reports_errors
    def execute(self, context):
        settings = context.scene.zhang_calib
        if self.filepath:
            path = bpy.path.abspath(self.filepath)
            rig = rig_from_json(read_json(path, "the rig"), path)
            name, photos = os.path.splitext(os.path.basename(path))[0], _photos(rig)
        elif self.name:
            name = self.name
            rig, photos = load_stored_rig(name)
        else:
            raise InputError("choose a rig file (calibrate-rig -o rig.json)")
        report = build_rig(context.scene, name, rig, photos, settings.sensor_width, settings.sensor_fit)
        objects = [o for row in report.cameras.values() for o in row.values()]
        frame_points(context, world_points([*objects, report.board]))
        self.report({"INFO"}, f"built the rig {name!r}: {len(report.instants)} instants, {len(rig.cameras)} cameras")
        for note in report.notes:
            self.report({"INFO"}, panel_words(note))
        for warning in report.warnings:
            self.report({"WARNING"}, panel_words(warning))
        redraw_all(context)
        return {"FINISHED"}


CLASSES = (ZHANGCALIB_OT_build_rig,)
