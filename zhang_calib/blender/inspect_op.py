"""Look at the calibration: Show Detection (a photo with its detected and reprojected corners, the
residuals magnified, the untrusted region shaded) and the quality maps (coverage, uncertainty), each in
an Image Editor of its own (image_window.py).

Drawn into image datablocks, `<name> check: <photo>` and `<name> coverage` / `<name> uncertainty`; the
photo itself is not changed. The photo is read as displayed (its EXIF orientation applied), the
picture detection measured the points in.
"""
from __future__ import annotations

import bpy
from bpy.props import EnumProperty, IntProperty
from bpy.types import Operator

from ..core.lens.distortion import full_vector
from ..core.errors import InputError
from ..core.lens.projection import project
from . import result_store, settings_bridge
from .detection_overlay import draw_detection
from .image_window import check_image, rgba_from_bgr8, show_image
from .polls import has_active_photo, has_result
from .reporting import reports_errors
from .scene.clip_lens import trusted_region
from .viewport import redraw_all


def detection_image(settings, photo) -> tuple[bpy.types.Image, float | None]:
    """The check image of one photo row, drawn afresh; (image, arrow magnification or None)."""
    from ..detect import read_image

    path = settings_bridge.photo_path(photo)
    view_name = photo.view_name
    if not view_name:
        raise InputError(f"{bpy.path.basename(path)}: not detected yet; press Detect")
    obs, failures, _ = result_store.load_observations(settings.name)
    view = next((v for v in obs.views if v.name == view_name), None)
    if view is None:
        raise InputError(f"{view_name}: {failures.get(view_name) or photo.message or 'not detected'}")
    reprojected = inlier = rms = trusted = None
    if result_store.has_result(settings.name):
        cal, _ = result_store.load_result(settings.name)
        result = next((v for v in cal.views if v.name == view_name), None)
        if result is not None:
            reprojected = project(cal.K, full_vector(cal.model, cal.distortion), result.rvec, result.tvec,
                                  cal.board.object_points[view.point_ids], model=cal.model)
            by_id = dict(zip(result.point_ids.tolist(), result.inlier.tolist()))
            inlier = [by_id.get(int(i), True) for i in view.point_ids]
            rms = result.rms_px
            trusted = trusted_region(cal)
    try:
        picture = read_image(path)
    except Exception as error:  # noqa: BLE001  (unreadable now: say which photo)
        raise InputError(f"{view_name}: cannot read {path}: {error}") from None
    drawn, scale = draw_detection(picture, view_name, view.image_points, reprojected, inlier, rms, trusted)
    height, width = drawn.shape[:2]
    image = check_image(f"{settings.name} check: {view_name}", "detection", rgba_from_bgr8(drawn), width, height)
    return image, scale


class ZHANGCALIB_OT_show_detection(Operator):
    """Show the active photo with its detected (green) and reprojected (red) corners, the residuals magnified, in an Image Editor of its own"""

    bl_idname = "zhangcalib.show_detection"
    bl_label = "Show Detection"
    bl_options = {"REGISTER"}

    step: IntProperty(name="Step", default=0, options={"SKIP_SAVE"},
                      description="Show the previous (-1) or next (+1) detected photo instead of the active one")

    @classmethod
    def poll(cls, context):
        return has_active_photo(context)

    @reports_errors
    def execute(self, context):
        settings = context.scene.zhang_calib
        if self.step:
            detected = [i for i, p in enumerate(settings.photos) if p.view_name and p.point_count]
            if not detected:
                raise InputError("no photo has been detected yet; press Detect")
            later = [i for i in detected if (i - settings.photos_index) * self.step > 0]
            settings.photos_index = (min(later, key=lambda i: abs(i - settings.photos_index)) if later
                                     else (detected[0] if self.step > 0 else detected[-1]))
        photo = settings.photos[settings.photos_index]
        image, scale = detection_image(settings, photo)
        if not show_image(context, image):
            self.report({"INFO"}, f"open the image {image.name!r} in an Image Editor")
        else:
            note = f"; residuals drawn x{scale:g}" if scale else ""
            self.report({"INFO"}, f"{photo.view_name}{note}")
        redraw_all(context)
        return {"FINISHED"}


FIGURES = (
    ("COVERAGE", "Coverage", "Where the board's corners were, with the trusted region's border"),
    ("UNCERTAINTY", "Uncertainty", "The projection's standard deviation across the frame, px"),
)


def quality_images(name: str, cal) -> dict[str, bpy.types.Image]:
    """{"COVERAGE": image, "UNCERTAINTY": image}: the report's figures (exchange/figures.py) as images."""
    from ..exchange.figures import coverage_figure, uncertainty_figure

    images = {}
    for key, figure in (("COVERAGE", coverage_figure), ("UNCERTAINTY", uncertainty_figure)):
        bgr = figure(cal)
        height, width = bgr.shape[:2]
        images[key] = check_image(f"{name} {key.lower()}", "quality", rgba_from_bgr8(bgr), width, height)
    return images


class ZHANGCALIB_OT_show_quality(Operator):
    """Open the coverage and uncertainty maps of the calibration in an Image Editor of their own"""

    bl_idname = "zhangcalib.show_quality"
    bl_label = "Quality Maps"
    bl_options = {"REGISTER"}

    figure: EnumProperty(name="Figure", items=FIGURES, default="COVERAGE", options={"SKIP_SAVE"})

    @classmethod
    def poll(cls, context):
        return has_result(context)

    @reports_errors
    def execute(self, context):
        name = context.scene.zhang_calib.name
        cal, _ = result_store.load_result(name)
        if getattr(cal, "quality", None) is None:
            raise InputError("this result has no quality figures (an older or an imported file); calibrate again")
        images = quality_images(name, cal)
        if not show_image(context, images[self.figure]):
            self.report({"INFO"}, f"open the images {images['COVERAGE'].name!r} and "
                                  f"{images['UNCERTAINTY'].name!r} in an Image Editor")
        return {"FINISHED"}


CLASSES = (ZHANGCALIB_OT_show_detection, ZHANGCALIB_OT_show_quality)
