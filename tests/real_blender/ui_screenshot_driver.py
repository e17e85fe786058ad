"""Runs inside a real Blender with a window (under Xvfb): show the add-on's sidebar tab, screenshot it.

  blender FILE.blend --python ui_screenshot_driver.py -- --out shot.png --report report.json
          [--tab Calibrate] [--photos DIR [--stage photos-added|calibrated]]

Steps, one per timer tick so Blender draws in between:
  1. open the 3D Viewport's sidebar (N panel) and select the add-on's tab;
  2. with --photos, add the folder and (stage "calibrated") run the add-on's "Do All" (detect,
     calibrate, build), so the panel shows real results and the viewport the rebuilt cameras;
  3. force a few redraws, then `import -window root` (ImageMagick) grabs the X screen. Blender's own
     screenshot operator gives a black image under Xvfb's software GL, so it is not used.
The report (JSON) records where the sidebar is in the window, the window size, and which panel
classes are registered, for the test to check the screenshot against.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import traceback

import bpy

ARGS = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
OPTS = dict(zip(ARGS[::2], ARGS[1::2]))
OUT = OPTS["--out"]
REPORT = OPTS["--report"]
TAB = OPTS.get("--tab", "Calibrate")
PHOTOS = OPTS.get("--photos")
STAGE = OPTS.get("--stage", "calibrated")  # "photos-added": stop before Do All

report: dict = {"steps": []}
state = {"step": 0}


def view3d():
    window = bpy.context.window_manager.windows[0]
    for area in window.screen.areas:
        if area.type == "VIEW_3D":
            return window, area
    raise RuntimeError("no 3D Viewport in the default screen")


def sidebar(area):
    return next(r for r in area.regions if r.type == "UI")


def finish(code: int) -> None:
    report["exit"] = code
    with open(REPORT, "w") as fh:
        json.dump(report, fh, indent=1)
    os._exit(code)  # bpy.ops.wm.quit_blender would ask nothing, but exit codes are not kept by it


def tick():
    try:
        step = state["step"]
        state["step"] += 1
        if step == 0:
            # Not screen.screen_full_area: from a timer it segfaults Blender 4.3.2 under Xvfb.
            return 0.1
        if step == 1:
            window, area = view3d()
            area.spaces.active.show_region_ui = True
            report["steps"].append("opened the sidebar")
            return 0.5
        if step == 2:
            window, area = view3d()
            region = sidebar(area)
            try:
                region.active_panel_category = TAB
            except TypeError as error:
                report["tab_error"] = str(error)
            report["active_tab"] = region.active_panel_category
            report["steps"].append(f"selected the {TAB!r} tab")
            if PHOTOS:
                scene = bpy.context.scene
                with bpy.context.temp_override(window=window, area=area, region=region):
                    report["add_photos"] = sorted(bpy.ops.zhangcalib.add_photos(directory=PHOTOS, whole_folder=True))
                    if STAGE == "calibrated":
                        report["do_all"] = sorted(bpy.ops.zhangcalib.do_all())
                report["steps"].append(f"added the photos in {PHOTOS}" + (", ran Do All" if STAGE == "calibrated" else ""))
                area.spaces.active.region_3d.view_perspective = "PERSP"
            return 1.0
        if step == 3:
            # The board is 25 cm across at the origin: frame it and the cameras instead of the grid.
            window, area = view3d()
            main = next(r for r in area.regions if r.type == "WINDOW")
            with bpy.context.temp_override(window=window, area=area, region=main):
                bpy.ops.view3d.view_all(center=False)
            return 1.0
        if step in (4, 5, 6):
            bpy.ops.wm.redraw_timer(type="DRAW_WIN_SWAP", iterations=2)
            return 1.0
        window, area = view3d()
        region = sidebar(area)
        report["window"] = {"width": window.width, "height": window.height}
        report["sidebar"] = {"x": region.x, "y": region.y, "width": region.width, "height": region.height}
        report["panels"] = sorted(name for name in dir(bpy.types) if name.startswith("ZHANGCALIB_PT_"))
        report["panel_categories"] = sorted({getattr(getattr(bpy.types, name), "bl_category", "")
                                             for name in report["panels"]})
        report["addon_enabled"] = "bl_ext.user_default.zhang_calib" in bpy.context.preferences.addons
        report["blender"] = bpy.app.version_string
        shot = subprocess.run(["import", "-window", "root", OUT], capture_output=True, text=True)
        report["import"] = {"returncode": shot.returncode, "stderr": shot.stderr[-2000:]}
        finish(0 if shot.returncode == 0 else 1)
    except Exception:
        report["error"] = traceback.format_exc()
        finish(1)
    return None


bpy.app.timers.register(tick, first_interval=2.0)
