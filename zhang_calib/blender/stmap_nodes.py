"""Exact lens distortion in Blender's compositor: our ST map applied with the Map UV node.

Blender's Movie Distortion node is off by 1-5 px from 4.4 on and assumes its input is exactly the clip's
frame, so it cannot take an overscanned render (../shared/design/blender-facts.md, docs/stmaps.md). An ST
map computed from our model and applied with `CompositorNodeMapUV` is exact in every version:

- 5.0: one Map UV node with Interpolation = Bilinear; its STMap convention is ours (s = (u+0.5)/W, t
  from the bottom), measured to 1e-5 px.
- 4.2-4.5: Map UV has only Nearest and EWA ("Anisotropic") filtering, and EWA is biased by up to
  0.1 px. Four Nearest lookups of the neighbouring pixel centres, each weighted through the UV input's
  third channel (which Map UV multiplies in as alpha), add up to exact bilinear interpolation
  (core/stmap.py `bilinear_taps`). The colours are summed with Mix (Add) and the weights' sum
  becomes the alpha.

The map images are loaded Non-Color and channel-packed, so no colour transform or alpha
premultiplication touches the coordinates. Nodes are named "ZhangCalib <owner> stmap-<direction> ..."
so a rebuild replaces only ours.
"""
from __future__ import annotations

import os

import bpy
import numpy as np

from ..core.errors import InputError
from ..core.files import atomic_path
from ..core.stmap import StMap, bilinear_taps
from .scene.compositor import PREFIX, ensure_node


def uses_node_groups() -> bool:
    """True for the 5.0 compositor (scene.compositing_node_group), False for 4.2-4.5 (scene.node_tree)."""
    return "compositing_node_group" in bpy.types.Scene.bl_rna.properties


def has_bilinear_mapuv(node) -> bool:
    """True when Map UV offers bilinear interpolation (the 5.0 Interpolation menu socket)."""
    return "Interpolation" in node.inputs


def _as_data_image(image: bpy.types.Image) -> bpy.types.Image:
    image.colorspace_settings.name = "Non-Color"
    image.alpha_mode = "CHANNEL_PACKED"
    return image


def load_stmap_image(path: str) -> bpy.types.Image:
    """Load (or reload) an ST map EXR as a Non-Color, channel-packed float image."""
    if not os.path.isfile(path):
        raise InputError(f"cannot read the ST map {path}: no such file")
    path = os.path.abspath(path)
    for image in bpy.data.images:
        if image.filepath and os.path.abspath(bpy.path.abspath(image.filepath)) == path:
            image.reload()
            return _as_data_image(image)
    return _as_data_image(bpy.data.images.load(path))


def image_from_array(name: str, rgba: np.ndarray) -> bpy.types.Image:
    """A float image datablock holding `rgba` (H, W, 4), row 0 the top row, packed into the .blend.

    An existing image of that name and size is overwritten in place.
    """
    h, w = rgba.shape[:2]
    image = bpy.data.images.get(name)
    if image is not None and (tuple(image.size) != (w, h) or not image.is_float):
        bpy.data.images.remove(image)
        image = None
    if image is None:
        image = bpy.data.images.new(name, w, h, alpha=True, float_buffer=True)
    _as_data_image(image)
    # Blender stores rows bottom-up.
    image.pixels.foreach_set(np.ascontiguousarray(rgba[::-1], dtype=np.float32).ravel())
    image.update()
    try:
        image.pack()
    except RuntimeError:
        pass  # still usable in this session; a saved .blend then rebuilds it with Build Scene
    return image


def array_from_image(image: bpy.types.Image) -> np.ndarray:
    """(H, W, 4) float32 pixels of `image`, row 0 the top row."""
    w, h = image.size
    buffer = np.empty(w * h * 4, np.float32)
    image.pixels.foreach_get(buffer)
    return buffer.reshape(h, w, 4)[::-1]


def _set_menu(node, socket: str, value: str) -> None:
    if socket in node.inputs:
        node.inputs[socket].default_value = value


