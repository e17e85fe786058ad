"""The compositor's node trees on both of Blender's APIs, and which of their nodes are ours.

Two APIs (docs/blender.md): 4.2-4.5 edit ``scene.node_tree`` (``scene.use_nodes``, a Composite node);
5.0 builds a ``CompositorNodeTree`` node group assigned to ``scene.compositing_node_group``, with a
Group Output. `uses_node_groups` picks by feature, not version number.

Ownership, one rule: a node tree we make is tagged (ownership.py) with the calibration's name and a
role; a node we add to any tree is named ``ZhangCalib <owner> <key>``. Rebuilding finds both again
and replaces only them; the user's own nodes and trees are never touched.
"""
from __future__ import annotations

import bpy

from . import ownership

PREFIX = "ZhangCalib"
#: Room kept between the user's nodes and ours, and the height assumed for a node not drawn yet,
#: in node-editor units (Blender 4.3.2 draws its default Render Layers node 130 tall).
MARGIN = 60.0
NODE_HEIGHT = 180.0


def uses_node_groups() -> bool:
    """True for the 5.0 compositor (scene.compositing_node_group), False for 4.2-4.5 (scene.node_tree)."""
    return "compositing_node_group" in bpy.types.Scene.bl_rna.properties


def node_name(owner: str, key: str) -> str:
    """The name of our node `key` for calibration `owner`."""
    return f"{PREFIX} {owner} {key}"


def is_our_node(node, owner: str) -> bool:
    return node.name.startswith(f"{PREFIX} {owner} ")


def ensure_node(tree, name: str, bl_idname: str, label: str, location=(0.0, 0.0), parent=None):
    """The node `name` of type `bl_idname` in `tree`, made (or remade, if its type changed) and placed.

    `location` is where the node's top-left corner goes in the editor. Blender keeps a framed node's
    `location` relative to its frame's (in every version; 4.4 adds `location_absolute`), so for a node
    in `parent` (a frame at the top level) the frame's own location is taken off.
    """
    node = tree.nodes.get(name)
    if node is not None and node.bl_idname != bl_idname:
        tree.nodes.remove(node)
        node = None
    if node is None:
        node = tree.nodes.new(bl_idname)
        node.name = name
    node.label = label
    node.parent = parent
    x, y = location
    if parent is not None:
        x, y = x - parent.location.x, y - parent.location.y
    node.location = (x, y)
    node.select = False
    return node


def editor_location(node) -> tuple[float, float]:
    """Where `node`'s top-left corner is in the editor, whatever frames hold it."""
    x, y = node.location
    parent = node.parent
    while parent is not None:
        x, y = x + parent.location.x, y + parent.location.y
        parent = parent.parent
    return float(x), float(y)


def hide_unused_outputs(node, keep=("Image",)) -> None:
    """Hide the output sockets of `node` other than `keep` (Ctrl-H in the editor shows them again):
    a Movie Clip node's offset, scale and angle, a Render Layers node's passes."""
    for socket in node.outputs:
        socket.hide = socket.name not in keep and not socket.is_linked


def remove_nodes(tree, prefix: str) -> None:
    """Remove every node of `tree` whose name starts with `prefix` + a space."""
    for node in [n for n in tree.nodes if n.name.startswith(prefix + " ")]:
        tree.nodes.remove(node)


def deselect(tree) -> None:
    """Leave nothing selected: a new node arrives selected, and a later click or G would move them all."""
    for node in tree.nodes:
        node.select = False


def ensure_group(owner: str, role: str, name: str, inputs=(), outputs=("Image",)):
    """Our CompositorNodeTree group (tagged `role`) with colour sockets `inputs` and `outputs`.

    The group's interface is made once; its nodes are the caller's to fill.
    """
    group = ownership.find(bpy.data.node_groups, owner, role)
    if group is None:
        group = bpy.data.node_groups.new(name, "CompositorNodeTree")
        ownership.tag(group, owner, role)
    elif group.name != name:
        group.name = name
    have = {(i.in_out, i.name) for i in group.interface.items_tree if i.item_type == "SOCKET"}
    for in_out, names in (("INPUT", inputs), ("OUTPUT", outputs)):
        for socket in names:
            if (in_out, socket) not in have:
                group.interface.new_socket(socket, in_out=in_out, socket_type="NodeSocketColor")
    return group


def scene_compositor(scene, owner: str):
    """(tree, the socket the compositor's result goes to) of `scene`, made if missing, on either API.

    4.2-4.5: the scene's node tree and its Composite node (one is made if there is none). 5.0: our own
    CompositorNodeTree (role "compositor"), which becomes the scene's compositor only if the scene has
    none, or ours already; its Group Output is the result.
    """
    if uses_node_groups():
        group = ensure_group(owner, "compositor", f"{owner} lens distortion")
        out = ensure_node(group, node_name(owner, "output"), "NodeGroupOutput", "Output")
        current = scene.compositing_node_group
        if current is None or ownership.is_ours(current, owner):
            scene.compositing_node_group = group
        return group, out.inputs[0]
    scene.use_nodes = True
    tree = scene.node_tree
    composite = next((n for n in tree.nodes if n.bl_idname == "CompositorNodeComposite"), None)
    if composite is None:
        composite = ensure_node(tree, node_name(owner, "output"), "CompositorNodeComposite", "Output")
    return tree, composite.inputs["Image"]


def compositor_tree(scene):
    """The node tree `scene` composites with (scene.node_tree in 4.x, compositing_node_group in 5.0),
    without making one; None when there is none."""
    if uses_node_groups():
        return scene.compositing_node_group
    return scene.node_tree if scene.use_nodes else None


def connect_result(tree, result, output, owner: str) -> bool:
    """Link `result` to the compositor's `output` unless the user drives the output with their own nodes.

    The output is ours to take when it is free, fed straight from a Render Layers node (Blender's
    default tree) or fed by one of our nodes. Returns whether it was linked.
    """
    if output.is_linked:
        source = output.links[0].from_node
        if source.bl_idname != "CompositorNodeRLayers" and not is_our_node(source, owner):
            return False
    tree.links.new(result, output)
    return True


def origin_clear_of_users_nodes(tree, owner: str) -> tuple[float, float]:
    """Where our block of nodes starts (its top-left corner): MARGIN below every node that is not ours,
    so our frames never cover the user's nodes (nor the scene's own Render Layers)."""
    theirs = [n for n in tree.nodes if not is_our_node(n, owner) and n.bl_idname != "NodeFrame"]
    if not theirs:
        return 0.0, 0.0
    corners = [editor_location(n) for n in theirs]
    left = min(x for x, _ in corners)
    # A node's drawn size is 0 until an editor draws it (background mode): assume a tall one.
    bottom = min(y - max(n.dimensions.y, NODE_HEIGHT) for n, (_, y) in zip(theirs, corners))
    return left, bottom - MARGIN
