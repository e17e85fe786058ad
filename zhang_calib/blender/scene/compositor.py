"""Build Scene's compositor: the exact ST-map paths, wired to the output, and Blender's Movie
Distortion nodes beside them as the approximate alternative.

Laid out in the scene's compositor (node_tree.py picks the API), below the user's own nodes:
- "EXACT distort render": the overscan scene's rendered frames -> our redistort map (one node group).
  The CG comes out bent like the lens, at the plate's size, exact to 0.01 px in every Blender version
  (docs/stmaps.md). It drives the compositor's output once the overscan frames exist for this
  calibration (overscan_render.frames_ready; Render Overscan Frames renders them). Until then this
  scene's own render, undistorted, drives it (the "plain render" node in the same frame), so F12
  right after Build Scene gives a picture, never an empty frame; the panel says which one F12 gives.
- "EXACT undistort plate": the movie clip -> our undistort map (a node group) -> a Viewer.
- "Movie Distortion (approximate)": Blender's own node, both ways, reading the clip's lens. It is off
  by pixels in 4.4 and later and cannot take an overscanned render, so nothing uses it by default. The
  Distort node is muted (M unmutes it): active, it runs libmv's inverse solve on every pixel, which
  fails at a strong lens's frame corners and prints about a hundred "levenberg_marquardt.h:144 Failed
  to solve" lines whenever the compositor is shown (measured in Blender 4.3.2).
Build Shot (library_shot.py) builds the same exact paths for a lens that changes over the shot: their maps
are the shot's per-frame EXR sequences (stmap_nodes.MapSequence), so each frame is bent by its own lens; the
undistort path and the Movie Distortion nodes come only with a clip (its tracking camera holds one lens).
Nodes are named ZhangCalib <owner> ..., so rebuilding replaces only ours; nothing is left selected.

The layout is compact, so Home in the compositor shows every node at a readable size: each path is one
row of nodes NODE_WIDTH wide, GAP apart, in its labelled frame; the frames are stacked FRAME_GAP apart
(redistort, undistort, Movie Distortion) with the output right of the redistort row; outputs we never
link (a Movie Clip node's offsets, a render's passes) are hidden. The frames are spaced by the heights
the nodes are drawn at (NODE_HEIGHTS, measured in Blender 4.3's UI at this width).
"""
from __future__ import annotations

from dataclasses import dataclass

from ...core.tools.overscan import OverscanCamera
from ...core.tools.stmap import build_stmap
from .node_tree import (
    compositor_tree,
    connect_result,
    deselect,
    ensure_node,
    hide_unused_outputs,
    is_our_node,
    node_name,
    origin_clear_of_users_nodes,
    scene_compositor,
)
from .stmap_nodes import add_stmap_path

UNDISTORT_LABEL = "Undistort plate (approximate)"
PLAIN_LABEL = "Undistorted render: F12 shows it until overscan frames exist"
DISTORT_LABEL = "Distort render (approximate, muted)"
# Blender cuts labels at 63 bytes: the frames name the path, the nodes in them say the rest.
MOVIE_DISTORTION_FRAME = "{owner}: Movie Distortion node (approximate)"
EXACT_REDISTORT_FRAME = "{owner}: EXACT distort render (ST map), {w}x{h} overscan"
EXACT_UNDISTORT_FRAME = "{owner}: EXACT undistort plate (ST map), ideal {w}x{h}"
PER_FRAME_REDISTORT_FRAME = "{owner}: EXACT distort render (ST map per frame), {w}x{h}"
PER_FRAME_UNDISTORT_FRAME = "{owner}: EXACT undistort plate (ST map per frame), {w}x{h}"
#: Our nodes that read the clip: a shot without one removes them (an earlier build's, with an older lens).
PLATE_KEYS = ("stmap-undistort source", "stmap-undistort", "viewer", "exact-undistort",
              "plate", "undistort", "render", "distort", "frame")
