"""Runs inside a real Blender with a window (under Xvfb): an artist's session, driven by real events.

  blender SHOOT/session.blend --python ui_driver.py -- --out-dir DIR --report report.json [--session clip]

SHOOT is a folder of photos holding session.blend, Blender's default scene (cube, camera, light), so
Add Photos' file browser opens on the photos. xdotool moves the mouse, clicks and types, as a user
would: operators run from real events, with Blender's redraws and undo steps. Each step is one timer
tick (Blender handles the events between ticks) and saves a screenshot (`import -window root`,
ImageMagick) into DIR. Buttons are found in the screenshot itself: Blender draws an operator button
in the theme's tool colour, aligned buttons one pixel apart (`buttons`).

The steps: the default scene with the Calibrate tab; Add Photos with nothing selected in the file
browser; Detect; Calibrate; Build Scene; a photo's row and Look Through; Show Detection; the
Compositing workspace and Home over its compositor; the Movie Clip Editor; Ctrl-Z twice; Do All, then a screenshot four seconds
later against one after a forced redraw. With ``--session clip`` the .blend holds a movie clip of the
board instead, and the steps are Use Active Clip, Detect, Calibrate, Build Scene, Look Through on a
frame's row, and the views camera (Ctrl Numpad 0) at that frame; then, with a rig file (stereo.json,
calibrate-rig's) beside the .blend, the Rigs panel opened (the sidebar's last), Build Rig from File with
the file clicked in its file browser, and the rig's right camera (Ctrl Numpad 0), the clip's build hidden. With ``--session names`` the folder
holds 17 photos whose names share a long prefix: Add Photos, Detect, Calibrate, Build Scene, the photo
list as drawn, Look Through, Show Detection closed the moment it opens, then another lens model and
Calibrate again (the panel says the scene is stale) and Rebuild. The report (JSON) holds what the test asserts: the scene's
state after each step, the sidebar's place, the labels' fit (panels/text.py's FIT_LOG), the Show
Detection window's size, the compositor's selected nodes, and the time each step took.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
import traceback

import bpy
import numpy as np

ARGS = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
OPTS = dict(zip(ARGS[::2], ARGS[1::2]))
OUT_DIR = OPTS["--out-dir"]
REPORT = OPTS["--report"]
ADDON = "bl_ext.user_default.zhang_calib"
TEXT_MODULE = ADDON + ".zhang_calib.blender.panels.text"

report: dict = {"steps": [], "timings": {}, "too_wide": [], "labels_checked": 0}
#: How often the 3D Viewport's regions were drawn (a draw handler counts): a click waits for one.
DRAWS = {"count": 0}


def _count_draw():
    DRAWS["count"] += 1


for _region in ("UI", "WINDOW"):
    bpy.types.SpaceView3D.draw_handler_add(_count_draw, (), _region, "POST_PIXEL")
state: dict = {"step": 0, "started": time.time(), "waiting_since": None}


# -- the screen --------------------------------------------------------------------------------------

def main_window():
    return bpy.context.window_manager.windows[0]


def area_of(window, kind: str):
    return next(a for a in window.screen.areas if a.type == kind)


def region_of(area, kind: str):
    return next(r for r in area.regions if r.type == kind)


def rect(window, region) -> tuple[int, int, int, int]:
    """(left, top, right, bottom) of a region in screen pixels, y down (Blender counts y up)."""
    top = window.height - (region.y + region.height)
    return region.x, top, region.x + region.width, top + region.height


def topbar_rows() -> list[int]:
    """[top, bottom] screen rows (y down) of the top bar: the strip above the screen's highest area
    (the top bar is a global area, not among screen.areas)."""
    window = main_window()
    return [0, window.height - max(a.y + a.height for a in window.screen.areas)]


def sidebar_rect():
    window = main_window()
    return rect(window, region_of(area_of(window, "VIEW_3D"), "UI"))


def window_spot():
    """The middle of the main window's largest area, in any workspace: where workspace keys are pressed."""
    window = main_window()
    area = max(window.screen.areas, key=lambda a: a.width * a.height)
    return area.x + area.width // 2, window.height - (area.y + area.height // 2)


def viewport_spot():
    """A point in the 3D Viewport away from the sidebar and the gizmos: where the mouse rests."""
    window = main_window()
    left, top, right, bottom = rect(window, region_of(area_of(window, "VIEW_3D"), "WINDOW"))
    return left + (right - left) // 3, top + (bottom - top) * 2 // 3


# -- input and screenshots ---------------------------------------------------------------------------

def xdo(*args) -> None:
    subprocess.run(["xdotool", *map(str, args)], check=True, capture_output=True, timeout=20)


def click(x: int, y: int, rest: bool = True) -> None:
    """Move there now, press a moment later: Blender handles events only between our timer ticks, and
    must have seen the pointer arrive (and highlighted the button) before the press. Then, with
    `rest`, the mouse goes back over the viewport, so no hover highlight shows in a screenshot."""
    xdo("mousemove", x - 3, y)
    xdo("mousemove", x, y)
    report.setdefault("clicks", []).append([x, y])
    moved_at, drawn_before = time.time(), DRAWS["count"]
    state["pressing"] = True

    def press():
        # Once Blender has drawn the 3D Viewport's sidebar since the move (the hover highlight), or
        # after 2 s: a press handled in the same batch as the move can miss its button.
        if DRAWS["count"] <= drawn_before + 1 and time.time() - moved_at < 2.0:
            return 0.1
        xdo("click", 1)
        # Leaving at once would put the release off the button in the same batch of events (a tab then
        # never switches): the mouse stays until Blender has drawn again.
        pressed_at, drawn = time.time(), DRAWS["count"]

        def leave():
            if DRAWS["count"] <= drawn and time.time() - pressed_at < 2.0:
                return 0.1
            if rest:
                rest_mouse()
            state["pressing"] = False
            state["settle_until"] = time.time() + 0.5  # the next step waits for Blender to handle it
            return None

        bpy.app.timers.register(leave, first_interval=0.4)
        return None

    bpy.app.timers.register(press, first_interval=0.2)


def rest_mouse() -> None:
    x, y = viewport_spot()
    xdo("mousemove", x + 2, y)
    xdo("mousemove", x, y)


def keys(*names: str) -> None:
    xdo("key", *names)


