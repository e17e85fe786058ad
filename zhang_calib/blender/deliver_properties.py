"""Settings of the deliverables (ST maps, exports, clip camera), kept on the scene as
``scene.zhang_calib_deliver`` so the panels remember them. The panel's ``scene.zhang_calib`` stays
the source of the calibration's name, sensor width and fit.
"""
from __future__ import annotations

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, PointerProperty

from ..exchange.formats import FORMATS

DIRECTION_ITEMS = (
    ("redistort", "Redistort", "Distort an undistorted (overscanned) CG render so it matches the plate"),
    ("undistort", "Undistort", "Straighten the plate to an ideal pinhole image"),
)
#: The command line's export formats (exchange/formats.py), in its order.
EXPORT_ITEMS = tuple((f.name, f.label, f.description[:1].upper() + f.description[1:]) for f in FORMATS.values())


class ZHANGCALIB_PG_deliver(bpy.types.PropertyGroup):
    direction: EnumProperty(name="Direction", items=DIRECTION_ITEMS, default="redistort")
    overscan_auto: BoolProperty(
        name="Automatic overscan", default=True,
        description="Overscan as much as the distortion needs, so the redistorted render has no black borders",
    )
    overscan: FloatProperty(name="Overscan", default=1.1, min=1.0, max=4.0, precision=3,
                            description="Render size over plate size (1 = none)")
    export_format: EnumProperty(name="Format", items=EXPORT_ITEMS, default="opencv-yaml")
    clip: PointerProperty(name="Clip", type=bpy.types.MovieClip,
                          description="The movie clip whose tracking camera gets the calibration")
    use_crop: BoolProperty(name="Video crop", default=False,
                           description="The video crops the calibrated sensor: the clip shows only part of the calibrated frame (many video modes)")
    crop_x: FloatProperty(name="X", default=0.0, min=0.0, description="Crop left edge, calibration pixels")
    crop_y: FloatProperty(name="Y", default=0.0, min=0.0, description="Crop top edge, calibration pixels")
    crop_width: FloatProperty(name="Width", default=0.0, min=0.0, description="Crop width, calibration pixels")
    crop_height: FloatProperty(name="Height", default=0.0, min=0.0, description="Crop height, calibration pixels")

    def overscan_value(self):
        """"auto" or the factor, as core/tools/overscan.py takes it."""
        return "auto" if self.overscan_auto else float(self.overscan)

    def crop(self):
        """(x, y, w, h) or None."""
        if not self.use_crop:
            return None
        return (self.crop_x, self.crop_y, self.crop_width, self.crop_height)


CLASSES = (ZHANGCALIB_PG_deliver,)


def register_extra():
    bpy.types.Scene.zhang_calib_deliver = PointerProperty(type=ZHANGCALIB_PG_deliver)


def unregister_extra():
    del bpy.types.Scene.zhang_calib_deliver
