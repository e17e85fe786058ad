"""The extension's entry point: Blender imports this folder as bl_ext.<repo>.zhang_calib.

Kept thin on purpose; everything lives in the zhang_calib package (relative imports only).
"""
from .zhang_calib.blender import register, unregister  # noqa: F401
