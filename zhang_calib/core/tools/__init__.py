"""Other tools' cameras and lenses, as pure maths: Blender's camera (blender_camera.py) and movie clip
(blender_clip.py), Cycles' fisheye (cycles_fisheye.py), Nuke (nuke.py), 3DEqualizer (tde.py), their
lens formulas side by side (lens_models.py), ST maps (stmap.py), overscan (overscan.py) and map size
limits (map_limits.py). The file writers are in zhang_calib/exchange/ under the same names."""
