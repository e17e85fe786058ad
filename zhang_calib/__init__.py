"""zhang_calib: camera calibration from photos of a planar pattern (Zhang 2000), rebuilt in Blender.

The package splits into a Blender-free core (``zhang_calib.core``), OpenCV detection
(``zhang_calib.detect``), printable targets (``zhang_calib.targets``), the Blender layer
(``zhang_calib.blender``) and the command line (``python -m zhang_calib``). Imports inside the package
are relative, so it also works when Blender loads it as ``bl_ext.<repo>.zhang_calib.zhang_calib``.
"""

__version__ = "0.1.0"