def add_stmap_nodes(tree, source_socket, stmap: StMap, base: str, location=(0.0, 0.0)):
    """Nodes that apply `stmap` to whatever `source_socket` carries; returns the result socket.

    Args:
        tree: the compositor node tree (scene.node_tree in 4.x, a CompositorNodeTree group in 5.0).
        source_socket: the image to remap (the plate for undistort, the render for redistort).
        stmap: the map; its source_size must be the source image's size.
        base: the node-name prefix, e.g. "ZhangCalib shot1 stmap-redistort".
        location: where the first node goes in the editor.
    """
    x, y = location
    probe = ensure_node(tree, f"{base} map", "CompositorNodeMapUV", f"ST map ({stmap.direction})", (x + 200, y))
    if has_bilinear_mapuv(probe):
        image = image_from_array(f"{base} map", stmap.rgba())
        uv = ensure_node(tree, f"{base} uv", "CompositorNodeImage", "ST map", (x, y - 200))
        uv.image = image
        _set_menu(probe, "Interpolation", "Bilinear")
        _set_menu(probe, "Extension X", "Clip")
        _set_menu(probe, "Extension Y", "Clip")
        tree.links.new(source_socket, probe.inputs["Image"])
        tree.links.new(uv.outputs["Image"], probe.inputs["UV"])
        return probe.outputs["Image"]

    # 4.2-4.5: four weighted Nearest lookups, summed.
    tree.nodes.remove(probe)
    colour_sum = alpha_sum = None
    for k, tap in enumerate(bilinear_taps(stmap)):
        ty = y - 260 * k
        image = image_from_array(f"{base} tap{k}", tap)
        uv = ensure_node(tree, f"{base} uv{k}", "CompositorNodeImage", f"ST map tap {k}", (x, ty))
        uv.image = image
        mapuv = ensure_node(tree, f"{base} map{k}", "CompositorNodeMapUV", f"ST map tap {k}", (x + 200, ty))
        mapuv.filter_type = "NEAREST"
        if hasattr(mapuv, "alpha"):
            mapuv.alpha = 0  # no EWA-derivative fade: the weight alone scales the lookup
        tree.links.new(source_socket, mapuv.inputs["Image"])
        tree.links.new(uv.outputs["Image"], mapuv.inputs["UV"])
        split = ensure_node(tree, f"{base} alpha{k}", "CompositorNodeSepRGBA", "alpha", (x + 400, ty - 120))
        tree.links.new(mapuv.outputs["Image"], split.inputs["Image"])
        if colour_sum is None:
            colour_sum, alpha_sum = mapuv.outputs["Image"], split.outputs["A"]
            continue
        add = ensure_node(tree, f"{base} add{k}", "CompositorNodeMixRGB", "add", (x + 600, ty))
        add.blend_type = "ADD"
        add.use_clamp = False
        add.use_alpha = False
        add.inputs["Fac"].default_value = 1.0
        tree.links.new(colour_sum, add.inputs[1])
        tree.links.new(mapuv.outputs["Image"], add.inputs[2])
        colour_sum = add.outputs["Image"]
        add_alpha = ensure_node(tree, f"{base} addalpha{k}", "CompositorNodeMath", "add alpha", (x + 600, ty - 120))
        add_alpha.operation = "ADD"
        add_alpha.use_clamp = False
        tree.links.new(alpha_sum, add_alpha.inputs[0])
        tree.links.new(split.outputs["A"], add_alpha.inputs[1])
        alpha_sum = add_alpha.outputs["Value"]
    # Mix keeps its first input's alpha; the true alpha is the sum of the weighted alphas.
    set_alpha = ensure_node(tree, f"{base} setalpha", "CompositorNodeSetAlpha", "alpha = sum of weights", (x + 800, y))
    set_alpha.mode = "REPLACE_ALPHA"
    tree.links.new(colour_sum, set_alpha.inputs["Image"])
    tree.links.new(alpha_sum, set_alpha.inputs["Alpha"])
    return set_alpha.outputs["Image"]


def remove_stmap_nodes(tree, base: str) -> None:
    """Remove the nodes `add_stmap_nodes` made under `base`."""
    for node in [n for n in tree.nodes if n.name.startswith(base + " ")]:
        tree.nodes.remove(node)


def output_socket(scene, owner: str):
    """(tree, the socket the compositor's result goes to), made if missing, for either API.

    4.2-4.5: the scene's Composite node (made if there is none); 5.0: the Group Output of our own
    CompositorNodeTree, which becomes the scene's compositor only if the scene has none.
    """
    if uses_node_groups():
        name = f"{PREFIX} {owner} ST map compositor"
        group = bpy.data.node_groups.get(name)
        if group is None:
            group = bpy.data.node_groups.new(name, "CompositorNodeTree")
        if not any(i.in_out == "OUTPUT" for i in group.interface.items_tree if i.item_type == "SOCKET"):
            group.interface.new_socket("Image", in_out="OUTPUT", socket_type="NodeSocketColor")
        out = ensure_node(group, f"{PREFIX} {owner} output", "NodeGroupOutput", "Output", (1400, 0))
        if scene.compositing_node_group is None or scene.compositing_node_group == group:
            scene.compositing_node_group = group
        return group, out.inputs[0]
    scene.use_nodes = True
    tree = scene.node_tree
    composite = next((n for n in tree.nodes if n.bl_idname == "CompositorNodeComposite"), None)
    if composite is None:
        composite = ensure_node(tree, f"{PREFIX} {owner} output", "CompositorNodeComposite", "Output", (1400, 0))
    return tree, composite.inputs["Image"]


