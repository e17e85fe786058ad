"""Exact lens distortion in Blender's compositor: our ST map applied with the Map UV node.

Blender's Movie Distortion node is off by pixels from 4.4 on and assumes its input is exactly the clip's
frame, so it cannot take an overscanned render (docs/stmaps.md). An ST map computed from our model and
applied with `CompositorNodeMapUV` is exact in every version:

- 5.0: one Map UV node with Interpolation = Bilinear; its STMap convention is ours (s = (u+0.5)/W, t
  from the bottom), measured to 1e-5 px.
- 4.2-4.5: Map UV has only Nearest and EWA ("Anisotropic") filtering, and EWA is biased by up to
  0.1 px. Four Nearest lookups of the neighbouring pixel centres, each weighted through the UV input's
  third channel (which Map UV multiplies in as alpha), add up to exact bilinear interpolation
  (core/tools/stmap.py `bilinear_taps`). The colours are summed with Mix (Add) and the weights' sum
  becomes the alpha.

A map that changes from frame to frame (a zoom shot, scene/library_shot.py) is a `MapSequence`: EXR files
numbered by frame, read by the same nodes as an image sequence whose frame N is the file numbered N
(`set_sequence_frames`), so the compositor applies each frame's own lens. In 4.2-4.5 each of the four taps
is a sequence of its own (`MapSequence.tap_path`).

Each path is one node group, "<owner>: exact undistort (ST map)" or "... redistort ...", with one Image
input and one Image output, so the compositor shows one readable node instead of two dozen. The map
images are loaded Non-Color and channel-packed, so no colour transform or alpha premultiplication
touches the coordinates.
"""
from __future__ import annotations

import os
from dataclasses import dataclass

import bpy

from ...core.errors import InputError
from ...core.tools.stmap import StMap, bilinear_taps
from .node_tree import connect_result, ensure_group, ensure_node, node_name, scene_compositor
from .stmap_images import as_data_image, image_from_array

GROUP_NAME = "{owner}: exact {direction} (ST map)"
SEQUENCE_GROUP_NAME = "{owner}: exact {direction} (ST map per frame)"
#: The folder, inside a MapSequence's folder, of the four taps' sequences (4.2-4.5 only).
TAPS_FOLDER = "taps"


@dataclass(frozen=True)
class MapSequence:
    """One ST map per frame on disk: `<folder>/<direction>.####.exr` for frames first..last (#### = the
    frame number), and where Map UV has no bilinear filter its four taps,
    `<folder>/taps/<direction>-tap<k>.####.exr`."""

    folder: str
    direction: str
    first: int
    last: int

    def path(self, frame: int) -> str:
        return os.path.join(self.folder, f"{self.direction}.{frame:04d}.exr")

    def tap_path(self, k: int, frame: int) -> str:
        return os.path.join(self.folder, TAPS_FOLDER, f"{self.direction}-tap{k}.{frame:04d}.exr")


def map_uv_is_bilinear() -> bool:
    """True when this Blender's Map UV node interpolates bilinearly (5.0), so one map image is enough;
    False when the four taps are needed (4.2-4.5). Asked of a Map UV node in a scratch group."""
    scratch = bpy.data.node_groups.new("zhang_calib Map UV probe", "CompositorNodeTree")
    try:
        return has_bilinear_mapuv(scratch.nodes.new("CompositorNodeMapUV"))
    finally:
        bpy.data.node_groups.remove(scratch)


def sequence_image(name: str, first_file: str) -> bpy.types.Image:
    """The image `name` reading the numbered EXR files of which `first_file` is one, as an image sequence
    (Non-Color, channel-packed, like every map image). An image of that name is re-pointed and reloaded."""
    image = bpy.data.images.get(name)
    if image is not None and (image.packed_file is not None or image.source not in ("FILE", "SEQUENCE")):
        bpy.data.images.remove(image)  # a still map of the same name, packed into the .blend
        image = None
    if image is None:
        image = bpy.data.images.load(first_file)
        image.name = name
    image.source = "SEQUENCE"
    image.filepath = first_file
    as_data_image(image)
    image.reload()
    return image


