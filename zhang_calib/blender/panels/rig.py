"""Rigs: the rigs kept in the .blend (each camera's lens and place, each pair's epipolar error), Build Rig
from a calibrate-rig file, and Rebuild."""
from __future__ import annotations

import numpy as np
from bpy.types import Panel

from ...core.errors import CalibrationError
from ..wording import panel_words
from . import text
from .common import SidebarPanel


class ZHANGCALIB_PT_rig(SidebarPanel, Panel):
    """Rigs under the 3D view's Camera Calibration panel."""

    bl_label = "Rigs"
    bl_parent_id = "ZHANGCALIB_PT_main"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        from ..rig_ops import load_stored_rig, stored_rigs

        layout = self.layout
        layout.operator("zhangcalib.build_rig", text="Build Rig from File", icon="OUTLINER_OB_CAMERA")
        for name in stored_rigs():
            box = layout.box()
            try:
                rig, _ = load_stored_rig(name)
            except CalibrationError as error:
                text.wrap(box, context, f"{name}: {panel_words(str(error))}", icon="ERROR", indent_px=text.BOX_INDENT_PX)
                continue
            # Wrapped, not elided: each line's figures are what the box is for.
            text.wrap(box, context, f"{name}: {len(rig.cameras)} cameras, {len(rig.instants)} instants, "
                      f"RMS {rig.rms_px:.3f} px", icon="CAMERA_STEREO" if len(rig.cameras) == 2 else "CAMERA_DATA",
                      indent_px=text.BOX_INDENT_PX)
            for camera in rig.cameras:
                cal = camera.calibration
                if camera is rig.reference:
                    where = "the reference"
                else:
                    std = camera.baseline_std_m
                    where = f"{1000 * camera.baseline_m:.1f}" + ("" if std is None else f" \u00b1 {1000 * std:.2f}") + \
                        f" mm from {rig.reference.name}, turned {np.degrees(np.linalg.norm(camera.rvec)):.2f}\u00b0"
                text.wrap(box, context, f"{camera.name}: {cal.model}, {cal.image_size[0]}x{cal.image_size[1]}, "
                          f"RMS {cal.rms_px:.3f} px; {where}", indent_px=text.BOX_INDENT_PX)
            for row in rig.epipolar:
                text.wrap(box, context, f"epipolar {row['cameras'][0]}-{row['cameras'][1]}: {row['rms_px']:.3f} px",
                          indent_px=text.BOX_INDENT_PX)
            op = box.operator("zhangcalib.build_rig", text="Rebuild", icon="FILE_REFRESH")
            op.name = name


CLASSES = (ZHANGCALIB_PT_rig,)
