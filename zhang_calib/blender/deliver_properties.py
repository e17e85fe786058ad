"""Settings of the deliverables (ST maps, exports, clip camera), kept on the scene as
``scene.zhang_calib_deliver`` so the panels remember them. The panel's ``scene.zhang_calib`` stays
the source of the calibration's name, sensor width and fit.
"""
from __future__ import annotations

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, PointerProperty, StringProperty

from ..core.errors import CalibrationError, InputError
from ..exchange.formats import FORMATS, ExportFormat

DIRECTION_ITEMS = (
    ("redistort", "Redistort", "Distort an undistorted (overscanned) CG render so it matches the plate"),
    ("undistort", "Undistort", "Straighten the plate to an ideal pinhole image"),
)
#: The command line's export formats (exchange/formats.py), in its order; each one's number is its place
#: there, so a choice stays the same format whichever of them the menu offers.
EXPORT_ITEMS = tuple((f.name, f.label, f.description[:1].upper() + f.description[1:], i)
                     for i, f in enumerate(FORMATS.values()))
_DEFAULT_FORMAT = "opencv-yaml"
#: result text name -> (its text, the names of the formats that hold its lens): the menu asks on every
#: redraw, and reading the calibration takes longer than comparing its text.
_OFFERED: dict[str, tuple[str, list[str]]] = {}
#: The list the menu showed last: Blender keeps pointers into the strings of a dynamic enum's items.
_SHOWN: list = []


def offered_formats(context) -> list[str]:
    """The names of the formats that can hold the stored calibration's lens (every one before there is
    a calibration): a format whose writer can only refuse the lens is not offered (exchange/formats.py's
    `refusal`)."""
    from . import result_store

    scene = (context or bpy.context).scene
    settings = getattr(scene, "zhang_calib", None)
    text = None if settings is None else bpy.data.texts.get(result_store.result_text_name(settings.name))
    if text is None:
        return list(FORMATS)
    content = text.as_string()
    cached = _OFFERED.get(text.name)
    if cached is not None and cached[0] == content:
        return cached[1]
    try:
        cal, _ = result_store.load_result(settings.name)
    except (InputError, CalibrationError):
        names = list(FORMATS)  # an unreadable result: the export says why
    else:
        names = [f.name for f in FORMATS.values() if f.refusal(cal) is None]
    _OFFERED[text.name] = (content, names)
    return names


def _export_items(self, context):
    offered = set(offered_formats(context))
    _SHOWN[:] = [item for item in EXPORT_ITEMS if item[0] in offered]
    return _SHOWN


def _get_export_format(self):
    return list(FORMATS).index(self.export_format_name) if self.export_format_name in FORMATS \
        else list(FORMATS).index(_DEFAULT_FORMAT)


def _set_export_format(self, value):
    self.export_format_name = list(FORMATS)[value]


def chosen_format(context) -> ExportFormat:
    """The format chosen in the panel (it may be one the lens of a newer calibration no longer fits:
    see `offered_formats`)."""
    return FORMATS.get(context.scene.zhang_calib_deliver.export_format_name, FORMATS[_DEFAULT_FORMAT])


def chosen_format_refusal(context) -> str | None:
    """Why the chosen format cannot hold the stored lens (one line), or None when it can."""
    fmt = chosen_format(context)
    if fmt.name in offered_formats(context):
        return None
    from . import result_store
    try:
        cal, _ = result_store.load_result(context.scene.zhang_calib.name)
    except (InputError, CalibrationError):
        return None
    return fmt.refusal(cal)


class ZHANGCALIB_PG_deliver(bpy.types.PropertyGroup):
    direction: EnumProperty(name="Direction", items=DIRECTION_ITEMS, default="redistort")
    overscan_auto: BoolProperty(
        name="Automatic overscan", default=True,
        description="Overscan as much as the distortion needs, so the redistorted render has no black borders",
    )
    overscan: FloatProperty(name="Overscan", default=1.1, min=1.0, max=4.0, precision=3,
                            description="Render size over plate size (1 = none)")
    export_format: EnumProperty(name="Format", items=_export_items, get=_get_export_format, set=_set_export_format,
                                description="The file to write: only the formats that can hold this lens are offered")
    export_format_name: StringProperty(name="Format name", default=_DEFAULT_FORMAT, options={"HIDDEN"},
                                       description="The chosen export format's name (exchange/formats.py)")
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