def set_sequence_frames(node, first: int, last: int) -> None:
    """Make an Image node read its sequence's file numbered N at scene frame N, for frames first..last
    (before and after them it holds the first and the last)."""
    node.frame_start = first
    node.frame_offset = first - 1
    node.frame_duration = last - first + 1
    node.use_cyclic = False
    node.use_auto_refresh = True


def has_bilinear_mapuv(node) -> bool:
    """True when Map UV offers bilinear interpolation (the 5.0 Interpolation menu socket)."""
    return "Interpolation" in node.inputs


def _set_menu(node, socket: str, value: str) -> None:
    if socket in node.inputs:
        node.inputs[socket].default_value = value


def _sequence_image(base: str, sequence: MapSequence, k=None):
    """The image of a MapSequence's map (k None) or of its k-th tap."""
    first = sequence.path(sequence.first) if k is None else sequence.tap_path(k, sequence.first)
    return sequence_image(f"{base} {'map' if k is None else f'tap{k}'} sequence", first)


def _fill(group, owner: str, stmap) -> None:
    """The group's nodes: Group Input -> the map lookups -> Group Output (the group is emptied first).
    `stmap` is a StMap (one map, packed) or a MapSequence (a map per frame)."""
    group.nodes.clear()
    base = f"{owner} stmap-{stmap.direction}"
    sequence = stmap if isinstance(stmap, MapSequence) else None

    def image_node(key: str, label: str, location, still, k=None):
        """An Image node of the map (k None) or its k-th tap: `still` (name, array) packed, or the sequence."""
        node = ensure_node(group, key, "CompositorNodeImage", label, location)
        if sequence is None:
            node.image = image_from_array(*still)
        else:
            node.image = _sequence_image(base, sequence, k)
            set_sequence_frames(node, sequence.first, sequence.last)
        return node

    group_input = group.nodes.new("NodeGroupInput")
    group_input.location = (-300, 0)
    source = group_input.outputs[0]
    output = group.nodes.new("NodeGroupOutput")
    output.location = (1100, 0)
    group_input.select = output.select = False  # new nodes arrive selected
    probe = ensure_node(group, "map", "CompositorNodeMapUV", f"ST map ({stmap.direction})", (200, 0))
    if has_bilinear_mapuv(probe):
        uv = image_node("uv", "ST map per frame" if sequence else "ST map", (0, -200),
                        None if sequence else (f"{base} map", stmap.rgba()))
        _set_menu(probe, "Interpolation", "Bilinear")
        _set_menu(probe, "Extension X", "Clip")
        _set_menu(probe, "Extension Y", "Clip")
        group.links.new(source, probe.inputs["Image"])
        group.links.new(uv.outputs["Image"], probe.inputs["UV"])
        group.links.new(probe.outputs["Image"], output.inputs[0])
        return
    group.nodes.remove(probe)  # 4.2-4.5: four weighted Nearest lookups, summed
    colour_sum = alpha_sum = None
    taps = None if sequence else bilinear_taps(stmap)
    for k in range(4):
        y = -260 * k
        uv = image_node(f"uv{k}", f"ST map tap {k}" + (" per frame" if sequence else ""), (0, y),
                        None if sequence else (f"{base} tap{k}", taps[k]), k)
        mapuv = ensure_node(group, f"map{k}", "CompositorNodeMapUV", f"ST map tap {k}", (200, y))
        mapuv.filter_type = "NEAREST"
        if hasattr(mapuv, "alpha"):
            mapuv.alpha = 0  # no EWA-derivative fade: the weight alone scales the lookup
        group.links.new(source, mapuv.inputs["Image"])
        group.links.new(uv.outputs["Image"], mapuv.inputs["UV"])
        split = ensure_node(group, f"alpha{k}", "CompositorNodeSepRGBA", "alpha", (400, y - 120))
        group.links.new(mapuv.outputs["Image"], split.inputs["Image"])
        if colour_sum is None:
            colour_sum, alpha_sum = mapuv.outputs["Image"], split.outputs["A"]
            continue
        add = ensure_node(group, f"add{k}", "CompositorNodeMixRGB", "add", (600, y))
        add.blend_type = "ADD"
        add.use_clamp = False
        add.use_alpha = False
        add.inputs["Fac"].default_value = 1.0
        group.links.new(colour_sum, add.inputs[1])
        group.links.new(mapuv.outputs["Image"], add.inputs[2])
        colour_sum = add.outputs["Image"]
        add_alpha = ensure_node(group, f"addalpha{k}", "CompositorNodeMath", "add alpha", (600, y - 120))
        add_alpha.operation = "ADD"
        add_alpha.use_clamp = False
        group.links.new(alpha_sum, add_alpha.inputs[0])
        group.links.new(split.outputs["A"], add_alpha.inputs[1])
        alpha_sum = add_alpha.outputs["Value"]
    # Mix keeps its first input's alpha; the true alpha is the sum of the weighted alphas.
    set_alpha = ensure_node(group, "setalpha", "CompositorNodeSetAlpha", "alpha = sum of weights", (800, 0))
    set_alpha.mode = "REPLACE_ALPHA"
    group.links.new(colour_sum, set_alpha.inputs["Image"])
    group.links.new(alpha_sum, set_alpha.inputs["Alpha"])
    group.links.new(set_alpha.outputs["Image"], output.inputs[0])