#: The plain render node's key (it sits under the redistort path's group).
PLAIN_KEY = "plain render"
#: The layout, node-editor units: every node's width, the room between two nodes of a frame, between two
#: frames, and above a frame's nodes for its label (drawn at FRAME_LABEL_SIZE).
NODE_WIDTH = 170.0
GAP = 50.0
FRAME_GAP = 60.0
LABEL_ROOM = 40.0
FRAME_LABEL_SIZE = 16
#: How tall each kind of node is drawn as Build Scene sets it up, at NODE_WIDTH: the frames are spaced by
#: these (a node has no size until an editor draws it). Blender 4.3.2's UI drew them 81 (Movie Clip, no
#: preview), 97 (group), 128 (Render Layers), 124 (Movie Distortion), 96 (Viewer), 97 (Composite) tall.
NODE_HEIGHTS = {
    "CompositorNodeImage": 90.0,  # its image settings folded away
    "CompositorNodeMovieClip": 90.0,
    "CompositorNodeRLayers": 140.0,
    "CompositorNodeGroup": 110.0,
    "CompositorNodeMovieDistortion": 135.0,
    "CompositorNodeViewer": 110.0,
    "CompositorNodeComposite": 110.0,
    "NodeGroupOutput": 90.0,
}


def node_height(bl_idname: str) -> float:
    return NODE_HEIGHTS.get(bl_idname, 200.0)


def column(x: float, k: int) -> float:
    """The left edge of a frame's k-th column of nodes, the frame's nodes starting at `x`."""
    return x + k * (NODE_WIDTH + GAP)


def _place(tree, owner: str, key: str, bl_idname: str, label: str, location, frame):
    """Our node `key`, NODE_WIDTH wide, its top-left at `location`, in `frame`; no preview image (a Movie
    Clip node's is drawn above the node, over the frame's label)."""
    node = ensure_node(tree, node_name(owner, key), bl_idname, label, location, frame)
    node.width = NODE_WIDTH
    node.show_preview = False
    return node


@dataclass
class Compositor:
    """What Build Scene's compositor holds.

    Attributes:
        tree: the node tree (scene.node_tree in 4.x, our CompositorNodeTree group in 5.0).
        redistort: the exact redistort path's result socket, or None without an overscan camera.
        undistort: the exact undistort path's result socket, or None.
        redistort_source: the Image node reading the overscan scene's frames, or None.
        plain: this scene's render (a Render Layers node's output), the output until the overscan
            frames exist; None without an overscan camera.
        render_size: (W_o, H_o) the redistort path expects the CG at, or None.
        output_from: "exact", "plain", "approximate" or "" (the user's own nodes drive the output).
    """

    tree: object
    redistort: object = None
    undistort: object = None
    redistort_source: object = None
    plain: object = None
    render_size: tuple[int, int] | None = None
    output_from: str = ""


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


def find_distortion_nodes(tree, owner: str) -> dict[str, object]:
    """{'UNDISTORT': node, 'DISTORT': node} of our Movie Distortion set-up in `tree`."""
    return {distortion_type(n): n for n in tree.nodes
            if is_our_node(n, owner) and n.bl_idname == "CompositorNodeMovieDistortion"}


def _frame(tree, owner: str, key: str, label: str, location):
    frame = ensure_node(tree, node_name(owner, key), "NodeFrame", label, location)
    frame.label_size = FRAME_LABEL_SIZE
    return frame


def row_height(*kinds: str) -> float:
    """How tall a frame is whose one row holds nodes of `kinds`: its label and its tallest node."""
    return LABEL_ROOM + max(node_height(k) for k in kinds)


