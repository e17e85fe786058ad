"""Which ray Cycles renders at each pixel: a sphere round the camera whose emission is the ray's direction.

Geometry > Incoming is the unit vector from the shaded point back along the ray, in world space, so a
float EXR of `Incoming + 2` (emission stays positive) holds, at every pixel, the direction Cycles' camera
sent its ray. One sample with a 0.01 px box filter puts that ray within 0.005 px of the pixel's centre.
This measures a camera exactly, with no pattern to detect and no detector's error.
"""
from __future__ import annotations

import bpy
import numpy as np


def _direction_material() -> bpy.types.Material:
    material = bpy.data.materials.new("ray direction")
    if not material.node_tree:  # 5.0 gives new materials a node tree (and deprecates use_nodes)
        material.use_nodes = True
    nodes, links = material.node_tree.nodes, material.node_tree.links
    nodes.clear()
    geometry = nodes.new("ShaderNodeNewGeometry")
    offset = nodes.new("ShaderNodeVectorMath")
    offset.operation = "ADD"
    offset.inputs[1].default_value = (2.0, 2.0, 2.0)
    emission = nodes.new("ShaderNodeEmission")
    output = nodes.new("ShaderNodeOutputMaterial")
    links.new(geometry.outputs["Incoming"], offset.inputs[0])
    links.new(offset.outputs[0], emission.inputs["Color"])
    links.new(emission.outputs["Emission"], output.inputs["Surface"])
    return material


def render_ray_directions(scene, camera_obj, path: str) -> np.ndarray:
    """(H, W, 3) unit rays in the camera's OpenCV frame (x right, y down, z forward), row 0 at the top,
    that Cycles renders through `camera_obj` at each pixel centre of `scene`'s resolution. Every other
    object is hidden from the render meanwhile."""
    hidden = [obj for obj in scene.objects if not obj.hide_render]
    for obj in hidden:
        obj.hide_render = True
    bpy.ops.mesh.primitive_uv_sphere_add(radius=1000.0, segments=64, ring_count=32,
                                         location=camera_obj.matrix_world.translation)
    sphere = bpy.context.object
    sphere.data.materials.append(_direction_material())
    scene.camera = camera_obj
    render = scene.render
    render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 1
    scene.cycles.use_adaptive_sampling = False
    scene.cycles.use_denoising = False
    scene.cycles.pixel_filter_type = "BOX"
    scene.cycles.filter_width = 0.01
    scene.cycles.max_bounces = 0
    render.threads_mode, render.threads = "FIXED", 2
    render.image_settings.file_format = "OPEN_EXR"
    render.image_settings.color_depth = "32"
    scene.view_settings.view_transform = "Standard"
    render.filepath = path
    bpy.ops.render.render(write_still=True)
    bpy.data.objects.remove(sphere)
    for obj in hidden:
        obj.hide_render = False
    image = bpy.data.images.load(path)
    w, h = image.size
    pixels = np.array(image.pixels[:], dtype=float).reshape(h, w, image.channels)[::-1, :, :3]
    bpy.data.images.remove(image)
    world = -(pixels - 2.0)  # the ray's direction, world frame
    R = np.array(camera_obj.matrix_world.to_3x3())  # Blender camera axes in the world
    local = world @ R  # R^T d for every pixel
    cv = np.stack([local[..., 0], -local[..., 1], -local[..., 2]], axis=-1)
    return cv / np.linalg.norm(cv, axis=-1, keepdims=True)


def pixel_grid(width: int, height: int) -> np.ndarray:
    u, v = np.meshgrid(np.arange(width, dtype=float), np.arange(height, dtype=float))
    return np.stack([u, v], axis=-1)


def angle_px(a: np.ndarray, b: np.ndarray, px_per_radian: float) -> np.ndarray:
    """The angle between unit rays a and b (..., 3), in pixels of a lens with that many per radian."""
    return np.arccos(np.clip(np.einsum("...i,...i->...", a, b), -1.0, 1.0)) * px_per_radian