def stmap_group(owner: str, stmap: StMap | MapSequence):
    """The node group that applies `stmap` (one map, or a MapSequence) to its Image input: made, or
    refilled with this map."""
    template = SEQUENCE_GROUP_NAME if isinstance(stmap, MapSequence) else GROUP_NAME
    name = template.format(owner=owner, direction=stmap.direction)
    group = ensure_group(owner, f"stmap-{stmap.direction}", name, inputs=("Image",), outputs=("Image",))
    _fill(group, owner, stmap)
    return group


def add_stmap_path(tree, owner: str, source_socket, stmap: StMap | MapSequence, location=(0.0, 0.0), parent=None):
    """A group node in `tree` applying `stmap` (one map, or a MapSequence) to whatever `source_socket`
    carries; returns its output.

    Args:
        tree: the compositor node tree (scene.node_tree in 4.x, a CompositorNodeTree group in 5.0).
        source_socket: the image to remap (the plate for undistort, the render for redistort); its
            size must be the map's source_size.
    """
    group = stmap_group(owner, stmap)
    node = ensure_node(tree, node_name(owner, f"stmap-{stmap.direction}"), "CompositorNodeGroup",
                       group.name, location, parent)
    node.node_tree = group
    tree.links.new(source_socket, node.inputs[0])
    return node.outputs[0]


def build_stmap_compositor(scene, owner: str, stmap: StMap, source=None, connect_output: bool = True):
    """The whole ST-map path in `scene`'s compositor: source -> map -> output.

    Args:
        scene: the scene whose compositor to build in.
        owner: the calibration's name (names the nodes).
        stmap: a redistort map (source: the CG render; the scene should render at stmap.source_size,
            the overscanned size) or an undistort map (source: the plate).
        source: a bpy Image or MovieClip to remap; None means the scene's own render (Render Layers).
        connect_output: also drive the compositor's output with the result, unless the user's own nodes
            drive it (node_tree.connect_result).
    Returns:
        (tree, the result socket).
    """
    tree, out = scene_compositor(scene, owner)
    key = f"stmap-{stmap.direction} source"
    if source is None:
        node = ensure_node(tree, node_name(owner, key), "CompositorNodeRLayers", "CG render", (-300, 0))
        node.scene = scene
    elif isinstance(source, bpy.types.MovieClip):
        node = ensure_node(tree, node_name(owner, key), "CompositorNodeMovieClip", "Plate", (-300, 0))
        node.clip = source
    elif isinstance(source, bpy.types.Image):
        node = ensure_node(tree, node_name(owner, key), "CompositorNodeImage", "Plate", (-300, 0))
        node.image = source
    else:
        raise InputError("the ST map source must be an image, a movie clip, or None for the render")
    result = add_stmap_path(tree, owner, node.outputs["Image"], stmap)
    if connect_output:
        connect_result(tree, result, out, owner)
    return tree, result
