"""Runs *inside* Blender: install the extension zip (optionally), check it is live, calibrate through it.

Two ways in, one script, so the bpy-module tests and the real-binary tests check the same things:
  python in_blender_check.py [ARGS]                   (the bpy module; BLENDER_USER_RESOURCES set first)
  blender -b --factory-startup --python in_blender_check.py -- [ARGS]

ARGS:
  --install ZIP      install and enable ZIP with bpy.ops.extensions.package_install_files
  --photos DIR       then detect + calibrate the photos in DIR through the add-on's operators
                     (a 9x6 chessboard with 25 mm squares: tests/data/opencv-left)
  --open BLEND       open a .blend first (e.g. the batch output), then:
  --check NAME       read the calibration NAME stored in it (* = the only one) and project its board
                     through its cameras
  --lineup DIR       then measure the per-photo camera line-up (lineup_check.py) from what this Blender
                     shows: the chessboard found in each camera's background against the board through
                     the camera, and, on a position-coded EXR photo written into DIR, the display's own
                     error

The last line of stdout is `ZHANG_CALIB_RESULT <json>`; the test reads the facts from it rather than
trusting an exit code alone. Any failure is reported in that JSON as "error" (and exits 1).
"""
from __future__ import annotations

import json
import os
import sys
import traceback

ADDON = "bl_ext.user_default.zhang_calib"


def script_args() -> list[str]:
    """Arguments after `--` under a real Blender, or all of them under plain Python."""
    return sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]


def parse(argv: list[str]) -> dict[str, str]:
    out: dict[str, str] = {}
    it = iter(argv)
    for word in it:
        if not word.startswith("--"):
            raise SystemExit(f"in_blender_check: unexpected argument {word!r}")
        out[word[2:]] = next(it)
    return out


def install(bpy, zip_path: str) -> None:
    result = bpy.ops.extensions.package_install_files(
        filepath=zip_path, repo="user_default", enable_on_install=True)
    if result != {"FINISHED"}:
        raise RuntimeError(f"package_install_files returned {result}")


def module_origin(name: str) -> str | None:
    """Where the add-on's dependency was imported from (to tell bundled wheels from a system copy)."""
    module = sys.modules.get(name)
    return getattr(module, "__file__", None) if module else None


def facts(bpy) -> dict:
    """What the tests assert on: is the add-on enabled, which operators and panels it registered."""
    import addon_utils

    default, loaded = addon_utils.check(ADDON)
    ops = sorted(dir(getattr(bpy.ops, "zhangcalib", object())))
    ops = [o for o in ops if not o.startswith("_")]
    panels = sorted(name for name in dir(bpy.types) if name.startswith("ZHANGCALIB_PT_"))
    import cv2  # noqa: F401  (the add-on needs them; record where they came from)
    import numpy
    import scipy
    return {
        "blender": bpy.app.version_string,
        "python": sys.version.split()[0],
        "numpy": numpy.__version__,
        "enabled": ADDON in bpy.context.preferences.addons,
        "loaded": bool(loaded),
        "module_in_sys_modules": ADDON in sys.modules,
        "operators": ops,
        "panels": panels,
        "scipy_file": module_origin("scipy"),
        "cv2_file": module_origin("cv2"),
        "user_resources": bpy.utils.resource_path("USER"),
        "extensions_site_packages": [p for p in sys.path if "extensions" in p and ".local" in p],
    }


def calibrate_through_operators(bpy, photos: str) -> dict:
    """Drive the panel's operators the way a user would: add the folder, set the board, Do All."""
    settings = bpy.context.scene.zhang_calib
    result = bpy.ops.zhangcalib.add_photos(directory=photos, whole_folder=True)
    if result != {"FINISHED"}:
        raise RuntimeError(f"zhangcalib.add_photos returned {result}")
    settings.pattern = "chessboard"
    settings.cols, settings.rows, settings.square = 9, 6, 0.025
    result = bpy.ops.zhangcalib.do_all()
    if result != {"FINISHED"}:
        raise RuntimeError(f"zhangcalib.do_all returned {result}")
    return {"photos_in_list": len(settings.photos), **stored_result_facts(bpy, settings.name)}


