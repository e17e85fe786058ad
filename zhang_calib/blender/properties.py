"""The panel's settings, stored on the scene as ``scene.zhang_calib`` (so they save with the .blend).

Lengths use Blender's LENGTH unit (metres at the default unit scale), so the panel shows them in the
scene's units; core values are metres too. `settings_bridge.py` turns these into core values once.
"""
from __future__ import annotations

import bpy
from bpy.props import (
    BoolProperty,
    CollectionProperty,
    EnumProperty,
    FloatProperty,
    IntProperty,
    PointerProperty,
    StringProperty,
)

from ..core.options import DEFAULT_MAX_FRAMES, DEFAULT_OUTLIER_SIGMA, DEFAULTS
from ..core.patterns import ARUCO_DICTIONARIES, DEFAULT_DICTIONARY
from ..core.views import STATUS_LABELS

PATTERN_ITEMS = [
    ("chessboard", "Chessboard", "Chessboard; counts are inner corners (OpenCV's patternSize)"),
    ("charuco", "ChArUco", "Chessboard with ArUco markers; counts are squares"),
    ("circles", "Circles", "Symmetric circle grid; counts are circles"),
    ("acircles", "Asymmetric circles", "OpenCV's asymmetric circle grid"),
]

#: The menu shows the short label (the sidebar is 291 px wide); the description says the rest.
MODEL_ITEMS = [
    ("auto", "Auto", "The simplest model the photos support, chosen by cross-validation over the photos"),
    ("brown", "Brown", "k1 k2 p1 p2 k3: OpenCV's 5-coefficient model; Blender's BROWN with k4 = 0"),
    ("brown4", "Brown + k4", "k1 k2 p1 p2 k3 k4: Blender's full BROWN model (k4 is an r^8 term)"),
    ("radial3", "Radial k1-k3", "k1 k2 k3: Blender's POLYNOMIAL model"),
    ("radial2", "Radial k1 k2", "k1 k2: Zhang's paper; Blender's POLYNOMIAL with k3 = 0"),
    ("none", "None", "Pinhole, no distortion"),
    ("fisheye", "Fisheye (k1-k4)", "Kannala-Brandt, OpenCV's cv::fisheye: wide and fisheye lenses, past 180 degrees; "
     "builds Cycles' fisheye camera"),
    ("division2", "Division k1 k2", "Blender's DIVISION model, two coefficients"),
    ("division1", "Division k1", "Blender's DIVISION model, one coefficient"),
    ("anamorphic4", "Anamorphic (3DE4)", "3DE4 Anamorphic - Standard, Degree 4: the squeeze as the pixel aspect; "
     "exact through the ST-map path"),
]


def model_label(model: str) -> str:
    """The name the panel shows for a distortion model id, e.g. "Brown" for "brown"."""
    return next((label for key, label, _ in MODEL_ITEMS if key == model), model)


ROBUST_ITEMS = [
    ("NONE", "Least squares", "Plain least squares"),
    ("huber", "Huber", "Huber loss: down-weights large residuals"),
    ("cauchy", "Cauchy", "Cauchy loss: strongly down-weights large residuals"),
]

FIT_ITEMS = [
    ("AUTO", "Auto", "The sensor width applies to the longer side of the photo (Blender's default)"),
    ("HORIZONTAL", "Horizontal", "The sensor width applies to the photo's width"),
    ("VERTICAL", "Vertical", "The sensor size applies to the photo's height"),
]

#: Not looked at yet, then core's detection statuses (core/views.py), with their labels.
NOT_YET = "NEW"
STATUS_ITEMS = [(NOT_YET, "Not detected yet", "")] + [
    (status, label.capitalize(), "") for status, label in STATUS_LABELS.items()
]

CLIP_MODEL_ITEMS = [
    ("POLYNOMIAL", "Polynomial", "Radial k1 k2 k3 (exact for the radial models)"),
    ("DIVISION", "Division", "Division model (a fit: radial only)"),
    ("NUKE", "Nuke", "Nuke's model (a fit: radial only)"),
    ("BROWN", "Brown", "Radial k1-k4 and tangential p1 p2 (exact for the brown models)"),
]

SOURCE_ITEMS = [
    ("PHOTOS", "Photos", "Calibrate from the photos in the list"),
    ("CLIP", "Movie Clip", "Calibrate from a movie clip's frames over the scene's frame range, the frames "
     "chosen for what they add"),
]

DICTIONARY_ITEMS = [(name, name, f"{count} markers") for name, count in ARUCO_DICTIONARIES.items()]


class ZHANGCALIB_PG_photo(bpy.types.PropertyGroup):
    """One photo of the pattern, its detection status and, once calibrated, its RMS."""

    filepath: StringProperty(name="File", subtype="FILE_PATH")
    view_name: StringProperty(name="View", description="The view's name in the detections and the calibration, "
                              "set by Detect (core/views.py)")
    include: BoolProperty(name="Use", default=True, description="Use this photo in the calibration")
    status: EnumProperty(name="Status", items=STATUS_ITEMS, default=NOT_YET)
    message: StringProperty(name="Message", description="Why detection failed, or a note")
    point_count: IntProperty(name="Points", default=0)
    rms_px: FloatProperty(name="RMS (px)", default=-1.0, description="Per-view RMS after calibration; -1 if none")