def _movie_distortion(tree, owner: str, clip, scene, x: float, y: float):
    """Blender's Movie Distortion nodes, both ways, in one row of a frame whose top-left is (x, y):
    plate -> Undistort, render -> Distort; returns the Distort node's output."""
    frame = _frame(tree, owner, "frame", MOVIE_DISTORTION_FRAME.format(owner=owner), (x, y))
    top = y - LABEL_ROOM
    plate = _place(tree, owner, "plate", "CompositorNodeMovieClip", "Plate (photos)", (x, top), frame)
    plate.clip = clip
    undistort = _place(tree, owner, "undistort", "CompositorNodeMovieDistortion", UNDISTORT_LABEL,
                       (column(x, 1), top), frame)
    undistort.clip = clip
    set_distortion_type(undistort, "UNDISTORT")
    render = _place(tree, owner, "render", "CompositorNodeRLayers", "CG render (plate size)",
                    (column(x, 2), top), frame)
    render.scene = scene
    distort = _place(tree, owner, "distort", "CompositorNodeMovieDistortion", DISTORT_LABEL,
                     (column(x, 3), top), frame)
    distort.clip = clip
    set_distortion_type(distort, "DISTORT")
    distort.mute = True
    tree.links.new(plate.outputs["Image"], undistort.inputs["Image"])
    tree.links.new(render.outputs["Image"], distort.inputs["Image"])
    hide_unused_outputs(plate)
    hide_unused_outputs(render)
    return distort.outputs["Image"]


MOVIE_DISTORTION_KINDS = ("CompositorNodeMovieClip", "CompositorNodeMovieDistortion", "CompositorNodeRLayers")


def _exact_paths(tree, owner: str, cal, clip, oc: OverscanCamera, scene, render_scene, render_image,
                 last_frame: int, x: float, y: float, result: Compositor, maps=None) -> float:
    """The two ST-map paths, each in one row of its labelled frame, stacked from (x, y) down: the
    overscan frames -> redistort group, this scene's plain render beside them; the plate -> undistort
    group -> Viewer. Fills `result`; returns the bottom of the lower frame. `maps` {direction:
    MapSequence} replaces `cal`'s one map per path (Build Shot's map per frame)."""
    w, h = oc.size
    redistort = maps["redistort"] if maps else build_stmap(cal, "redistort", oc)
    label = PER_FRAME_REDISTORT_FRAME if maps else EXACT_REDISTORT_FRAME
    frame = _frame(tree, owner, "exact-redistort", label.format(owner=owner, w=w, h=h), (x, y))
    top = y - LABEL_ROOM
    # An Image node on the overscan scene's EXR frames, not a Render Layers node: Blender would resample
    # another scene's render to this scene's size (overscan_render.py). Its image settings (the sequence's
    # frames) are folded away, as its label says what it reads; the sidebar's Node tab shows them.
    source = _place(tree, owner, "stmap-redistort source", "CompositorNodeImage",
                    f"Frames of '{render_scene.name}' (Render Overscan Frames)", (x, top), frame)
    source.image = render_image
    source.frame_start, source.frame_offset, source.frame_duration = 1, 0, max(1, last_frame)
    source.show_options = False
    result.redistort = add_stmap_path(tree, owner, source.outputs["Image"], redistort, (column(x, 1), top), frame)
    result.redistort.node.width = NODE_WIDTH
    result.redistort_source, result.render_size = source, (w, h)
    plain = _place(tree, owner, PLAIN_KEY, "CompositorNodeRLayers", PLAIN_LABEL, (column(x, 2), top), frame)
    plain.scene = scene
    result.plain = plain.outputs["Image"]
    hide_unused_outputs(source)
    hide_unused_outputs(plain)
    bottom = y - row_height("CompositorNodeImage", "CompositorNodeGroup", "CompositorNodeRLayers")
    if clip is None:
        return bottom
    undistort = maps["undistort"] if maps else build_stmap(cal, "undistort", oc)
    y = bottom - FRAME_GAP
    label = PER_FRAME_UNDISTORT_FRAME if maps else EXACT_UNDISTORT_FRAME
    frame = _frame(tree, owner, "exact-undistort", label.format(owner=owner, w=w, h=h), (x, y))
    top = y - LABEL_ROOM
    plate = _place(tree, owner, "stmap-undistort source", "CompositorNodeMovieClip", "Plate", (x, top), frame)
    plate.clip = clip
    result.undistort = add_stmap_path(tree, owner, plate.outputs["Image"], undistort, (column(x, 1), top), frame)
    result.undistort.node.width = NODE_WIDTH
    viewer = _place(tree, owner, "viewer", "CompositorNodeViewer", "Undistorted plate (exact)",
                    (column(x, 2), top), frame)
    tree.links.new(result.undistort, viewer.inputs["Image"])
    hide_unused_outputs(plate)
    return y - row_height("CompositorNodeMovieClip", "CompositorNodeGroup", "CompositorNodeViewer")


