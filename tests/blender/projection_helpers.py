"""Projecting points through Blender's own camera model, for comparison with ours."""
import bpy
import numpy as np


def pixels_through_blender(scene, cam_obj, points_world: np.ndarray) -> np.ndarray:
    """OpenCV pixels (integer centres, y down) of world points, through Blender's own camera model:
    the object's matrix_world and `calc_matrix_camera` with the scene's resolution and pixel aspect."""
    from mathutils import Vector

    render = scene.render
    width = render.resolution_x * render.resolution_percentage / 100
    height = render.resolution_y * render.resolution_percentage / 100
    depsgraph = bpy.context.evaluated_depsgraph_get()
    projection = cam_obj.calc_matrix_camera(depsgraph, x=int(width), y=int(height),
                                            scale_x=render.pixel_aspect_x, scale_y=render.pixel_aspect_y)
    full = projection @ cam_obj.matrix_world.inverted()
    out = []
    for point in points_world:
        clip = full @ Vector((*point, 1.0))
        ndc_x, ndc_y = clip.x / clip.w, clip.y / clip.w
        out.append(((ndc_x + 1) / 2 * width - 0.5, (1 - (ndc_y + 1) / 2) * height - 0.5))
    return np.array(out)


def pixels_through_world_to_camera_view(scene, cam_obj, points_world: np.ndarray) -> np.ndarray:
    """The same through bpy_extras.object_utils.world_to_camera_view (frame coordinates, y up)."""
    from bpy_extras.object_utils import world_to_camera_view
    from mathutils import Vector

    width, height = scene.render.resolution_x, scene.render.resolution_y
    out = []
    for point in points_world:
        co = world_to_camera_view(scene, cam_obj, Vector(point))
        out.append((co.x * width - 0.5, (1 - co.y) * height - 0.5))
    return np.array(out)
