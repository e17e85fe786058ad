"""The board: a plane mesh of the pattern's exact printed size (plus one square of white paper) at the world origin, textured with it.

The mesh's vertices are board coordinates carried into the world by T_world_board (core/blender_camera.py,
the same transform the camera poses use): the board lies on the world XY plane, printed face up and
readable from above, so looking through a view camera lines the photo up with this plane. The object
itself has an identity transform.
"""
from __future__ import annotations

import bpy
import numpy as np

from ...core.blender_camera import board_to_world
from ...core.patterns import BoardSpec
from ...core.types import Board
from . import ownership
from .board_texture import board_picture

ROLE = "board"


def board_spec_of(board: Board) -> BoardSpec | None:
    """The BoardSpec stored with the board's points, or None for bare point lists."""
    if not board.spec:
        return None
    return BoardSpec.from_json(board.spec, "the calibration's board")


def _pattern_image(owner: str, picture: np.ndarray) -> bpy.types.Image:
    height, width = picture.shape
    name = f"{owner} pattern"
    image = ownership.find(bpy.data.images, owner, ROLE)
    if image is not None and tuple(image.size) != (width, height):
        bpy.data.images.remove(image)
        image = None
    if image is None:
        image = bpy.data.images.new(name, width, height, alpha=False)
        ownership.tag(image, owner, ROLE)
    # Blender stores rows bottom-up; our picture's row 0 is the board's y_min edge.
    rgba = np.empty((height, width, 4), dtype=np.float32)
    rgba[..., :3] = np.flipud(picture)[..., None]
    rgba[..., 3] = 1.0
    image.pixels.foreach_set(rgba.ravel())
    image.update()
    image.pack()  # so the .blend carries it
    return image


def _material(owner: str, image: bpy.types.Image) -> bpy.types.Material:
    """Emission, so the pattern reads the same under any lighting (and renders without lights)."""
    material = ownership.find(bpy.data.materials, owner, ROLE)
    if material is None:
        material = bpy.data.materials.new(f"{owner} pattern")
        ownership.tag(material, owner, ROLE)
    if not material.node_tree:
        material.use_nodes = True
    nodes = material.node_tree.nodes
    nodes.clear()
    texture = nodes.new("ShaderNodeTexImage")
    texture.image = image
    texture.interpolation = "Linear"
    texture.extension = "EXTEND"
    emission = nodes.new("ShaderNodeEmission")
    output = nodes.new("ShaderNodeOutputMaterial")
    texture.location, emission.location, output.location = (-500, 0), (-200, 0), (100, 0)
    links = material.node_tree.links
    links.new(texture.outputs["Color"], emission.inputs["Color"])
    links.new(emission.outputs["Emission"], output.inputs["Surface"])
    return material


def build_board(collection, owner: str, board: Board, pixels_per_square: int = 96) -> bpy.types.Object:
    """The textured board plane, `<owner> board`, covering the picture's extent exactly.

    Args:
        pixels_per_square: texture resolution; 96 keeps edges sharp in close-ups.
    """
    spec = board_spec_of(board)
    picture, (x0, y0, x1, y1) = board_picture(spec, board.object_points, pixels_per_square)
    mesh = ownership.find(bpy.data.meshes, owner, ROLE)
    if mesh is None:
        mesh = bpy.data.meshes.new(f"{owner} board")
        ownership.tag(mesh, owner, ROLE)
    mesh.clear_geometry()
    # The picture's corners in board coordinates: top-left (x0, y0) (row 0, the top of the print, is
    # y_min), bottom-left, bottom-right, top-right; in the world that order runs counter-clockwise seen
    # from above, so the face's normal points up, at the cameras.
    corners = board_to_world(np.array([(x0, y0), (x0, y1), (x1, y1), (x1, y0)]))
    mesh.from_pydata([tuple(map(float, c)) for c in corners], [], [(0, 1, 2, 3)])
    uv = mesh.uv_layers.new(name="UVMap")
    # u along board +x; v = 1 on the print's top edge (y_min).
    for loop, (u, v) in zip(uv.data, [(0, 1), (0, 0), (1, 0), (1, 1)]):
        loop.uv = (u, v)
    mesh.materials.clear()
    mesh.materials.append(_material(owner, _pattern_image(owner, picture)))
    mesh.update()
    obj = ownership.ensure_object(collection, owner, ROLE, f"{owner} board", mesh)
    obj.matrix_world = ((1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1))
    obj["zhang_calib_board"] = spec.describe() if spec else "points only"
    return obj