def build_compositor(scene, owner: str, cal, clip, oc: OverscanCamera | None = None, render_scene=None,
                     render_image=None, last_frame: int = 1, frames_ready: bool = False,
                     maps=None) -> Compositor | None:
    """Build Scene's compositor set-up for `cal` (skew 0), or None without a clip (no plate to show).

    Args:
        clip: the plate's movie clip (its tracking camera holds the lens for the Movie Distortion nodes).
        oc: the overscan render camera; None (a lens too extreme for an overscan) leaves out the exact
            paths, and the output then takes the approximate Distort node.
        render_scene, render_image: the overscan scene and the image of its rendered EXR frames.
        last_frame: the last frame of the views (the image sequence's length).
        frames_ready: the overscan frames exist for this calibration (overscan_render.frames_ready):
            the exact redistort path drives the output; else this scene's plain render does.
        maps: Build Shot's {"redistort": MapSequence, "undistort": MapSequence}, a map per frame, in place
            of `cal`'s (which may then be None); with them the redistort path is built without a clip too.
    """
    if clip is None and not (maps and oc is not None):
        return None
    tree, output = scene_compositor(scene, owner)
    x, y = origin_clear_of_users_nodes(tree, owner)
    result = Compositor(tree)
    below = y
    if oc is not None:
        below = _exact_paths(tree, owner, cal, clip, oc, scene, render_scene, render_image, last_frame, x, y,
                             result, maps) - FRAME_GAP
    if clip is None:  # a shot without a plate: no undistort path, no Movie Distortion nodes (they read a clip)
        for name in [node_name(owner, k) for k in PLATE_KEYS]:
            if name in tree.nodes:
                tree.nodes.remove(tree.nodes[name])
        distorted = None
    else:
        distorted = _movie_distortion(tree, owner, clip, scene, x, below)
    if result.redistort is not None:
        best, kind = (result.redistort, "exact") if frames_ready else (result.plain, "plain")
    else:  # no exact path (a lens too strong to overscan): the Distort node is the output
        best, kind = distorted, "approximate"
        distorted.node.mute = False
        distorted.node.label = DISTORT_LABEL.replace(", muted", "")
    if is_our_node(output.node, owner):  # right of the redistort path's frame (or of the Distort node's)
        output.node.location = (column(x, 3 if oc is not None else 4) + FRAME_GAP - GAP, y - LABEL_ROOM)
        output.node.width = NODE_WIDTH
    if connect_result(tree, best, output, owner):
        result.output_from = kind
    deselect(tree)
    return result


def connect_output(scene, owner: str, exact: bool) -> str:
    """Drive `scene`'s compositor output from the exact redistort path (`exact`) or from the plain
    render, unless the user's own nodes drive it; returns what drives it now (Compositor.output_from)."""
    tree, output = scene_compositor(scene, owner)
    node = tree.nodes.get(node_name(owner, "stmap-redistort" if exact else PLAIN_KEY))
    if node is None or not connect_result(tree, node.outputs[0], output, owner):
        return output_source(scene, owner)
    return "exact" if exact else "plain"


def output_source(scene, owner: str) -> str:
    """What drives `scene`'s compositor output: "exact" (the redistort path), "plain" (this scene's
    render, undistorted), "approximate" (Blender's Distort node), or "" (the user's nodes, or nothing)."""
    tree = compositor_tree(scene)
    if tree is None:
        return ""
    output = next((n for n in tree.nodes if n.bl_idname in ("NodeGroupOutput", "CompositorNodeComposite")), None)
    if output is None or not output.inputs or not output.inputs[0].is_linked:
        return ""
    source = output.inputs[0].links[0].from_node.name
    return {node_name(owner, "stmap-redistort"): "exact", node_name(owner, PLAIN_KEY): "plain",
            node_name(owner, "distort"): "approximate"}.get(source, "")
