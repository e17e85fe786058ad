"""Calibrate: Zhang's method on the stored detections, the result kept in the .blend.

Calibration of a few dozen photos takes well under a second, so it runs on the main thread.
"""
from __future__ import annotations

from bpy.types import Operator

from . import pipeline, result_store, settings_bridge
from .panels.common import build_is_stale
from .polls import scene_idle
from .reporting import reports_errors
from .viewport import redraw_all
from .wording import panel_words


def included_observations(settings):
    """The stored detections limited to the photos ticked now, and {view name: path} for them."""
    obs, _failures, photos = result_store.load_observations(settings.name)
    wanted = settings_bridge.included_view_names(settings)
    obs.views = [v for v in obs.views if v.name in wanted]
    return obs, {name: path for name, path in photos.items() if name in wanted}


class ZHANGCALIB_OT_calibrate(Operator):
    """Calibrate the camera from the detected photos (Zhang's method)"""

    bl_idname = "zhangcalib.calibrate"
    bl_label = "Calibrate"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return scene_idle(context)

    @reports_errors
    def execute(self, context):
        settings = context.scene.zhang_calib
        obs, photos = included_observations(settings)
        cal = pipeline.run_calibration(obs, settings_bridge.calibration_options(settings))
        result_store.store_result(settings.name, cal, photos)
        settings_bridge.record_calibration(settings, cal)
        for warning in cal.warnings:
            self.report({"WARNING"}, panel_words(warning))
        stale = "; the built scene shows the earlier calibration: Rebuild" if build_is_stale(settings.name) else ""
        self.report({"INFO"}, f"RMS {cal.rms_px:.4f} px over {len(cal.views)} photos; "
                              f"fx {cal.fx:.2f}, fy {cal.fy:.2f} px{stale}")
        redraw_all(context)
        return {"FINISHED"}


CLASSES = (ZHANGCALIB_OT_calibrate,)