def build_stmap_compositor(scene, owner: str, stmap: StMap, source=None, connect_output: bool = True):
    """The whole ST-map path in `scene`'s compositor: source -> map -> output.

    Args:
        scene: the scene whose compositor to build in.
        owner: the calibration's name (names the nodes).
        stmap: a redistort map (source: the CG render; the scene should render at stmap.source_size,
            the overscanned size) or an undistort map (source: the plate).
        source: a bpy Image or MovieClip to remap; None means the scene's own render (Render Layers).
        connect_output: also drive the compositor's output (Composite / Group Output) with the result;
            4.x replaces an existing link only if it comes straight from a Render Layers node.
    Returns:
        (tree, the result socket).
    """
    tree, out = output_socket(scene, owner)
    base = f"{PREFIX} {owner} stmap-{stmap.direction}"
    remove_stmap_nodes(tree, base)
    if source is None:
        node = ensure_node(tree, f"{base} source", "CompositorNodeRLayers", "CG render", (-300, 0))
        node.scene = scene
    elif isinstance(source, bpy.types.MovieClip):
        node = ensure_node(tree, f"{base} source", "CompositorNodeMovieClip", "Plate", (-300, 0))
        node.clip = source
    elif isinstance(source, bpy.types.Image):
        node = ensure_node(tree, f"{base} source", "CompositorNodeImage", "Plate", (-300, 0))
        node.image = source
    else:
        raise InputError("the ST map source must be an image, a movie clip, or None for the render")
    result = add_stmap_nodes(tree, node.outputs["Image"], stmap, base)
    if connect_output:
        free = not out.is_linked or out.links[0].from_node.bl_idname == "CompositorNodeRLayers"
        if uses_node_groups() or free or out.links[0].from_node.name.startswith(base):
            tree.links.new(result, out)
    return tree, result


def save_exr(path: str, rgba: np.ndarray) -> None:
    """Write (H, W, 4) float32 as a 32-bit float RGBA EXR with Blender's own image API (no OpenCV).

    Written to a temporary name and moved into place, so a failure leaves any old file intact.
    """
    if not path.lower().endswith(".exr"):
        raise InputError(f"{path}: an ST map is written as OpenEXR; give a file name ending in .exr")
    h, w = rgba.shape[:2]
    image = bpy.data.images.new("zhang_calib EXR writer", w, h, alpha=True, float_buffer=True)
    try:
        _as_data_image(image)
        image.pixels.foreach_set(np.ascontiguousarray(rgba[::-1], dtype=np.float32).ravel())
        with atomic_path(path) as tmp:
            image.filepath_raw = str(tmp)
            image.file_format = "OPEN_EXR"
            if hasattr(image, "use_half_precision"):
                image.use_half_precision = False
            image.save()
    except RuntimeError as error:
        raise InputError(f"could not write {path}: {error}") from None
    finally:
        bpy.data.images.remove(image)


def add_exact_paths(tree, owner: str, cal, clip, scene, overscan="auto") -> dict:
    """Build Scene's second compositor path: the ST-map versions of "Undistort plate" and "Distort
    render", added next to the Movie Distortion nodes in `tree` and left unconnected to the output, so
    the user picks (docs/stmaps.md says why they are the exact ones).

    Args:
        tree: the compositor tree Build Scene made (blender/scene/compositor.py).
        owner: the calibration's name.
        cal: the calibration (skew 0).
        clip: the plate's movie clip, or None (then only the render path is made).
        scene: the scene whose render the redistort path takes.
        overscan: as core/overscan.py takes it; the redistort map expects the render at that size.
    Returns:
        {"redistort": socket, "undistort": socket or None, "render_size": (W_o, H_o)}.
    """
    from ..core.stmap import build_stmap

    redistort = build_stmap(cal, "redistort", overscan)
    base = f"{PREFIX} {owner} stmap-redistort"
    remove_stmap_nodes(tree, base)
    w, h = redistort.camera.size
    render = ensure_node(tree, f"{base} source", "CompositorNodeRLayers", f"CG render at {w}x{h} (overscan)", (-560, -300))
    render.scene = scene
    out = {"redistort": add_stmap_nodes(tree, render.outputs["Image"], redistort, base, (-300, -300)),
           "undistort": None, "render_size": (w, h)}
    if clip is not None:
        undistort = build_stmap(cal, "undistort", redistort.camera)
        base = f"{PREFIX} {owner} stmap-undistort"
        remove_stmap_nodes(tree, base)
        plate = ensure_node(tree, f"{base} source", "CompositorNodeMovieClip", "Plate", (-560, -1500))
        plate.clip = clip
        out["undistort"] = add_stmap_nodes(tree, plate.outputs["Image"], undistort, base, (-300, -1500))
    return out