class ZHANGCALIB_PG_settings(bpy.types.PropertyGroup):
    """Everything the panel edits. One calibration per scene."""

    name: StringProperty(
        name="Name", default="Calibration",
        description="Names the collection Build Scene fills and the stored result",
    )
    photos: CollectionProperty(type=ZHANGCALIB_PG_photo)
    photos_index: IntProperty(name="Active photo", default=0)
    #: Photos, or a movie clip whose chosen frames Detect puts in the photo list (as stills).
    source: EnumProperty(name="Source", items=SOURCE_ITEMS, default="PHOTOS")
    clip: PointerProperty(name="Clip", type=bpy.types.MovieClip,
                          description="The movie clip to calibrate from (Use Active Clip sets it)")
    max_frames: IntProperty(name="Max frames", default=DEFAULT_MAX_FRAMES, min=1, soft_max=200,
                            description="Calibrate on at most this many of the clip's frames, chosen for coverage "
                            "and variety of tilt (blurred frames and near duplicates are left out)")
    #: what the last clip detection said: how many frames were read, chosen and left out
    clip_summary: StringProperty(default="")

    pattern: EnumProperty(name="Pattern", items=PATTERN_ITEMS, default="chessboard")
    cols: IntProperty(name="Columns", default=9, min=2, description="Inner corners (chessboard), circles, or squares (ChArUco) across")
    rows: IntProperty(name="Rows", default=6, min=2, description="Inner corners (chessboard), circles, or squares (ChArUco) down")
    square: FloatProperty(name="Square", default=0.025, min=1e-5, subtype="DISTANCE", unit="LENGTH",
                          precision=4, description="Square side (circle grids: centre spacing)")
    marker: FloatProperty(name="Marker", default=0.018, min=0.0, subtype="DISTANCE", unit="LENGTH",
                          precision=4, description="ChArUco marker side, or circle diameter (0 = unknown)")
    dictionary: EnumProperty(name="Dictionary", items=DICTIONARY_ITEMS, default=DEFAULT_DICTIONARY)
    legacy: BoolProperty(name="Legacy layout", default=False,
                         description="OpenCV's pre-4.6 ChArUco layout (boards with an even number of rows)")

    model: EnumProperty(name="Distortion", items=MODEL_ITEMS, default=DEFAULTS.model)
    free_skew: BoolProperty(name="Free skew", default=DEFAULTS.free_skew,
                            description="Estimate skew too. Blender cameras cannot show skew: it is reported, not built")
    fix_aspect: BoolProperty(name="Fix aspect", default=DEFAULTS.fix_aspect, description="Force fx = fy")
    fix_principal_point: BoolProperty(name="Fix principal point", default=DEFAULTS.fix_principal_point,
                                      description="Keep the principal point at the image centre")
    fixed: StringProperty(name="Fix", default="",
                          description="Hold parameters at values, e.g. k3=0, p1=0 (any of fx fy cx cy skew and the "
                          "model's coefficients)")
    robust: EnumProperty(name="Robust", items=ROBUST_ITEMS, default="NONE")
    outlier_sigma: FloatProperty(name="Outlier sigma", default=0.0, min=0.0,
                                 description="Drop points beyond this many standard deviations (0 = the default: "
                                 f"{DEFAULT_OUTLIER_SIGMA:g} with a robust loss, none without)")

    sensor_width: FloatProperty(name="Sensor width", default=36.0, min=0.1, unit="CAMERA", precision=2,
                                description="Sensor size in mm along the fitted side; the focal length in mm follows from it")
    sensor_fit: EnumProperty(name="Sensor fit", items=FIT_ITEMS, default="AUTO")
    clip_models: EnumProperty(
        name="Clip lens models", items=CLIP_MODEL_ITEMS, options={"ENUM_FLAG"},
        default={item[0] for item in CLIP_MODEL_ITEMS},
        description="The movie clip's lens models Build Scene and Set Clip Camera may use; the one closest "
        "to the calibration is chosen, and what it loses is reported",
    )

    #: what the last Build Scene said, one "WARNING: ..." or "INFO: ..." per line, for the main panel
    build_messages: StringProperty(default="")
    #: what the last Detect said besides its summary (photos left out ...), one sentence per line
    detect_messages: StringProperty(default="")
    #: the view whose camera Look Through is looking through ("" when none)
    looking_through: StringProperty(default="")
    #: the user's objects Look Through hid (comma-separated names), shown again by Stop Looking Through
    hidden_for_look: StringProperty(default="")

    # Long work reports here, so the panel can show it while a modal operator runs.
    busy: BoolProperty(default=False, options={"SKIP_SAVE"})
    #: the busy work is Blender's render job (Render Overscan Frames), which Esc in its window stops
    rendering: BoolProperty(default=False, options={"SKIP_SAVE"})
    #: set by the panel's Cancel button; the running detection polls it on its timer, as it does Esc
    cancel_requested: BoolProperty(default=False, options={"SKIP_SAVE"})
    status_text: StringProperty(default="", options={"SKIP_SAVE"})


CLASSES = (ZHANGCALIB_PG_photo, ZHANGCALIB_PG_settings)


def register_extra():
    bpy.types.Scene.zhang_calib = PointerProperty(type=ZHANGCALIB_PG_settings)


def unregister_extra():
    del bpy.types.Scene.zhang_calib
