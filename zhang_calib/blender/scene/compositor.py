"""Compositor set-ups with Blender's Movie Distortion node: undistort the plate, distort the render.

Two APIs (blender-facts.md): 4.2-4.5 edit ``scene.node_tree`` (``scene.use_nodes``, a Composite
node, ``node.distortion_type``); 5.0 builds a ``CompositorNodeTree`` node group assigned to
``scene.compositing_node_group``, with a Group Output and the type as a menu socket. `build_compositor`
picks by feature, not version number.

The set-up, labelled in the editor:
- "Undistort plate": Movie Clip -> Movie Distortion (Undistort) -> Viewer; straight photos.
- "Distort render": Render Layers -> Movie Distortion (Distort) -> the output; the CG then bends like
  the lens. In 4.4 and later the node shifts its result by a pixel or more (docs/blender.md).
Nodes are found again by name (PREFIX + owner), so rebuilding replaces only ours.
"""
from __future__ import annotations

import bpy

from . import ownership

PREFIX = "ZhangCalib"

UNDISTORT_LABEL = "Undistort plate (lens removed)"
DISTORT_LABEL = "Distort render (lens applied, matches the plate)"
# Blender cuts labels at 63 bytes: the frames name the path, the nodes in them say the rest.
MOVIE_DISTORTION_FRAME = "{owner}: Movie Distortion node (Blender's lens model)"
EXACT_REDISTORT_FRAME = "{owner}: EXACT distort render (ST map), {w}x{h} overscan"
EXACT_UNDISTORT_FRAME = "{owner}: EXACT undistort plate (ST map), ideal {w}x{h}"


def uses_node_groups() -> bool:
    """True for the 5.0 compositor (scene.compositing_node_group), False for 4.2-4.5 (scene.node_tree)."""
    return "compositing_node_group" in bpy.types.Scene.bl_rna.properties


def set_distortion_type(node, mode: str) -> None:
    """mode 'UNDISTORT' or 'DISTORT' on either API (a property up to 4.5, a menu socket in 5.0)."""
    if "Type" in node.inputs and not hasattr(node, "distortion_type"):
        node.inputs["Type"].default_value = {"UNDISTORT": "Undistort", "DISTORT": "Distort"}[mode]
    else:
        node.distortion_type = mode


def distortion_type(node) -> str:
    if "Type" in node.inputs and not hasattr(node, "distortion_type"):
        return node.inputs["Type"].default_value.upper()
    return node.distortion_type


def _node(tree, owner: str, key: str, bl_idname: str, label: str, location):
    return ensure_node(tree, f"{PREFIX} {owner} {key}", bl_idname, label, location)


def ensure_node(tree, name: str, bl_idname: str, label: str, location):
    """The node `name` of type `bl_idname` in `tree`, made (or remade, if its type changed) and placed."""
    node = tree.nodes.get(name)
    if node is not None and node.bl_idname != bl_idname:
        tree.nodes.remove(node)
        node = None
    if node is None:
        node = tree.nodes.new(bl_idname)
        node.name = name
    node.label = label
    node.location = location
    return node


def _our_nodes(tree, owner: str):
    return [n for n in tree.nodes if n.name.startswith(f"{PREFIX} {owner} ")]


def _fill(tree, owner: str, clip, scene):
    """The shared part of both APIs; returns (distort node, its output socket)."""
    frame = _node(tree, owner, "frame", "NodeFrame", MOVIE_DISTORTION_FRAME.format(owner=owner), (-600, 500))
    plate = _node(tree, owner, "plate", "CompositorNodeMovieClip", "Plate (photos)", (-560, 400))
    plate.clip = clip
    undistort = _node(tree, owner, "undistort", "CompositorNodeMovieDistortion", UNDISTORT_LABEL, (-300, 400))
    undistort.clip = clip
    set_distortion_type(undistort, "UNDISTORT")
    viewer = _node(tree, owner, "viewer", "CompositorNodeViewer", "Undistorted plate", (0, 400))
    render = _node(tree, owner, "render", "CompositorNodeRLayers", "CG render", (-560, 100))
    render.scene = scene
    distort = _node(tree, owner, "distort", "CompositorNodeMovieDistortion", DISTORT_LABEL, (-300, 100))
    distort.clip = clip
    set_distortion_type(distort, "DISTORT")
    for node in (plate, undistort, viewer, render, distort):
        node.parent = frame
    links = tree.links
    links.new(plate.outputs["Image"], undistort.inputs["Image"])
    links.new(undistort.outputs["Image"], viewer.inputs["Image"])
    links.new(render.outputs["Image"], distort.inputs["Image"])
    return distort


