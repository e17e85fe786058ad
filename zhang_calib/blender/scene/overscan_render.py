"""The overscan render camera and the scene that renders through it, for the exact redistort path.

Undistorting barrel distortion pushes the plate's edges outwards, so CG meant to be redistorted onto the
plate must be rendered wider than the plate (core/tools/overscan.py). Blender has no overscan setting and its
resolution is per scene, so Build Scene makes:

- the camera `<name> overscan` in the collection: the plate camera's lens, its sensor (along the fitted
  side) and resolution scaled by s = W_o / W (H_o / H under a vertical fit), its shift divided by s.
  It is the ideal pinhole K_o of `overscan_camera` exactly (cx and cy move by half the added pixels).
  It is parented to the animated camera `<name> views`, so it follows the views frame by frame;
- the scene `<name> overscan render`: W_o x H_o, that camera, and the main scene as its background set,
  so everything in the main scene (the user's CG included) renders in it. It writes half-float EXR
  frames to `//<name> overscan/####.exr` (next to the .blend);
- the image `<name> overscan render`, that file sequence, which the exact redistort path reads, so the ST
  map's source is exactly the render it was made for.

Which overscan frames exist, and for what: Render Overscan Frames (blender/overscan_op.py) renders the
scene's animation and records on it (`FRAMES_KEY`) the calibration, the size and the frame range it
rendered for. `frames_ready` is true only while every frame file exists and that record matches the
current build, so frames left from an earlier calibration are never read as this one's. What the scene was
last built for (`BUILT_FOR_KEY`: the calibration's fingerprint after Build Scene, the shot's after Build
Shot) is what a render records.

Why files, not a Render Layers node of the other scene: Blender's compositor resamples another scene's
render to its own scene's resolution. Measured through the redistort path on a position-coded render:
5.0.1 scales it to fit (0.22 px off at the top and bottom edges of a 640x480 plate, from 746/640 !=
560/480), 4.2 resamples it with up to 0.87 px error. Read back from the EXR files, the same render is
exact (tests/blender/test_build_exact_paths.py).
"""
from __future__ import annotations

import os
import re

import bpy
from mathutils import Matrix

from ...core.tools.blender_camera import BlenderCameraSettings, camera_from_intrinsics, resolved_fit
from ...core.tools.overscan import OverscanCamera
from . import ownership
from .cameras import ensure_camera_data, fill_camera_data

ROLE = "overscan"
SCENE_ROLE = "overscan scene"
IMAGE_ROLE = "overscan render"
#: The overscan scene's record of the frames rendered: {"calibration": fingerprint, "size": [W_o, H_o],
#: "frames": [first, last]}.
FRAMES_KEY = "zhang_calib_frames"
#: The fingerprint of what the overscan scene was last built for (a calibration, or a shot's lenses).
BUILT_FOR_KEY = "zhang_calib_built_for"


def render_folder(owner: str) -> str:
    """`//<owner> overscan/`: where the overscan scene writes its frames, relative to the .blend."""
    return "//" + (re.sub(r'[\\/:*?"<>|]+', "_", owner).strip() or "zhang_calib") + " overscan/"


def overscan_camera_settings(oc: OverscanCamera, plate: BlenderCameraSettings, sensor_mm: float,
                             fit: str) -> BlenderCameraSettings:
    """Blender settings of the overscanned render camera K_o at W_o x H_o.

    Args:
        oc: the overscan camera (core/tools/overscan.py).
        plate: the plate cameras' settings (for the pixel aspect and the fit they resolved to).
        sensor_mm: the plate's sensor size along its fitted side, millimetres.
        fit: the plate's sensor_fit. AUTO is kept unless the overscanned frame would resolve to the
            other side, in which case the plate's resolved side is given explicitly.
    Returns:
        The settings; `lens` equals the plate's, the sensor is sensor_mm * s and the shift is the
        plate's divided by s (to float precision, since W_o - W is rounded to even pixels).
    """
    w, h = oc.plate_size
    w_o, h_o = oc.size
    side = resolved_fit(fit, w, h, plate.pixel_aspect_x, plate.pixel_aspect_y)
    if fit == "AUTO" and resolved_fit("AUTO", w_o, h_o, plate.pixel_aspect_x, plate.pixel_aspect_y) != side:
        fit = side
    scale = oc.scale_x if side == "HORIZONTAL" else oc.scale_y
    return camera_from_intrinsics(oc.K, oc.size, sensor_mm * scale, fit)


