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
#: Vertical room each path's frame takes, node-editor units.
ROW = 420.0
#: The plain render node's key, and how far below the redistort path's group it sits.
PLAIN_KEY = "plain render"
PLAIN_DROP = 160.0
#: Our nodes that read the clip: a shot without one removes them (an earlier build's, with an older lens).
PLATE_KEYS = ("stmap-undistort source", "stmap-undistort", "viewer", "exact-undistort",
              "plate", "undistort", "render", "distort", "frame")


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
    return ensure_node(tree, node_name(owner, key), "NodeFrame", label, location)


def _movie_distortion(tree, owner: str, clip, scene, x: float, y: float):
    """Blender's Movie Distortion nodes, both ways; returns the Distort node's output."""
    frame = _frame(tree, owner, "frame", MOVIE_DISTORTION_FRAME.format(owner=owner), (x - 40, y + 100))
    plate = ensure_node(tree, node_name(owner, "plate"), "CompositorNodeMovieClip", "Plate (photos)", (x, y), frame)
    plate.clip = clip
    undistort = ensure_node(tree, node_name(owner, "undistort"), "CompositorNodeMovieDistortion", UNDISTORT_LABEL,
                            (x + 260, y), frame)
    undistort.clip = clip
    set_distortion_type(undistort, "UNDISTORT")
    render = ensure_node(tree, node_name(owner, "render"), "CompositorNodeRLayers", "CG render (plate size)",
                         (x, y - 200), frame)
    render.scene = scene
    distort = ensure_node(tree, node_name(owner, "distort"), "CompositorNodeMovieDistortion", DISTORT_LABEL,
                          (x + 260, y - 200), frame)
    distort.clip = clip
    set_distortion_type(distort, "DISTORT")
    distort.mute = True
    tree.links.new(plate.outputs["Image"], undistort.inputs["Image"])
    tree.links.new(render.outputs["Image"], distort.inputs["Image"])
    return distort.outputs["Image"]


def _exact_paths(tree, owner: str, cal, clip, oc: OverscanCamera, scene, render_scene, render_image,
                 last_frame: int, x: float, y: float, result: Compositor, maps=None) -> None:
    """The two ST-map paths, each in its labelled frame, and this scene's plain render beside the
    redistort path; fills `result`. `maps` {direction: MapSequence} replaces `cal`'s one map per path."""
    w, h = oc.size
    redistort = maps["redistort"] if maps else build_stmap(cal, "redistort", oc)
    label = PER_FRAME_REDISTORT_FRAME if maps else EXACT_REDISTORT_FRAME
    frame = _frame(tree, owner, "exact-redistort", label.format(owner=owner, w=w, h=h), (x - 40, y + 100))
    # An Image node on the overscan scene's EXR frames, not a Render Layers node: Blender would resample
    # another scene's render to this scene's size (overscan_render.py).
    source = ensure_node(tree, node_name(owner, "stmap-redistort source"), "CompositorNodeImage",
                         f"Frames of '{render_scene.name}' (Render Overscan Frames)", (x, y), frame)
    source.image = render_image
    source.frame_start, source.frame_offset, source.frame_duration = 1, 0, max(1, last_frame)
    result.redistort = add_stmap_path(tree, owner, source.outputs["Image"], redistort, (x + 300, y), frame)
    result.redistort_source, result.render_size = source, (w, h)
    plain = ensure_node(tree, node_name(owner, PLAIN_KEY), "CompositorNodeRLayers", PLAIN_LABEL,
                        (x + 300, y - PLAIN_DROP), frame)
    plain.scene = scene
    result.plain = plain.outputs["Image"]
    if clip is None:
        return
    undistort = maps["undistort"] if maps else build_stmap(cal, "undistort", oc)
    y -= ROW
    label = PER_FRAME_UNDISTORT_FRAME if maps else EXACT_UNDISTORT_FRAME
    frame = _frame(tree, owner, "exact-undistort", label.format(owner=owner, w=w, h=h), (x - 40, y + 100))
    plate = ensure_node(tree, node_name(owner, "stmap-undistort source"), "CompositorNodeMovieClip", "Plate",
                        (x, y), frame)
    plate.clip = clip
    result.undistort = add_stmap_path(tree, owner, plate.outputs["Image"], undistort, (x + 300, y), frame)
    viewer = ensure_node(tree, node_name(owner, "viewer"), "CompositorNodeViewer", "Undistorted plate (exact)",
                         (x + 600, y), frame)
    tree.links.new(result.undistort, viewer.inputs["Image"])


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
    x, y = origin_clear_of_users_nodes(tree, owner, 3 * ROW)
    result = Compositor(tree)
    if oc is not None:
        _exact_paths(tree, owner, cal, clip, oc, scene, render_scene, render_image, last_frame, x, y, result, maps)
        y -= 2 * ROW
    if clip is None:  # a shot without a plate: no undistort path, no Movie Distortion nodes (they read a clip)
        for name in [node_name(owner, k) for k in PLATE_KEYS]:
            if name in tree.nodes:
                tree.nodes.remove(tree.nodes[name])
        distorted = None
    else:
        distorted = _movie_distortion(tree, owner, clip, scene, x, y)
    if result.redistort is not None:
        best, kind = (result.redistort, "exact") if frames_ready else (result.plain, "plain")
    else:  # no exact path (a lens too strong to overscan): the Distort node is the output
        best, kind = distorted, "approximate"
        distorted.node.mute = False
        distorted.node.label = DISTORT_LABEL.replace(", muted", "")
    if is_our_node(output.node, owner):
        output.node.location = (x + 900, y + 2 * ROW if oc is not None else y)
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
