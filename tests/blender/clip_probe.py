"""Reading what Blender itself shows: a movie clip's frame through the compositor, an image's pixels."""
from __future__ import annotations

from pathlib import Path

import bpy
import numpy as np


def clip_frame(clip, frame: int, out_path) -> np.ndarray:
    """(H, W, 3) float RGB, row 0 on top: what Blender's compositor reads from `clip` at `frame`.

    A scene of its own (so the built scene is untouched) whose compositor is Movie Clip -> output and
    renders no layers; the clip is read Non-Color, so the values are the file's levels / 255.
    """
    from zhang_calib.blender.scene.node_tree import scene_compositor
    from zhang_calib.exchange.exr import read_exr

    scene = bpy.data.scenes.get("clip probe") or bpy.data.scenes.new("clip probe")
    if scene.camera is None:  # a render needs a camera, even one that draws nothing
        cam = bpy.data.objects.new("clip probe camera", bpy.data.cameras.new("clip probe camera"))
        scene.collection.objects.link(cam)
        scene.camera = cam
    clip.colorspace_settings.name = "Non-Color"
    tree, out = scene_compositor(scene, "probe")
    for layers in [n for n in tree.nodes if n.bl_idname == "CompositorNodeRLayers"]:
        tree.nodes.remove(layers)  # 4.x's default tree has one; without it nothing is rendered
    node = tree.nodes.get("probe clip") or tree.nodes.new("CompositorNodeMovieClip")
    node.name = "probe clip"
    node.clip = clip
    tree.links.new(node.outputs["Image"], out)
    render = scene.render
    render.resolution_x, render.resolution_y = clip.size
    render.resolution_percentage = 100
    render.image_settings.file_format = "OPEN_EXR"
    render.image_settings.color_depth = "32"
    scene.view_settings.view_transform = "Standard"
    # A one-frame animation: a still render of a scene other than the context's ignores its frame.
    scene.frame_start = scene.frame_end = scene.frame_current = frame
    out_path = Path(out_path)
    render.filepath = str(out_path.with_suffix("")) + "_"
    bpy.ops.render.render(animation=True, scene=scene.name)
    return read_exr(out_path.with_name(f"{out_path.stem}_{frame:04d}.exr"))[..., :3]


def image_rgb(image) -> np.ndarray:
    """(H, W, 3) float RGB, row 0 on top, of a Blender image datablock (as Blender loaded it)."""
    w, h = image.size
    buffer = np.empty(w * h * 4, np.float32)
    image.pixels.foreach_get(buffer)
    return buffer.reshape(h, w, 4)[::-1, :, :3]


def displayed_rgb(path) -> np.ndarray:
    """(H, W, 3) float RGB in [0, 1] of a photo as displayed (EXIF applied): detection's own reader."""
    from zhang_calib.detect import read_image

    picture = read_image(path)
    if picture.ndim == 2:
        picture = np.repeat(picture[..., None], 3, axis=2)
    return picture[..., 2::-1].astype(np.float64) / 255.0


def render_clip_through(clip, groups, out_path, view_transform: str = "Standard", dither: float = 0.0) -> np.ndarray:
    """(H, W, 3) uint8 RGB: `clip`'s frame 1 through the node groups `groups` in turn, rendered to an
    8-bit PNG as a user would write a plate, under `view_transform` and `dither`. A scene of its own, so the built
    scene is untouched; the clip is read in its own colour space (sRGB for photos), as Build Scene's
    compositor reads it."""
    import cv2

    from zhang_calib.blender.scene.node_tree import scene_compositor

    scene = bpy.data.scenes.get("chain probe") or bpy.data.scenes.new("chain probe")
    if scene.camera is None:
        cam = bpy.data.objects.new("chain probe camera", bpy.data.cameras.new("chain probe camera"))
        scene.collection.objects.link(cam)
        scene.camera = cam
    tree, out = scene_compositor(scene, "chain")
    for node in list(tree.nodes):
        if node.bl_idname not in ("CompositorNodeComposite", "NodeGroupOutput"):
            tree.nodes.remove(node)
    source = tree.nodes.new("CompositorNodeMovieClip")
    source.clip = clip
    socket = source.outputs["Image"]
    for group in groups:
        node = tree.nodes.new("CompositorNodeGroup")
        node.node_tree = group
        tree.links.new(socket, node.inputs[0])
        socket = node.outputs[0]
    tree.links.new(socket, out)
    render = scene.render
    render.resolution_x, render.resolution_y = clip.size
    render.resolution_percentage = 100
    render.image_settings.file_format = "PNG"
    render.image_settings.color_mode = "RGB"
    render.image_settings.color_depth = "8"
    from zhang_calib.blender.scene.colour import make_plate_safe

    make_plate_safe(scene)  # Build Scene's settings for its own scenes, then the view transform asked for
    scene.view_settings.view_transform = view_transform
    render.dither_intensity = dither
    scene.frame_start = scene.frame_end = scene.frame_current = 1
    out_path = Path(out_path)
    render.filepath = str(out_path.with_suffix("")) + "_"
    bpy.ops.render.render(animation=True, scene=scene.name)
    return cv2.imread(str(out_path.with_name(f"{out_path.stem}_0001.png")))[..., ::-1]
