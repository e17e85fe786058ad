"""Calibration files other tools read and write, and EXR images outside Blender.

- `opencv_files`: OpenCV FileStorage YAML and JSON (camera_matrix, distortion_coefficients,
  image_width, image_height), written and read with cv2.FileStorage itself.
- `summary`: a plain text summary for people.
- `load`: open any calibration file we understand (ours, OpenCV YAML/JSON) by its content.
- `exr`: 32-bit float EXR through OpenCV, for ST maps written outside Blender.

This package may import cv2; `zhang_calib.core` never does.
"""
