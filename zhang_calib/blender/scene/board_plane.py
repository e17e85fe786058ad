"""The board: a plane mesh of the pattern's exact printed size (plus one square of white paper) at the world origin, textured with it.

The mesh's vertices are board coordinates carried into the world by T_world_board (core/tools/blender_camera.py,
the same transform the camera poses use): the board lies on the world XY plane, printed face up and
readable from above, so looking through a view camera lines the photo up with this plane. The object
itself has an identity transform.

The plane is cut along the pattern's grid lines (through its points, one pitch beyond them, and the
paper's edges); the texture mapping is affine, so the cuts change nothing in the picture. The same
lines, over the pattern alone (not the paper around it), make `<owner> board grid`, a mesh of loose
edges only (Blender's wire display leaves out the edges between flat faces, loose edges it always
draws): Look Through shows it over the photo instead of the opaque board, and each of its lines must
sit on the photographed one. It never renders.
"""
from __future__ import annotations

import bpy
import numpy as np

from ...core.tools.blender_camera import board_to_world
from ...core.patterns import BoardSpec
from ...core.types import Board
from . import ownership
from .board_texture import board_picture, pattern_extent

ROLE = "board"
GRID_ROLE = "board grid"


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


def grid_lines(values: np.ndarray, low: float, high: float) -> np.ndarray:
    """Sorted cut positions along one axis: the points' own coordinates, one pitch beyond the outer
    ones, and the paper's edges `low`, `high` (all within [low, high])."""
    values = np.unique(np.round(np.asarray(values, float), 9))
    if len(values) >= 2:
        pitch = float(np.diff(values).min())
        values = np.concatenate([[values[0] - pitch], values, [values[-1] + pitch]])
    cuts = np.unique(np.concatenate([[low, high], values[(values > low) & (values < high)]]))
    return cuts


def _grid_mesh(mesh, x_cuts: np.ndarray, y_cuts: np.ndarray, extent) -> None:
    """The plane as a grid of quads between the cuts, UVs spanning the extent (v = 1 at y_min)."""
    x0, y0, x1, y1 = extent
    nx, ny = len(x_cuts), len(y_cuts)
    X, Y = np.meshgrid(x_cuts, y_cuts)  # row j along y, column i along x
    corners = board_to_world(np.column_stack([X.ravel(), Y.ravel()]))
    index = np.arange(nx * ny).reshape(ny, nx)
    # (i, j), (i, j+1), (i+1, j+1), (i+1, j): counter-clockwise seen from above once in the world
    # (board y runs towards world -y), so every face's normal points up, at the cameras.
    faces = [(int(index[j, i]), int(index[j + 1, i]), int(index[j + 1, i + 1]), int(index[j, i + 1]))
             for j in range(ny - 1) for i in range(nx - 1)]
    mesh.from_pydata([tuple(map(float, c)) for c in corners], [], faces)
    uv = mesh.uv_layers.new(name="UVMap")
    u = (X.ravel() - x0) / (x1 - x0)
    v = 1.0 - (Y.ravel() - y0) / (y1 - y0)
    loops = np.array([vertex for face in faces for vertex in face])
    uv.data.foreach_set("uv", np.column_stack([u[loops], v[loops]]).astype(np.float32).ravel())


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
    # Row 0 of the picture, the top of the print, is y_min; u runs along board +x.
    points = board.object_points
    _grid_mesh(mesh, grid_lines(points[:, 0], x0, x1), grid_lines(points[:, 1], y0, y1), (x0, y0, x1, y1))
    mesh.materials.clear()
    mesh.materials.append(_material(owner, _pattern_image(owner, picture)))
    mesh.update()
    obj = ownership.ensure_object(collection, owner, ROLE, f"{owner} board", mesh)
    obj.matrix_world = ((1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1))
    obj["zhang_calib_board"] = spec.describe() if spec else "points only"
    return obj


def build_board_grid(collection, owner: str, board: Board) -> bpy.types.Object:
    """`<owner> board grid`: the board's grid lines as loose edges, hidden until Look Through shows it.

    Only over the pattern's own extent (board_texture.pattern_extent): the paper around it may be
    narrower on the real board than on ours, and lines along our paper's edge would float off the
    photographed board and read as a misalignment.
    """
    spec = board_spec_of(board)
    x0, y0, x1, y1 = pattern_extent(spec, board.object_points)
    xs = grid_lines(board.object_points[:, 0], x0, x1)
    ys = grid_lines(board.object_points[:, 1], y0, y1)
    X, Y = np.meshgrid(xs, ys)
    corners = board_to_world(np.column_stack([X.ravel(), Y.ravel()]))
    index = np.arange(len(xs) * len(ys)).reshape(len(ys), len(xs))
    edges = [(int(index[j, i]), int(index[j, i + 1])) for j in range(len(ys)) for i in range(len(xs) - 1)]
    edges += [(int(index[j, i]), int(index[j + 1, i])) for j in range(len(ys) - 1) for i in range(len(xs))]
    mesh = ownership.find(bpy.data.meshes, owner, GRID_ROLE)
    if mesh is None:
        mesh = bpy.data.meshes.new(f"{owner} board grid")
        ownership.tag(mesh, owner, GRID_ROLE)
    mesh.clear_geometry()
    mesh.from_pydata([tuple(map(float, c)) for c in corners], edges, [])
    mesh.update()
    obj = ownership.ensure_object(collection, owner, GRID_ROLE, f"{owner} board grid", mesh)
    obj.matrix_world = ((1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1))
    obj.hide_render = True
    obj.display_type = "WIRE"
    return obj