def build_overscan_render(collection, owner: str, scene, oc: OverscanCamera, settings: BlenderCameraSettings,
                          animated) -> tuple[bpy.types.Object, bpy.types.Scene]:
    """The camera `<owner> overscan` (in `collection`, following `animated`) and the scene
    `<owner> overscan render` that renders through it at oc.size. Returns (camera object, scene)."""
    name = f"{owner} overscan"
    cam = ensure_camera_data(owner, ROLE, name)
    fill_camera_data(cam, settings)
    cam.show_background_images = False
    obj = ownership.ensure_object(collection, owner, ROLE, name, cam)
    obj.parent = animated
    obj.matrix_parent_inverse = Matrix.Identity(4)
    obj.matrix_basis = Matrix.Identity(4)
    obj["zhang_calib_overscan"] = float(oc.factor)
    obj["zhang_calib_render_size"] = [int(oc.size[0]), int(oc.size[1])]

    render_scene = ownership.find(bpy.data.scenes, owner, SCENE_ROLE)
    if render_scene is None:
        render_scene = bpy.data.scenes.new(f"{owner} overscan render")
        ownership.tag(render_scene, owner, SCENE_ROLE)
        render_scene.render.engine = scene.render.engine  # the user's choice, once; theirs to change
    if render_scene.background_set is None and scene.background_set != render_scene:
        render_scene.background_set = scene
    if obj.name not in render_scene.collection.objects:
        render_scene.collection.objects.link(obj)
    render = render_scene.render
    render.resolution_x, render.resolution_y = settings.resolution_x, settings.resolution_y
    render.resolution_percentage = 100
    render.pixel_aspect_x, render.pixel_aspect_y = settings.pixel_aspect_x, settings.pixel_aspect_y
    render_scene.camera = obj
    render_scene.frame_start, render_scene.frame_end = scene.frame_start, scene.frame_end
    render.filepath = render_folder(owner)
    render.image_settings.file_format = "OPEN_EXR"
    render.image_settings.color_depth = "16"  # half float: CG colour with headroom, as comps expect
    return obj, render_scene


def overscan_render_image(owner: str, render_scene) -> bpy.types.Image:
    """The image `<owner> overscan render`: the overscan scene's EXR frames, as an image sequence
    (frame N is `####` = N, the number Blender gives frame N). Linear colour, as Blender renders."""
    image = ownership.find(bpy.data.images, owner, IMAGE_ROLE)
    w, h = render_scene.render.resolution_x, render_scene.render.resolution_y
    if image is None:
        # A placeholder of the right size until the frames exist; the files replace it when read.
        image = bpy.data.images.new(f"{owner} overscan render", w, h, float_buffer=True)
        ownership.tag(image, owner, IMAGE_ROLE)
    image.source = "SEQUENCE"
    image.filepath = render_folder(owner) + "0001.exr"
    return image


def find_render_scene(owner: str):
    """The overscan scene Build Scene made for `owner`, or None."""
    return ownership.find(bpy.data.scenes, owner, SCENE_ROLE)


def frame_files(render_scene) -> dict[int, str]:
    """{frame: the EXR file the overscan scene writes for it} over its frame range."""
    render = render_scene.render
    return {f: render.frame_path(frame=f) for f in range(render_scene.frame_start, render_scene.frame_end + 1)}


def _what_it_renders(render_scene, fingerprint: str) -> dict:
    render = render_scene.render
    return {"calibration": fingerprint, "size": [render.resolution_x, render.resolution_y],
            "frames": [render_scene.frame_start, render_scene.frame_end]}


def built_for(render_scene) -> str | None:
    """The fingerprint the overscan scene was last built for (BUILT_FOR_KEY), or None from an older build."""
    value = render_scene.get(BUILT_FOR_KEY)
    return value if isinstance(value, str) and value else None


def mark_rendered(render_scene, fingerprint: str) -> None:
    """Record that the overscan frames were rendered for the calibration `fingerprint`, at this size and range."""
    render_scene[FRAMES_KEY] = _what_it_renders(render_scene, fingerprint)


def missing_frames(render_scene) -> list[int]:
    """The frames of the overscan scene's range whose file is not on disk."""
    return [f for f, path in frame_files(render_scene).items() if not os.path.isfile(path)]


def frames_ready(render_scene, fingerprint: str) -> bool:
    """Every overscan frame is on disk, rendered for the calibration `fingerprint` at this size and range."""
    if render_scene is None:
        return False
    record = render_scene.get(FRAMES_KEY)
    if record is None or not hasattr(record, "to_dict"):
        return False
    wanted = _what_it_renders(render_scene, fingerprint)
    recorded = {key: (list(value) if hasattr(value, "__len__") and not isinstance(value, str) else value)
                for key, value in record.to_dict().items()}
    return recorded == wanted and not missing_frames(render_scene)