def shifted(name: str) -> None:
    """Shift and a key, pressed one after the other as fingers do (xdotool's "shift+F2" reaches
    Blender as another key under Xvfb: it opened a Text Editor)."""
    xdo("keydown", "Shift_L")
    xdo("key", name)
    xdo("keyup", "Shift_L")


def grab(name: str) -> np.ndarray:
    import cv2

    path = os.path.join(OUT_DIR, f"{name}.png")
    subprocess.run(["import", "-window", "root", path], check=True, capture_output=True, timeout=30)
    image = cv2.imread(path)
    if image is None:
        raise RuntimeError(f"import wrote no readable {path}")
    return image


def buttons(image: np.ndarray, box) -> list[tuple[int, int, int, int]]:
    """[(x, y, w, h)] of the operator buttons in `box` (screen px), top to bottom, left to right."""
    import cv2

    inner = round(bpy.context.preferences.themes[0].user_interface.wcol_tool.inner[0] * 255)
    left, top, right, bottom = box
    crop = image[top:bottom, left:right].astype(int)
    mask = (np.abs(crop - inner) <= 3).all(axis=2).astype(np.uint8)
    count, _, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=4)
    found = []
    for x, y, w, h, area in stats[1:count]:
        if 15 <= h <= 32 and w >= 15 and area > 0.4 * w * h:
            found.append((int(left + x), int(top + y), int(w), int(h)))
    return sorted(found, key=lambda b: (b[1] // 4, b[0]))


def centre(button) -> tuple[int, int]:
    x, y, w, h = button
    return x + w // 2, y + h // 2


def main_buttons(image) -> dict:
    """Detect, Calibrate (side by side), Build Scene and Do All (below them) in the main panel."""
    found = buttons(image, sidebar_rect())
    for i, (a, b) in enumerate(zip(found, found[1:])):
        if abs(a[1] - b[1]) <= 2 and abs(a[2] - b[2]) <= 4 and a[2] > 60:
            if i + 3 >= len(found):  # a pair at the foot of the visible sidebar: the block may be below it
                continue
            build, do_all = found[i + 2], found[i + 3]
            if build[2] >= a[2] + b[2] - 4 and do_all[2] >= a[2] + b[2] - 4:
                return {"detect": a, "calibrate": b, "build": build, "do_all": do_all}
    raise RuntimeError(f"no Detect/Calibrate/Build Scene/Do All block among the sidebar's buttons {found}")


def photo_buttons(image) -> dict | None:
    """The photo list's side column ("add": the + on top of the column of square buttons; a button
    that cannot run is drawn faded and not found) and, when they can run, the Look Through / Show
    Detection pair under the list; None when the list is not in view."""
    left, top, right, bottom = sidebar_rect()
    found = buttons(image, sidebar_rect())
    squares = [b for b in found if 15 <= b[2] <= 30 and abs(b[2] - b[3]) <= 4 and b[0] > left + 0.75 * (right - left)]
    for i, first in enumerate(squares):
        column = [b for b in squares[i:] if abs(b[0] - first[0]) <= 2 and 0 <= b[1] - first[1] <= 150]
        if len(column) < 3:
            continue
        out = {"add": first}
        pairs = [(a, b) for a, b in zip(found, found[1:])
                 if a[1] > column[-1][1] + 20 and abs(a[1] - b[1]) <= 2 and a[2] > 60 and b[2] > 60]
        if pairs:
            out["look_through"], out["show_detection"] = pairs[0]
        return out
    return None


def scroll_sidebar(notches: int) -> None:
    """The mouse wheel over the sidebar: positive scrolls down. The pointer sits in the panels' left
    margin, over no widget (over the photo list the wheel would scroll the list instead)."""
    left, top, right, bottom = sidebar_rect()
    xdo("mousemove", left + 6, (top + bottom) // 2)
    time.sleep(0.2)
    xdo("click", "--repeat", abs(notches), "--delay", 40, 5 if notches > 0 else 4)


def active_row(image, plus) -> tuple[int, int, int, int]:
    """The photo list's highlighted (active) row, left of the side column: (x, y, w, h)."""
    import cv2

    colour = np.array(bpy.context.preferences.themes[0].user_interface.wcol_list_item.inner_sel[:3]) * 255
    left, _, _, _ = sidebar_rect()
    # The list's rows start level with + and are five rows tall (below it, other blue widgets).
    top, bottom = plus[1] - 2, plus[1] + 6 * plus[3]
    crop = image[top:bottom, left:plus[0]].astype(int)
    mask = (np.abs(crop - colour[::-1]) <= 4).all(axis=2).astype(np.uint8)
    count, _, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=4)
    rows = [s for s in stats[1:count] if s[3] >= 12 and s[2] > 60]
    if not rows:
        raise RuntimeError("no highlighted row in the photo list")
    x, y, w, h, _ = max(rows, key=lambda s: s[4])
    return int(left + x), int(top + y), int(w), int(h)


# -- what the test reads -------------------------------------------------------------------------------

def settings():
    return bpy.context.scene.zhang_calib


def collection():
    return next((c for c in bpy.data.collections if c.get("zhang_calib_role") == "collection"), None)


def record_fit(stage: str) -> None:
    """Every label of the last redraw against its room (panels/text.py), at this Blender's UI scale."""
    text = sys.modules.get(TEXT_MODULE)
    if text is None:
        raise RuntimeError(f"{TEXT_MODULE} is not loaded: is the add-on enabled?")
    log = list(text.FIT_LOG)
    report["labels_checked"] += len(log)
    report["too_wide"] += [[stage, t, round(need, 1), round(room, 1)] for t, need, room in log if need > room]


def redraw() -> None:
    bpy.ops.wm.redraw_timer(type="DRAW_WIN_SWAP", iterations=1)


def camera_frame_on_screen() -> dict:
    """Where the 3D Viewport draws the scene camera's frame, by Blender's own projection of the frame's
    corners (view3d_utils), and the part of the viewport no sidebar or toolbar covers; screen px, y down."""
    from bpy_extras.view3d_utils import location_3d_to_region_2d

    window = main_window()
    area = area_of(window, "VIEW_3D")
    region, r3d = region_of(area, "WINDOW"), area.spaces.active.region_3d
    camera, scene = bpy.context.scene.camera, bpy.context.scene
    corners = [location_3d_to_region_2d(region, r3d, camera.matrix_world @ v) for v in camera.data.view_frame(scene=scene)]
    xs = [region.x + c.x for c in corners]
    ys = [window.height - (region.y + c.y) for c in corners]
    left, top, right, bottom = rect(window, region)
    for other in area.regions:  # the regions drawn over the view (Region Overlap): the sidebar, the toolbar
        if other.type in ("UI", "TOOLS") and other.width > 1:
            o_left, _, o_right, _ = rect(window, other)
            if o_left >= (left + right) / 2:
                right = min(right, o_left)
            else:
                left = max(left, o_right)
    return {"frame": [round(min(xs), 1), round(min(ys), 1), round(max(xs), 1), round(max(ys), 1)],
            "visible": [left, top, right, bottom], "zoom": round(r3d.view_camera_zoom, 3),
            "offset": [round(v, 5) for v in r3d.view_camera_offset]}


def step_done(name: str, **facts) -> None:
    now = time.time()
    report["timings"][name] = round(now - state["started"], 2)
    state["started"] = now
    report["steps"].append({"name": name, **facts})


def finish(code: int) -> None:
    report["exit"] = code
    report["blender"] = bpy.app.version_string
    with open(REPORT, "w") as fh:
        json.dump(report, fh, indent=1)
    sys.stdout.flush()
    os._exit(code)


def wait(condition, what: str, limit: float = 60.0) -> bool:
    """True once `condition()` holds; False to be called again; RuntimeError after `limit` seconds."""
    if condition():
        state["waiting_since"] = None
        return True
    state["waiting_since"] = state["waiting_since"] or time.time()
    if time.time() - state["waiting_since"] > limit:
        raise RuntimeError(f"timed out after {limit:g} s waiting for {what}")
    return False


# -- the steps: each returns the seconds until the next, or None to stay on this step ---------------------

def s_open():
    window = main_window()
    report["window"] = {"width": window.width, "height": window.height}
    report["ui_scale"] = bpy.context.preferences.system.ui_scale
    report["addon_enabled"] = ADDON in bpy.context.preferences.addons
    report["topbar"] = topbar_rows()
    rest_mouse()
    time.sleep(0.3)  # Blender must see the pointer over the viewport before the key
    keys("n")  # the sidebar, as a user opens it
    return 0.8


def s_sidebar_open():
    region = region_of(area_of(main_window(), "VIEW_3D"), "UI")
    # Drawn once its category is known ("UNSUPPORTED" until the first draw of its panels).
    if not wait(lambda: region.width > 1 and region.active_panel_category != "UNSUPPORTED",
                "N over the 3D Viewport to open its sidebar", 20):
        return None  # not yet: this step again
    return 0.5


def tabs(image, box=None) -> list[tuple[int, int, int, int]]:
    """[(x, y, w, h)] of a sidebar's category tabs (default: the 3D Viewport's), top to bottom: the
    strip along its right edge, where the tabs stand out from the strip's own background (each
    editor's theme colours its tabs its own way)."""
    import cv2

    left, top, right, bottom = box or sidebar_rect()
    strip = image[top:bottom, right - 20:right - 2].astype(int)  # not the border lines either side
    values, counts = np.unique(strip[..., 0], return_counts=True)
    back = values[np.argmax(counts)]  # the strip between the tabs
    mask = (np.abs(strip - back) > 3).any(axis=2).astype(np.uint8)
    count, _, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=4)
    found = [(int(right - 20 + x), int(top + y), int(w), int(h)) for x, y, w, h, a in stats[1:count]
             if 30 < h < 0.5 * (bottom - top) and w > 10]
    return sorted(found, key=lambda t: t[1])


def s_default_scene():
    found = tabs(grab("_find"))
    report["tabs"] = found
    click(*centre(found[-1]))  # ours comes after Blender's Item, Tool and View
    return 1.0


def s_tab_chosen():
    region = region_of(area_of(main_window(), "VIEW_3D"), "UI")
    if region.active_panel_category != "Calibrate":
        raise RuntimeError(f"the lowest tab is {region.active_panel_category!r}, not Calibrate ({report['tabs']})")
    report["sidebar"] = dict(zip(("left", "top", "right", "bottom"), sidebar_rect()))
    report["sidebar_width"] = region.width
    return 0.2


def s_shot_default():
    redraw()
    record_fit("default scene")
    grab("01-default-scene")
    step_done("default scene", objects=sorted(o.name for o in bpy.data.objects))
    return 0.2


def s_add_photos():
    image = grab("_find")
    found = photo_buttons(image)
    if found is None:
        raise RuntimeError(f"no photo list among the sidebar's buttons {buttons(image, sidebar_rect())}")
    plus = found["add"]
    report["windows_before_browser"] = len(bpy.context.window_manager.windows)
    click(*centre(plus))
    return 1.5


def s_browser_return():
    if not wait(lambda: len(bpy.context.window_manager.windows) > 1, "the file browser"):
        return None  # not yet: this step again
    browser = bpy.context.window_manager.windows[-1]
    kinds = [a.type for a in browser.screen.areas]
    report["browser"] = {"x": browser.x, "y": browser.y, "width": browser.width, "height": browser.height,
                         "areas": kinds}
    # The mouse over the browser's file list, nothing selected: Return confirms (Add Photos).
    top = main_window().height - (browser.y + browser.height)
    xdo("mousemove", browser.x + browser.width // 2, top + browser.height // 2)
    time.sleep(0.2)
    keys("Return")
    return 1.0


def s_photos_added():
    if not wait(lambda: len(settings().photos) > 0 and len(bpy.context.window_manager.windows) == 1,
                "the photos in the list"):
        return None  # not yet: this step again
    rest_mouse()
    redraw()
    record_fit("photos added")
    grab("02-photos-added")
    step_done("add photos", photos=[os.path.basename(p.filepath) for p in settings().photos])
    return 0.2


def s_detect():
    click(*centre(main_buttons(grab("_find"))["detect"]))
    return 1.0


def s_detected():
    if not wait(lambda: not settings().busy and all(p.status != "NEW" for p in settings().photos), "detection"):
        return None  # not yet: this step again
    redraw()
    record_fit("detected")
    grab("03-detected")
    step_done("detect", points=[p.point_count for p in settings().photos])
    return 0.2


def s_calibrate():
    click(*centre(main_buttons(grab("_find"))["calibrate"]))
    return 1.0


def s_calibrated():
    name = settings().name
    if not wait(lambda: f"{name}.calibration.json" in bpy.data.texts, "the calibration"):
        return None  # not yet: this step again
    redraw()
    record_fit("calibrated")
    grab("04-calibrated")
    step_done("calibrate", rms=[round(p.rms_px, 4) for p in settings().photos])
    return 0.2


def s_build():
    click(*centre(main_buttons(grab("_find"))["build"]))
    return 1.0


def s_built():
    if not wait(lambda: collection() is not None and len(collection().objects) > 10, "the build"):
        return None  # not yet: this step again
    redraw()
    record_fit("built")
    grab("05-built")
    space = area_of(main_window(), "VIEW_3D").spaces.active
    r3d = space.region_3d
    step_done("build scene", collection=collection().name, objects=len(collection().objects),
              view_distance=round(r3d.view_distance, 3), view_location=[round(v, 3) for v in r3d.view_location],
              render=[bpy.context.scene.render.resolution_x, bpy.context.scene.render.resolution_y],
              cube_kept="Cube" in bpy.data.objects)
    return 0.2


def s_pick_row():
    """Scroll the sidebar down to the photo list (the results sit above it), as far as it takes."""
    found = photo_buttons(grab("_find"))
    if found is not None and "look_through" in found:
        # Blender scrolls smoothly: wait until two screenshots agree on where the list is.
        if state.get("photo_buttons") == found:
            return 0.1
        state["photo_buttons"] = found
        return None
    state["scrolls"] = state.get("scrolls", 0) + 1
    if state["scrolls"] > 12:
        raise RuntimeError("scrolled the sidebar 12 times and found no photo list")
    scroll_sidebar(10)
    return None  # this step again, once Blender has scrolled


def s_click_row():
    image = grab("_find")
    found = photo_buttons(image)
    found = found if found and "look_through" in found else state["photo_buttons"]
    row = active_row(image, found["add"])
    index = [os.path.basename(p.filepath) for p in settings().photos].index("left05.jpg")
    pitch = row[3] + 1
    current = settings().photos_index
    report["row"] = {"active": row, "pitch": pitch, "scrolls": state.get("scrolls", 0)}
    click(row[0] + row[2] // 3, row[1] + row[3] // 2 + (index - current) * pitch, rest=False)
    state["look"] = found["look_through"]
    return 0.6


def s_look_through():
    if settings().photos[settings().photos_index].view_name != "left05.jpg":
        state["row clicks"] = state.get("row clicks", 0) + 1
        if state["row clicks"] > 2:
            raise RuntimeError(f"three clicks chose row {settings().photos_index}, not left05.jpg ({report['row']})")
        state["step"] -= 2  # look again and click again, as a user would
        return None
    click(*centre(state["look"]))
    return 1.5


def s_looked():
    scene = bpy.context.scene
    cameras = {o["zhang_calib_view"]: o for o in bpy.data.objects if o.get("zhang_calib_view")}
    r3d = area_of(main_window(), "VIEW_3D").spaces.active.region_3d
    redraw()
    record_fit("looking through")
    grab("06-look-through")
    report["camera_frame"] = camera_frame_on_screen()
    step_done("look through", scene_camera=scene.camera.name if scene.camera else None,
              perspective=r3d.view_perspective, hidden=sorted(n for n, c in cameras.items() if c.hide_get()),
              board_hidden=next(o.hide_get() for o in collection().objects if o.get("zhang_calib_role") == "board"),
              grid_shown=next(not o.hide_get() for o in collection().objects if o.get("zhang_calib_role") == "board grid"),
              cube_hidden=bpy.data.objects["Cube"].hide_get())
    return 0.2


def s_show_detection():
    found = photo_buttons(grab("_find"))
    if found is None or "show_detection" not in found:
        raise RuntimeError("the photo list's buttons are out of view")
    click(*centre(found["show_detection"]))
    return 2.0


def s_detection_shown():
    windows = bpy.context.window_manager.windows
    if not wait(lambda: len(bpy.context.window_manager.windows) > 1, "Show Detection's window"):
        return None  # not yet: this step again
    window = windows[-1]
    areas = [(a.type, a.width, a.height) for a in window.screen.areas]
    image = window.screen.areas[0].spaces.active.image if window.screen.areas[0].type == "IMAGE_EDITOR" else None
    grab("07-show-detection")
    step_done("show detection", window=[window.width, window.height], areas=areas,
              image=image.name if image else None, screen=[main_window().width, main_window().height])
    with bpy.context.temp_override(window=window):
        bpy.ops.wm.window_close()
    return 0.5


def switch_workspace(target: str, key: str, presses_key: str):
    """One press of `key` (Ctrl-PageUp/Down), then wait until Blender has switched, until `target`."""
    window = main_window()
    name = window.workspace.name
    if name == target:
        return True
    last = state.get(presses_key + " at")
    if last is not None and name == last[0] and time.time() - last[1] < 5.0:
        return False  # the press is not handled yet
    state[presses_key] = state.get(presses_key, 0) + 1
    if state[presses_key] > 15:
        raise RuntimeError(f"{key} never reached the {target} workspace (now {name!r})")
    xdo("mousemove", *window_spot())
    time.sleep(0.1)
    keys(key)
    state[presses_key + " at"] = (name, time.time())
    return False


def s_compositing():
    """Ctrl-PageUp steps back through the workspaces: Layout, Scripting, Geometry Nodes, Compositing."""
    if not switch_workspace("Compositing", "ctrl+Prior", "presses"):
        return None
    return 2.5  # time to draw the compositor (and for libmv to print, if anything triggers it)


def s_compositor_home():
    """Home over the compositor, as a user frames the whole node tree."""
    window = main_window()
    area = area_of(window, "NODE_EDITOR")
    xdo("mousemove", area.x + area.width // 2, window.height - (area.y + area.height // 2))
    time.sleep(0.2)
    keys("Home")
    return 1.5  # Home animates the view (smooth view)


def node_box(node) -> list[float]:
    """[left, top, width, height] of a node as the editor draws it (y up; a framed node's location is
    relative to its frame's)."""
    x, y, parent = node.location.x, node.location.y, node.parent
    while parent is not None:
        x, y, parent = x + parent.location.x, y + parent.location.y, parent.parent
    return [round(x, 1), round(y, 1), round(node.dimensions.x, 1), round(node.dimensions.y, 1)]


def s_composited():
    tree = bpy.context.scene.node_tree or getattr(bpy.context.scene, "compositing_node_group", None)
    selected = [n.name for n in tree.nodes if n.select]
    inside = [f"{g.name}/{n.name}" for g in bpy.data.node_groups for n in g.nodes if n.select]
    grab("08-compositing")
    window = main_window()
    area = area_of(window, "NODE_EDITOR")
    region = region_of(area, "WINDOW")
    # Screen px per view unit after Home: a node's drawn size (dimensions) is in view units.
    (x0, _), (x1, _) = (region.view2d.view_to_region(v, 0.0, clip=False) for v in (0.0, 1000.0))
    step_done("compositing", selected=selected, selected_in_groups=inside, nodes=len(tree.nodes),
              presses=state["presses"], boxes={n.name: [n.bl_idname, *node_box(n), n.width] for n in tree.nodes},
              editor=list(rect(window, region)), px_per_unit=round((x1 - x0) / 1000.0, 4))
    return 0.2


def s_back_to_layout():
    if not switch_workspace("Layout", "ctrl+Next", "presses back"):
        return None
    return 0.5


def s_clip_editor():
    xdo("mousemove", *viewport_spot())
    time.sleep(0.2)
    shifted("F2")  # the area under the mouse becomes the Movie Clip Editor
    return 1.0


def s_clip_shown():
    window = main_window()
    area = max(window.screen.areas, key=lambda a: a.width * a.height)
    if area.type != "CLIP_EDITOR":
        raise RuntimeError(f"Shift-F2 made a {area.type}, not the Movie Clip Editor")
    space = area.spaces.active
    space.clip = next(c for c in bpy.data.movieclips if c.get("zhang_calib_role") == "clip")  # its clip menu
    space.show_region_ui = True  # its sidebar (N), whose Track tab holds "Lens from Calibration"
    return 1.5


def s_clip_track_tab():
    """Click the clip editor's sidebar tabs, top to bottom, until the Track tab (our panel's) is up."""
    window = main_window()
    area = max(window.screen.areas, key=lambda a: a.width * a.height)
    region = region_of(area, "UI")
    if region.active_panel_category == "Track":
        return 0.5
    if not wait(lambda: region.width > 1 and region.active_panel_category != "UNSUPPORTED",
                "the clip editor's sidebar to be drawn", 20):
        return None
    redraw()
    # The tab strip runs down the area's right edge (the sidebar region's own rectangle is reported
    # narrower in the clip editor).
    top = window.height - (area.y + area.height)
    found = tabs(grab("_find"), (area.x + area.width - 240, top, area.x + area.width, top + area.height))
    report["clip_tabs"] = found
    report["clip_area"] = [area.x, area.y, area.width, area.height, window.height]
    state["clip tab"] = state.get("clip tab", -1) + 1
    if state["clip tab"] >= len(found):
        raise RuntimeError(f"no Track tab among the clip editor's {len(found)} tabs")
    click(*centre(found[state["clip tab"]]), rest=False)
    return None


def s_clip_shot():
    redraw()
    record_fit("movie clip editor")
    grab("09-movie-clip-editor")
    window = main_window()
    area = max(window.screen.areas, key=lambda a: a.width * a.height)
    step_done("movie clip editor", clip=area.spaces.active.clip.name,
              model=area.spaces.active.clip.tracking.camera.distortion_model,
              tab=region_of(area, "UI").active_panel_category)
    xdo("mousemove", (area.x + area.width // 3), window.height - (area.y + area.height // 3))
    shifted("F5")  # back to the 3D Viewport
    return 1.0


def s_undo():
    """Ctrl-Z, one press per tick, until the build and the calibration are gone: Look Through, the
    click on left05's row (a property change, so an undo step of Blender's own), Build Scene, then
    Calibrate (so that Do All grows the Results panel again, as on a first run)."""
    if area_of(main_window(), "VIEW_3D") is None:
        raise RuntimeError("Shift-F5 did not bring the 3D Viewport back")
    if collection() is None or len(collection().objects) == 0:
        state.setdefault("undos to unbuild", state.get("undos", 0))
        if f"{settings().name}.calibration.json" not in bpy.data.texts:
            # Calibrate undone; Detect is a step of its own, so its detections stay.
            report["after_calibration_undone"] = {
                "observations": f"{settings().name}.observations.json" in bpy.data.texts,
                "statuses": sorted({p.status for p in settings().photos})}
            return 0.5
    last = state.get("undo at")
    if last is not None and time.time() - last < 1.5:
        return None
    state["undos"] = state.get("undos", 0) + 1
    if state["undos"] > 6:
        raise RuntimeError("six Ctrl-Z did not undo Build Scene and Calibrate")
    if state["undos"] == 2:
        report["after_first_undo"] = {"looking_through": settings().looking_through,
                                      "scene_camera": getattr(bpy.context.scene.camera, "name", None)}
    rest_mouse()
    time.sleep(0.2)
    keys("ctrl+z")
    state["undo at"] = time.time()
    return None


def s_undone():
    redraw()
    grab("10-undone")
    step_done("ctrl-z", presses=state["undos"], presses_to_unbuild=state["undos to unbuild"],
              result_gone=f"{settings().name}.calibration.json" not in bpy.data.texts,
              collection=collection().name if collection() else None,
              objects=len(collection().objects) if collection() else 0, cube="Cube" in bpy.data.objects)
    return 0.2


def s_scroll_up():
    """Back to the top of the sidebar, where the main panel's buttons are."""
    try:
        main_buttons(grab("_find"))
        return 0.1
    except RuntimeError:
        state["scrolls up"] = state.get("scrolls up", 0) + 1
        if state["scrolls up"] > 8:
            raise
        scroll_sidebar(-15)
        return None


def s_do_all():
    click(*centre(main_buttons(grab("_find"))["do_all"]))
    state["do_all_clicked"] = time.time()
    return 1.0


def s_do_all_done():
    if not wait(lambda: not settings().busy and collection() is not None and len(collection().objects) > 10,
                "Do All"):
        return None  # not yet: this step again
    state["done_at"] = time.time()
    report["do_all_seconds"] = round(state["done_at"] - state["do_all_clicked"], 2)
    return 4.0  # what the sidebar shows four seconds later, with no event to redraw it


def s_stale_check():
    grab("11-do-all")
    redraw()
    redraw()
    grab("_after_redraw")
    record_fit("after do all")
    step_done("do all", objects=len(collection().objects))
    finish(0)


STEPS = [s_open, s_sidebar_open, s_default_scene, s_tab_chosen, s_shot_default, s_add_photos,
         s_browser_return, s_photos_added, s_detect, s_detected, s_calibrate, s_calibrated, s_build, s_built,
         s_pick_row, s_click_row, s_look_through, s_looked, s_show_detection, s_detection_shown,
         s_compositing, s_compositor_home, s_composited, s_back_to_layout, s_clip_editor, s_clip_shown, s_clip_track_tab,
         s_clip_shot, s_undo, s_undone, s_scroll_up, s_do_all, s_do_all_done, s_stale_check]


# -- the clip session: Use Active Clip on a clip the .blend already holds ----------------------------------

def s_use_clip():
    image = grab("_find")
    below = main_buttons(image)["do_all"]
    wide = [b for b in buttons(image, sidebar_rect()) if b[1] > below[1] + below[3] and b[2] > 100]
    if not wide:
        raise RuntimeError("no Use Active Clip button under the main panel's buttons")
    click(*centre(wide[0]))
    return 1.0


def s_clip_used():
    if not wait(lambda: settings().source == "CLIP", "Use Active Clip", 20):
        return None
    redraw()
    record_fit("clip chosen")
    grab("12-clip-chosen")
    step_done("use active clip", clip=settings().clip.name)
    return 0.2


def s_clip_detected():
    if not wait(lambda: not settings().busy and len(settings().photos) > 0, "the clip's detection", 120):
        return None
    redraw()
    record_fit("clip detected")
    grab("13-clip-detected")
    step_done("clip detect", views=[p.view_name for p in settings().photos], summary=settings().clip_summary)
    return 0.2


def s_clip_calibrated():
    name = settings().name
    if not wait(lambda: f"{name}.calibration.json" in bpy.data.texts, "the clip's calibration"):
        return None
    step_done("clip calibrate", rms=[round(p.rms_px, 4) for p in settings().photos])
    return 0.2


def s_clip_built():
    if not wait(lambda: collection() is not None and len(collection().objects) > 3, "the clip's build"):
        return None
    return 0.5


def s_clip_look():
    """Look Through on the active frame's row, clicked (s_pick_row scrolled the list into view)."""
    state["clip look row"] = settings().photos[settings().photos_index].view_name
    click(*centre(state["photo_buttons"]["look_through"]))
    return 1.5


def s_clip_looked():
    scene = bpy.context.scene
    if not wait(lambda: settings().looking_through == state["clip look row"], "Look Through on the frame's row", 20):
        return None
    redraw()
    record_fit("clip looking through")
    grab("14-clip-look-through")
    camera = scene.camera
    step_done("clip look through", view=state["clip look row"], frame=scene.frame_current,
              camera_view=camera.get("zhang_calib_view") if camera else None,
              background=[b.source for b in camera.data.background_images] if camera else [])
    return 0.2


def press_ctrl_numpad_0_on(obj) -> None:
    """`obj` selected alone and active, then Ctrl Numpad 0 over the viewport: the user's way of making
    it the scene camera and looking through it."""
    for other in bpy.context.view_layer.objects.selected:
        other.select_set(False)
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj
    xdo("mousemove", *viewport_spot())
    xdo("keydown", "Control_L")
    xdo("key", "KP_0")
    xdo("keyup", "Control_L")


def s_views_camera():
    """The views camera made the scene camera as a user does: it active, then Ctrl Numpad 0 over the viewport."""
    animated = next(o for o in collection().objects if o.name.endswith(" views"))
    press_ctrl_numpad_0_on(animated)
    state["animated"] = animated.name
    return 1.5


def s_views_camera_shot():
    scene = bpy.context.scene
    if not wait(lambda: scene.camera is not None and scene.camera.name == state["animated"], "Ctrl Numpad 0", 20):
        return None
    animated = scene.camera
    animated.select_set(False)
    for obj in collection().objects:  # the board's grid selected again, drawn bright as Look Through left it
        obj.select_set(obj.get("zhang_calib_role") == "board grid")
    redraw()
    record_fit("clip views camera")
    grab("15-clip-views-camera")
    step_done("clip build", frame=scene.frame_current, range=[scene.frame_start, scene.frame_end],
              clips=[c.name for c in bpy.data.movieclips],
              model=settings().clip.tracking.camera.distortion_model,
              background=[b.source for b in animated.data.background_images])
    return 0.2


# -- then a stereo rig in the same scene: the Rigs panel's Build Rig from File, and the right camera ----------

RIG_NAME = "stereo"  # the rig file is stereo.json, beside the .blend


def at_foot() -> bool:
    """Scroll the sidebar down until a scroll (given time to be handled: Blender scrolls smoothly) moves
    it no more; True then, False while it still moves."""
    left, top, right, bottom = sidebar_rect()
    image = grab("_find")[top:bottom, left:right]
    before, state["foot"] = state.get("foot"), image
    if before is not None and before.shape == image.shape and int(np.abs(before.astype(int) - image).max()) <= 8:
        state.pop("foot")
        state["foot scrolls"] = 0
        return True
    state["foot scrolls"] = state.get("foot scrolls", 0) + 1
    if state["foot scrolls"] > 12:
        raise RuntimeError("scrolled the sidebar down 12 times and it never came to rest")
    scroll_sidebar(15)
    state["settle_until"] = time.time() + 0.8
    return False


def s_rig_scroll_down():
    """Down to the foot of the sidebar, where the last sub-panel, Rigs, sits (closed)."""
    return 0.1 if at_foot() else None


def lowest_header(image) -> tuple[int, int]:
    """(top, bottom) screen rows of the lowest sub-panel header in the sidebar: the foot of the lowest run
    of rows whose strip left of the headers' arrows is one grey, other than the main panel's margin beside
    it (closed headers one under another make one run), one header tall."""
    left, top, right, bottom = sidebar_rect()
    strip = image[top:bottom, left + 12:left + 20].astype(int)
    margin = image[top:bottom, left + 3].astype(int)
    grey = (np.ptp(strip, axis=1).max(axis=1) <= 2) & (np.ptp(strip[:, 0], axis=1) <= 2)
    header = grey & (np.abs(strip[:, 0, 0] - margin[:, 0]) >= 4)
    rows = np.flatnonzero(header)
    runs = np.split(rows, np.flatnonzero(np.diff(rows) > 1) + 1) if len(rows) else []
    runs = [r for r in runs if len(r) >= 16]
    if not runs:
        raise RuntimeError("no sub-panel header at the foot of the sidebar")
    height = round(20 * bpy.context.preferences.system.ui_scale) + 1  # a header: one widget unit
    return top + int(runs[-1][-1]) - height, top + int(runs[-1][-1])


def s_rig_open_panel():
    left, _, _, _ = sidebar_rect()
    head_top, head_bottom = lowest_header(grab("_rig-header"))
    report["rig_header"] = [head_top, head_bottom]
    click(left + 60, (head_top + head_bottom) // 2)
    return 0.8


def s_rig_build_button():
    """The panel opened below the fold: down to the foot again, then its Build Rig from File (the lowest
    wide button: the panel holds no other before a rig is built)."""
    if not at_foot():
        return None
    image = grab("_rig-panel")
    left, top, right, bottom = sidebar_rect()
    wide = [b for b in buttons(image, sidebar_rect()) if b[2] > 0.6 * (right - left)]
    if not wide:
        raise RuntimeError("no Build Rig from File button under the Rigs header")
    report["rig_button"] = list(wide[-1])
    record_fit("rigs panel")
    click(*centre(wide[-1]))
    return 1.5


def s_rig_browser():
    """The file browser: click the rig file's row (the list's first: the folder holds only it and the
    .blend, which the browser's *.json filter hides), then Return."""
    if not wait(lambda: len(bpy.context.window_manager.windows) > 1, "Build Rig's file browser"):
        return None
    browser = bpy.context.window_manager.windows[-1]
    area = next(a for a in browser.screen.areas if a.type == "FILE_BROWSER")
    space = area.spaces.active
    if space.active_operator is None or space.active_operator.bl_idname != "ZHANGCALIB_OT_build_rig":
        raise RuntimeError(f"the file browser is {getattr(space.active_operator, 'bl_idname', None)}'s, not Build Rig's")
    if space.params.filename == f"{RIG_NAME}.json":
        report["rig_browser"] = {"directory": space.params.directory.decode() if isinstance(
            space.params.directory, bytes) else space.params.directory, "row_clicks": state.get("row tries", 0),
            "display": space.params.display_type}
        xdo("mousemove", *state["rig row"])
        time.sleep(0.2)
        keys("Return")
        return 1.0
    tries = state["row tries"] = state.get("row tries", 0) + 1
    if tries > 10:
        raise RuntimeError(f"ten clicks down the file list never chose {RIG_NAME}.json "
                           f"(it has {space.params.filename!r}, in {space.params.directory!r})")
    region = region_of(area, "WINDOW")
    screen_top = main_window().height - (browser.y + region.y + region.height)  # the list's top, y down
    state["rig row"] = (browser.x + region.x + region.width // 4, screen_top + 17 + 9 * tries)  # below the column titles
    click(*state["rig row"], rest=False)
    return None


def rig_objects() -> dict:
    return {o["zhang_calib_role"]: o for o in bpy.data.objects if o.get("zhang_calib_role")
            and o.users_collection and any(c.name == RIG_NAME for c in o.users_collection)}


def pixels_through(camera, points) -> list:
    """Board points (world) through a Blender camera object: pixels, centres at integers, y down."""
    from bpy_extras.object_utils import world_to_camera_view
    from mathutils import Vector

    render = bpy.context.scene.render
    width, height = render.resolution_x, render.resolution_y
    out = []
    for p in points:
        f = world_to_camera_view(bpy.context.scene, camera, Vector(p))
        out.append([f.x * width - 0.5, (1.0 - f.y) * height - 0.5])
    return out


def s_rig_built():
    if not wait(lambda: len(bpy.context.window_manager.windows) == 1
                and f"{RIG_NAME}.rig.json" in bpy.data.texts and not settings().busy, "Build Rig"):
        return None
    if not at_foot():  # the rig's box grew the panel below the fold
        return None
    redraw()
    record_fit("rig built")
    report["rig_texts"] = [t for t, _, _ in sys.modules[TEXT_MODULE].FIT_LOG]
    grab("19-rig-built")
    scene, render = bpy.context.scene, bpy.context.scene.render
    bpy.context.view_layer.update()
    data = json.loads(bpy.data.texts[f"{RIG_NAME}.rig.json"].as_string())["rig"]
    board = sys.modules[ADDON + ".zhang_calib.core.tools.blender_camera"].board_to_world(
        np.asarray(data["cameras"][0]["board"]["object_points"], float)).tolist()
    objects = rig_objects()
    names = [c["name"] for c in data["cameras"]]
    report["rig_pixels"] = {i["name"]: {c: pixels_through(objects[f"camera:{c}@{i['name']}"], board) for c in names}
                            for i in data["instants"]}
    report["rig_objects"] = sorted(o.name for o in objects.values())
    report["rig_parents"] = {o.name: o.parent.name if o.parent else None for o in objects.values() if o.type == "CAMERA"}
    report["stereo"] = {"use_multiview": render.use_multiview, "views_format": render.views_format,
                        "views": {v.name: [v.use, v.camera_suffix] for v in render.views},
                        "interocular": {o.name: o.data.stereo.interocular_distance
                                        for o in objects.values() if o.type == "CAMERA"}}
    step_done("build rig", scene_camera=scene.camera.name if scene.camera else None,
              range=[scene.frame_start, scene.frame_end], frame=scene.frame_current,
              render=[render.resolution_x, render.resolution_y])
    return 0.2


def s_rig_right_camera():
    """The rig's right camera made the scene camera as a user does: it active, Ctrl Numpad 0 over the viewport."""
    right = next(o for o in rig_objects().values() if o.name == f"{RIG_NAME}_R")
    # The clip's build out of sight (its collection's eye in the Outliner), so that the rig's board is the one seen.
    clip_build = next(c for c in bpy.data.collections if c.get("zhang_calib_role") == "collection" and c.name != RIG_NAME)
    bpy.context.view_layer.layer_collection.children[clip_build.name].hide_viewport = True
    press_ctrl_numpad_0_on(right)
    state["right"] = right.name
    return 1.5


def s_rig_right_shot():
    from bpy_extras.view3d_utils import location_3d_to_region_2d

    scene = bpy.context.scene
    r3d = area_of(main_window(), "VIEW_3D").spaces.active.region_3d
    # The view flies from one camera to the other (smooth view): in between it is a perspective view.
    if not wait(lambda: scene.camera is not None and scene.camera.name == state["right"]
                and r3d.view_perspective == "CAMERA", "Ctrl Numpad 0", 20):
        return None
    right = scene.camera
    right.select_set(False)
    rest_mouse()
    redraw()
    record_fit("rig right camera")
    grab("20-rig-right-camera")
    report["rig_camera_frame"] = camera_frame_on_screen()
    window = main_window()
    area = area_of(window, "VIEW_3D")
    region, r3d = region_of(area, "WINDOW"), area.spaces.active.region_3d
    data = json.loads(bpy.data.texts[f"{RIG_NAME}.rig.json"].as_string())["rig"]
    board = sys.modules[ADDON + ".zhang_calib.core.tools.blender_camera"].board_to_world(
        np.asarray(data["cameras"][0]["board"]["object_points"], float)).tolist()
    from mathutils import Vector

    drawn = [location_3d_to_region_2d(region, r3d, Vector(p)) for p in board]
    report["rig_viewport_board"] = [[region.x + d.x, window.height - (region.y + d.y)] for d in drawn]
    report["rig_right_pixels"] = pixels_through(right, board)
    step_done("rig right camera", scene_camera=right.name, frame=scene.frame_current,
              perspective=r3d.view_perspective, stereo_camera=area.spaces.active.stereo_3d_camera)
    finish(0)


CLIP_STEPS = [s_open, s_sidebar_open, s_default_scene, s_tab_chosen, s_use_clip, s_clip_used, s_detect,
              s_clip_detected, s_calibrate, s_clip_calibrated, s_build, s_clip_built, s_pick_row, s_clip_look,
              s_clip_looked, s_views_camera, s_views_camera_shot, s_rig_scroll_down, s_rig_open_panel,
              s_rig_build_button, s_rig_browser, s_rig_built, s_rig_right_camera, s_rig_right_shot]
# -- the names session: 17 photos whose names share a long prefix; recalibrating after a build -----------

def s_names_built():
    if not wait(lambda: collection() is not None and len(collection().objects) > 10, "the build"):
        return None
    return 0.5


def s_names_rows():
    """The photo list in view (s_pick_row scrolled to it): the rows as drawn, in the list's order."""
    redraw()
    record_fit("long names")
    grab("16-long-names")
    names = [os.path.basename(p.filepath) for p in settings().photos]
    report["rows_drawn"] = list(sys.modules[TEXT_MODULE].ROW_LOG)
    step_done("long names", photos=names, statuses=[p.status for p in settings().photos])
    click(*centre(state["photo_buttons"]["look_through"]))
    return 1.5


def s_names_looked():
    if not wait(lambda: bool(settings().looking_through), "Look Through", 20):
        return None
    redraw()
    record_fit("long names looking through")
    grab("_names-look-through")
    report["names_camera_frame"] = camera_frame_on_screen()
    step_done("names look through", view=settings().looking_through)
    click(*centre(state["photo_buttons"]["show_detection"]))
    state["detection clicked"] = time.time()
    bpy.app.timers.register(_close_detection_at_once, first_interval=0.02)
    return 1.5


def _close_detection_at_once():
    """Close Show Detection's window the moment it opens, before its fit timer (0.3 s) fires."""
    windows = bpy.context.window_manager.windows
    if len(windows) < 2:
        if time.time() - state["detection clicked"] > 10:
            report["detection_closed_after"] = None
            return None
        return 0.02
    with bpy.context.temp_override(window=windows[-1]):
        bpy.ops.wm.window_close()
    report["detection_closed_after"] = round(time.time() - state["detection clicked"], 3)
    return None


def s_names_recalibrate():
    """Another lens model, as chosen in the Model box's Distortion menu, then Calibrate (clicked) again."""
    if not wait(lambda: "detection_closed_after" in report and len(bpy.context.window_manager.windows) == 1,
                "Show Detection's window to close", 20):
        return None
    settings().model = "brown"
    return 0.5


def _stale() -> bool:
    return sys.modules[ADDON + ".zhang_calib.blender.panels.common"].build_is_stale(settings().name)


def s_names_stale():
    if not wait(_stale, "the recalibration"):
        return None
    redraw()
    record_fit("stale build")
    grab("17-stale-build")
    report["stale_texts"] = [t for t, _, _ in sys.modules[TEXT_MODULE].FIT_LOG]
    step_done("recalibrated", model=settings().model)
    image = grab("_find")
    below = main_buttons(image)["do_all"]
    wide = [b for b in buttons(image, sidebar_rect()) if b[1] > below[1] + below[3] and b[2] > 100]
    if not wide:
        raise RuntimeError("no Rebuild button under the main panel's buttons")
    click(*centre(wide[0]))
    return 1.0


def s_names_rebuilt():
    if not wait(lambda: not _stale(), "Rebuild"):
        return None
    redraw()
    record_fit("rebuilt")
    grab("18-rebuilt")
    report["rebuilt_texts"] = [t for t, _, _ in sys.modules[TEXT_MODULE].FIT_LOG]
    step_done("rebuilt", clip_model=next(c for c in bpy.data.movieclips).tracking.camera.distortion_model)
    finish(0)


NAMES_STEPS = [s_open, s_sidebar_open, s_default_scene, s_tab_chosen, s_add_photos, s_browser_return,
               s_photos_added, s_detect, s_detected, s_calibrate, s_calibrated, s_build, s_names_built,
               s_pick_row, s_names_rows, s_names_looked, s_names_recalibrate, s_scroll_up, s_calibrate,
               s_names_stale, s_names_rebuilt]

if OPTS.get("--session") == "clip":
    STEPS = CLIP_STEPS
elif OPTS.get("--session") == "names":
    STEPS = NAMES_STEPS


def tick():
    if state.get("pressing") or time.time() < state.get("settle_until", 0):
        return 0.1
    try:
        step = STEPS[state["step"]]
        delay = step()
        if delay is None:
            return 0.3
        state["step"] += 1
        return delay
    except Exception:
        report["error"] = f"step {STEPS[state['step']].__name__}: {traceback.format_exc()}"
        try:
            grab("_error")
        except Exception:  # noqa: BLE001  (the traceback above is what matters)
            pass
        finish(1)
    return None


bpy.app.timers.register(tick, first_interval=2.0)