def stored_result_facts(bpy, name: str) -> dict:
    """The stored calibration and, per view, its camera checked by projecting the board through it."""
    if name == "*":  # the only stored calibration, whatever it is called
        names = [t.name[:-len(".calibration.json")] for t in bpy.data.texts if t.name.endswith(".calibration.json")]
        if len(names) != 1:
            raise RuntimeError(f"expected one stored calibration, found {names}")
        name = names[0]
    text = bpy.data.texts.get(f"{name}.calibration.json")
    if text is None:
        raise RuntimeError(f"no text {name}.calibration.json in the .blend (have {[t.name for t in bpy.data.texts]})")
    cal = json.loads(text.as_string())["calibration"]
    return {"stored_result": text.name, "K": cal["K"], "distortion": cal["distortion"], "rms_px": cal["rms_px"],
            "image_size": cal["image_size"], "views": [v["name"] for v in cal["views"]],
            "cameras": sorted(o.name for o in bpy.data.objects if o.type == "CAMERA"),
            "projection_error_px": projection_errors(bpy, cal)}


def rodrigues(rvec) -> list[list[float]]:
    """Rotation matrix from an axis-angle vector (radians); written out so the check owes nothing to core."""
    import math

    x, y, z = rvec
    theta = math.sqrt(x * x + y * y + z * z)
    if theta < 1e-15:
        return [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    kx, ky, kz = x / theta, y / theta, z / theta
    c, s, v = math.cos(theta), math.sin(theta), 1 - math.cos(theta)
    return [[c + kx * kx * v, kx * ky * v - kz * s, kx * kz * v + ky * s],
            [ky * kx * v + kz * s, c + ky * ky * v, ky * kz * v - kx * s],
            [kz * kx * v - ky * s, kz * ky * v + kx * s, c + kz * kz * v]]


def projection_errors(bpy, cal: dict) -> dict[str, float]:
    """Per view: max px distance between the board corners seen through Blender's camera object
    (world_to_camera_view: its pose, lens, shift, sensor fit and the scene's pixel aspect) and the
    calibration's own pinhole projection K [R|t] X (distortion aside: Blender cameras have none).

    The board sits on the world XY plane at the origin, face up (docs/conventions.md): its points go
    into the world through the installed add-on's own board_to_world (T_world_board). Pixel centres are
    at integers, so Blender's normalised frame coordinate f maps to u = f*W - 0.5, v = (1 - f_y)*H - 0.5.
    """
    import importlib

    from bpy_extras.object_utils import world_to_camera_view
    from mathutils import Vector

    board_to_world = importlib.import_module(ADDON + ".zhang_calib.core.tools.blender_camera").board_to_world

    scene = bpy.context.scene
    width, height = cal["image_size"]
    render = scene.render
    if (render.resolution_x, render.resolution_y, render.resolution_percentage) != (width, height, 100):
        raise RuntimeError(f"render size {render.resolution_x}x{render.resolution_y} at "
                           f"{render.resolution_percentage}% is not the photos' {width}x{height}")
    (fx, skew, cx), (_, fy, cy), _ = cal["K"]
    points = cal["board"]["object_points"]
    errors = {}
    for view in cal["views"]:
        # Cameras are named after the photo's stem (left01), views after the file (left01.jpg).
        camera = bpy.data.objects.get(view["name"]) or bpy.data.objects.get(os.path.splitext(view["name"])[0])
        if camera is None or camera.type != "CAMERA":
            raise RuntimeError(f"no camera object named {view['name']!r}")
        R, t = rodrigues(view["rvec"]), view["tvec"]
        worst = 0.0
        for (X, Y), world in zip(points, board_to_world(points).tolist()):
            xc = [R[i][0] * X + R[i][1] * Y + t[i] for i in range(3)]
            u_ref = fx * xc[0] / xc[2] + skew * xc[1] / xc[2] + cx
            v_ref = fy * xc[1] / xc[2] + cy
            f = world_to_camera_view(scene, camera, Vector(world))
            u, v = f.x * width - 0.5, (1.0 - f.y) * height - 0.5
            worst = max(worst, ((u - u_ref) ** 2 + (v - v_ref) ** 2) ** 0.5)
        errors[view["name"]] = worst
    return errors


def lineup_facts(bpy, name: str, folder: str) -> dict:
    """The line-up of every view camera of the stored calibration `name` (* = the only one), measured on
    what this Blender shows (lineup_check.py); figures in px."""
    import importlib

    import numpy as np

    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import lineup_check

    addon = ADDON + ".zhang_calib"
    store = importlib.import_module(addon + ".blender.result_store")
    build = importlib.import_module(addon + ".blender.scene.build")
    board_to_world = importlib.import_module(addon + ".core.tools.blender_camera").board_to_world
    project = importlib.import_module(addon + ".core.lens.projection").project
    full_vector = importlib.import_module(addon + ".core.lens.distortion").full_vector
    importlib.import_module(addon + ".exchange.exr")  # OpenCV writes EXR only once this has run
    import cv2

    if name == "*":
        name = next(t.name[:-len(".calibration.json")] for t in bpy.data.texts if t.name.endswith(".calibration.json"))
    cal, _ = store.load_result(name)
    scene = bpy.context.scene
    corners = np.column_stack([cal.board.object_points, np.zeros(len(cal.board.object_points))])
    world = board_to_world(corners)
    cameras = {o["zhang_calib_view"]: o for o in bpy.data.objects if o.get("zhang_calib_view")}
    shown = np.concatenate([lineup_check.corner_errors(bpy, scene, cameras[v.name], world, (9, 6)) for v in cal.views])
    code_path = os.path.join(folder, "code.exr")
    if not cv2.imwrite(code_path, lineup_check.coded_photo(*cal.image_size), [cv2.IMWRITE_EXR_TYPE, cv2.IMWRITE_EXR_TYPE_FLOAT]):
        raise RuntimeError(f"could not write {code_path}")
    report = build.build_scene(scene, "coded", cal, {v.name: code_path for v in cal.views},
                               plate_dir=os.path.join(folder, "plates"), store=False)
    full = full_vector(cal.model, cal.distortion)
    coded = {v.name: float(lineup_check.coded_errors(bpy, scene, camera, world,
                                                     project(cal.K, full, v.rvec, v.tvec, corners)).max())
             for v, camera in zip(cal.views, report.cameras)}
    return {"corner_median_px": float(np.median(shown)), "corner_p95_px": float(np.percentile(shown, 95)),
            "corner_max_px": float(shown.max()), "coded_max_px": coded}


def main() -> int:
    args = parse(script_args())
    report: dict = {}
    try:
        import bpy

        if "install" in args:
            install(bpy, args["install"])
        if "open" in args:
            bpy.ops.wm.open_mainfile(filepath=args["open"])
        report.update(facts(bpy))
        if "photos" in args:
            report["calibration"] = calibrate_through_operators(bpy, args["photos"])
        if "check" in args:
            report["calibration"] = stored_result_facts(bpy, args["check"])
        if "lineup" in args:
            report["lineup"] = lineup_facts(bpy, args.get("check", "*"), args["lineup"])
    except Exception as error:  # the test prints it; a traceback here is the useful part
        report["error"] = f"{type(error).__name__}: {error}"
        report["traceback"] = traceback.format_exc()
    print("ZHANG_CALIB_RESULT " + json.dumps(report), flush=True)
    return 1 if "error" in report else 0


if __name__ == "__main__":
    code = main()
    # Under a real Blender, sys.exit inside --python does not set Blender's exit status; os._exit does.
    sys.stdout.flush()
    os._exit(code)
