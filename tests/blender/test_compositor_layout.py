"""Build Scene's compositor is laid out compactly: Home in the compositor shows every node readable.

Each node's box is its editor position (its `location` plus its frames', the way Blender nests them;
`location_absolute` where this Blender has it) and NODE_WIDTH by the height of its kind (a node has no
drawn size without an editor: the real-Blender UI test measures the drawn sizes, Blender 4.3.2's).
"""
from __future__ import annotations

import pytest

from test_compositor import build_on_a_white_plate, refuse_overscan
from zhang_calib.blender.scene import compositor

#: The whole tree (ours and Blender's default Render Layers and Composite) fits in this, editor units:
#: a Compositing workspace's node editor (about 1300 x 800 px) shows it at 0.8x or more after Home.
MOST = (1600.0, 900.0)
#: Blender's default Render Layers and Composite nodes (4.2-4.5), as tall as 4.3.2 draws the taller.
USERS_HEIGHT = 130.0


def _position(node) -> tuple[float, float]:
    if hasattr(node, "location_absolute"):
        return tuple(node.location_absolute)
    x, y, parent = node.location.x, node.location.y, node.parent
    while parent is not None:
        x, y, parent = x + parent.location.x, y + parent.location.y, parent.parent
    return x, y


def _boxes(tree) -> dict[str, tuple[float, float, float, float]]:
    """{node name: (left, bottom, right, top)} of every node but the frames (they wrap their nodes)."""
    boxes = {}
    for node in tree.nodes:
        if node.bl_idname == "NodeFrame":
            continue
        x, y = _position(node)
        height = compositor.node_height(node.bl_idname) if node.name.startswith("ZhangCalib ") else USERS_HEIGHT
        boxes[node.name] = (x, y - height, x + node.width, y)
    return boxes


def _overlaps(boxes) -> list[tuple[str, str]]:
    names = sorted(boxes)
    return [(a, b) for i, a in enumerate(names) for b in names[i + 1:]
            if boxes[a][0] < boxes[b][2] and boxes[b][0] < boxes[a][2]
            and boxes[a][1] < boxes[b][3] and boxes[b][1] < boxes[a][3]]


@pytest.fixture(params=["exact", "approximate"])
def built_tree(request, tmp_path, monkeypatch):
    """Build Scene's compositor with the exact paths, and without them (a lens too strong to overscan)."""
    if request.param == "approximate":
        refuse_overscan(monkeypatch)
    return request.param, build_on_a_white_plate(tmp_path, "shot").compositor.tree


def test_the_compositor_fits_a_home_view_and_no_two_nodes_overlap(built_tree):
    kind, tree = built_tree
    boxes = _boxes(tree)
    assert len([n for n in boxes if n.startswith("ZhangCalib ")]) >= (10 if kind == "exact" else 4)
    left, bottom = min(b[0] for b in boxes.values()), min(b[1] for b in boxes.values())
    right, top = max(b[2] for b in boxes.values()), max(b[3] for b in boxes.values())
    print(f"{kind}: {len(boxes)} nodes in {right - left:.0f} x {top - bottom:.0f} editor units")
    assert right - left <= MOST[0] and top - bottom <= MOST[1], (right - left, top - bottom)
    assert _overlaps(boxes) == []


def test_every_node_of_ours_is_a_readable_width_and_framed(built_tree):
    kind, tree = built_tree
    ours = [n for n in tree.nodes if n.name.startswith("ZhangCalib ") and n.bl_idname != "NodeFrame"]
    assert all(140 <= n.width <= 200 for n in ours), [(n.name, n.width) for n in ours]
    outputs = ("NodeGroupOutput", "CompositorNodeComposite")
    assert all(n.parent is not None for n in ours if n.bl_idname not in outputs)
    frames = {n.parent.name for n in ours if n.parent is not None}
    assert len(frames) == (3 if kind == "exact" else 1)


def test_nodes_in_a_frame_sit_where_the_layout_put_them_in_the_editor(built_tree):
    """A framed node's `location` is relative to its frame: the Movie Clip node of the Movie Distortion
    frame is at the frame's own corner, under its label, not twice as far from the origin."""
    _, tree = built_tree
    frame = tree.nodes["ZhangCalib shot frame"]
    plate = tree.nodes["ZhangCalib shot plate"]
    assert plate.parent == frame
    x, y = _position(plate)
    assert x == pytest.approx(frame.location.x) and y == pytest.approx(frame.location.y - compositor.LABEL_ROOM)


def test_rebuilding_leaves_the_layout_as_it_was(built_tree, tmp_path):
    _, tree = built_tree
    before = _boxes(tree)
    build_on_a_white_plate(tmp_path, "shot")
    assert _boxes(tree) == before
