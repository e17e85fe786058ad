"""A chessboard in a grey room, set up for Cycles on the CPU: the scene the rendered fisheye test set
(tests/data/fisheye/render_set.py) and the lens-grid bench (bench/grid_renders.py) both render.

The board is an emission plane (zhang_calib/blender/scene/board_plane.py), so no light bounces are
needed, only anti-aliasing samples, all of them taken (no adaptive sampling, no denoiser: either would
move edges by amounts that depend on the picture). The world is a flat grey, so a wide lens's whole
frame shows something, as a photo does. Pictures are 16-bit grey PNGs through the Standard view
transform."""
from __future__ import annotations


def board_in_grey_room(board, *, pixels_per_square: int, samples: int, grey: float):
    """Blender's scene emptied and set up with `board` (core.patterns Board) at the origin, a world of
    linear grey `grey`, and Cycles' settings above; returns the scene (its camera and resolution are
    the caller's)."""
    import bpy

    from zhang_calib.blender.scene.board_plane import build_board

    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    collection = bpy.data.collections.new("board")
    scene.collection.children.link(collection)
    build_board(collection, "truth", board, pixels_per_square=pixels_per_square)
    world = bpy.data.worlds.new("grey room")
    if not world.node_tree:  # 5.0 gives new worlds a node tree (and deprecates use_nodes)
        world.use_nodes = True
    world.node_tree.nodes["Background"].inputs["Color"].default_value = (grey, grey, grey, 1.0)
    scene.world = world
    render = scene.render
    render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.cycles.use_adaptive_sampling = False
    scene.cycles.use_denoising = False
    scene.cycles.max_bounces = 0
    render.threads_mode, render.threads = "FIXED", 2
    render.image_settings.file_format = "PNG"
    render.image_settings.color_mode = "BW"
    render.image_settings.color_depth = "16"
    scene.view_settings.view_transform = "Standard"
    return scene