def _build_legacy(scene, owner: str, clip):
    """4.2-4.5: our nodes in scene.node_tree; the render goes through Distort into the Composite
    only when the Composite is free or fed straight from a Render Layers node (Blender's default)."""
    scene.use_nodes = True
    tree = scene.node_tree
    distort = _fill(tree, owner, clip, scene)
    composite = next((n for n in tree.nodes if n.bl_idname == "CompositorNodeComposite"), None)
    if composite is None:
        composite = _node(tree, owner, "output", "CompositorNodeComposite", "Output", (0, 100))
    socket = composite.inputs["Image"]
    if not socket.is_linked or socket.links[0].from_node.bl_idname == "CompositorNodeRLayers":
        tree.links.new(distort.outputs["Image"], socket)
    return tree


def _build_group(scene, owner: str, clip):
    """5.0: a node group of our own; made the scene's compositor only if the scene has none (or ours)."""
    group = ownership.find(bpy.data.node_groups, owner, "compositor")
    if group is None:
        group = bpy.data.node_groups.new(f"{owner} lens distortion", "CompositorNodeTree")
        ownership.tag(group, owner, "compositor")
    if not any(item.in_out == "OUTPUT" for item in group.interface.items_tree if item.item_type == "SOCKET"):
        group.interface.new_socket("Image", in_out="OUTPUT", socket_type="NodeSocketColor")
    distort = _fill(group, owner, clip, scene)
    output = _node(group, owner, "output", "NodeGroupOutput", "Output", (0, 100))
    group.links.new(distort.outputs["Image"], output.inputs[0])
    current = scene.compositing_node_group
    if current is None or ownership.is_ours(current, owner):
        scene.compositing_node_group = group
    return group


def build_compositor(scene, owner: str, clip):
    """Our Movie Distortion set-up for `clip`; returns the node tree it lives in."""
    if clip is None:
        return None
    return _build_group(scene, owner, clip) if uses_node_groups() else _build_legacy(scene, owner, clip)


def find_distortion_nodes(tree, owner: str) -> dict[str, object]:
    """{'UNDISTORT': node, 'DISTORT': node} of our set-up in `tree`."""
    nodes = {}
    for node in _our_nodes(tree, owner):
        if node.bl_idname == "CompositorNodeMovieDistortion":
            nodes[distortion_type(node)] = node
    return nodes


def label_exact_paths(tree, owner: str, paths: dict, render_scene, render_image, last_frame: int) -> None:
    """Frame and label the ST-map paths `stmap_nodes.add_exact_paths` made, next to the Movie Distortion
    set-up, so the two are told apart, and feed the redistort path the overscan scene's rendered frames.

    add_exact_paths reads a Render Layers node; Blender would resample another scene's render to this
    scene's size (scene/overscan_render.py), so that node is replaced by an Image node reading
    `render_image`, the overscan render's EXR sequence, frame for frame.
    """
    w, h = paths["render_size"]
    source = tree.nodes.get(f"{PREFIX} {owner} stmap-redistort source")
    if source is not None and source.bl_idname != "CompositorNodeImage":
        targets = [link.to_socket for link in source.outputs["Image"].links]
        name = source.name
        tree.nodes.remove(source)
        source = tree.nodes.new("CompositorNodeImage")
        source.name = name
        for socket in targets:
            tree.links.new(source.outputs["Image"], socket)
    if source is not None:
        source.image = render_image
        source.frame_start, source.frame_offset, source.frame_duration = 1, 0, max(1, last_frame)
        source.label = f"Frames of '{render_scene.name}' (render it first)"
        source.location = (-560, -300)
        paths["redistort_source"] = source
    for direction, label, location in (
        ("redistort", EXACT_REDISTORT_FRAME.format(owner=owner, w=w, h=h), (-600, -200)),
        ("undistort", EXACT_UNDISTORT_FRAME.format(owner=owner, w=w, h=h), (-600, -1400)),
    ):
        base = f"{PREFIX} {owner} stmap-{direction}"
        members = [n for n in tree.nodes if n.name.startswith(base + " ")]
        if not members:
            continue
        frame = _node(tree, owner, f"exact-{direction}", "NodeFrame", label, location)
        for node in members:
            node.parent = frame
