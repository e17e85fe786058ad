"""Nuke: a .nk script with the camera, the ST maps wired through STMap nodes and a LensDistortion node;
and a .chan file of the views' poses.

The script (`nuke_script`) holds:
- **Root** with the plate's format (its pixel aspect fy / fx);
- **Camera2** `zhang_calib_camera`: focal, haperture, vaperture, win_translate from K
  (core/tools/nuke.py), rot_order ZXY, and translate/rotate keyed at frames 1..N, one view per frame
  (the .chan file's poses). User knobs keep our exact lens (model, coefficients, image size) so that
  reading the script back is exact. Its label says its units (millimetres);
- **Read** nodes for the undistort and redistort ST maps (32-bit float EXR, raw), written beside the
  script, each feeding an **STMap** node (input 0 the image, input 1 the map: in a .nk file a node takes
  its inputs from the stack, the last node written being input 0). Their inputs are NoOp placeholders:
  `zhang_calib_plate_in` (connect the plate) and `zhang_calib_cg_in` (connect the overscanned CG render);
- the redistort path's render: **Camera2** `zhang_calib_render_camera`, the same camera overscanned
  (focal and poses kept, the aperture and frame grown to the render's size), and a **Constant**
  `zhang_calib_render_format` in the render's format (W_o x H_o), for a ScanlineRender's bg input;
- **LensDistortion2** (NukeX 11 and later), preset "3DEqualizer/3DE4 Radial - Standard, Degree 4", with
  the 3DE fit (exchange/tde.py), set to Undistort; its label says what the fit loses and its units
  (centimetres, as 3DE's). The node works in the film back's shape: where the plate's W / H differs from
  the film back's aspect by FILMBACK_ASPECT_TOLERANCE or more (a pixel aspect other than 1), a
  **Transform** before it scales the image vertically to the film back's shape and one after it scales
  back, as Nuke's own LensDistortion exporters do. The ST maps are exact; this node is as good as the fit,
  so where the fit misses the lens by more than the calibration's trust threshold (a fisheye, always) the
  node is written disabled, its label saying why: the ST maps are then the script's lens. An anamorphic lens gets 3DE's own Nuke node for its model
  instead (LD_3DE4_Anamorphic_Standard_Degree_4, from 3DE's Lens Distortion Plugin Kit), with the 3DE
  lens file's numbers: the same model, exact.

For a fisheye the maps are made for a chosen field of view (`write_nuke(..., overscan=fov_camera(...))`,
`export --fov`): no rectilinear render holds 180 degrees.

The .chan file (`chan_text`) is Nuke's camera import format: one line per frame,
`frame tx ty tz rx ry rz vfov`, metres and degrees, rot_order ZXY, Y up, with the vertical field of view
(degrees) that Nuke's Camera import turns into the focal length.
"""
from __future__ import annotations

import math
import os
import re
from pathlib import Path

import numpy as np

from ..core.lens.distortion import MODELS, model_names
from ..core.errors import InputError
from ..core.files import read_text, write_text
from ..core.tools.nuke import (
    NukeCamera,
    intrinsics_from_nuke_camera,
    nuke_camera_from_intrinsics,
    nuke_pose,
    pose_from_nuke,
)
from ..core.tools.overscan import OverscanCamera, overscan_camera
from ..core.tools.stmap import build_stmap
from ..core.tools.tde import tde_camera_from_intrinsics
from .tde import TDE_ANAMORPHIC, tde_anamorphic_parameters
from ..core.types import Calibration, ViewResult
from .fidelity import convert, trust_threshold
from .opencv_files import calibration_from_intrinsics

CAMERA_NAME = "zhang_calib_camera"
RENDER_CAMERA_NAME = "zhang_calib_render_camera"
#: The film-back Transform pair is written when the plate's W / H and the film back's aspect differ by this.
FILMBACK_ASPECT_TOLERANCE = 1e-4


def _n(x: float) -> str:
    return repr(float(x))


def _quote(text: str) -> str:
    """A Nuke (Tcl) string: in double quotes, with backslashes, quotes, brackets and $ escaped."""
    return '"' + re.sub(r'([\\"\[\]$])', r"\\\1", text) + '"'


def _curve(values) -> str:
    return "{curve " + " ".join(f"x{i} {_n(v)}" for i, v in enumerate(values, start=1)) + "}"


def map_paths(path: str | os.PathLike) -> tuple[Path, Path]:
    """The undistort and redistort ST map files written beside a script `path`."""
    path = Path(path)
    return path.with_name(f"{path.stem}_undistort.exr"), path.with_name(f"{path.stem}_redistort.exr")


def render_camera(cal: Calibration, render_size) -> OverscanCamera:
    """The overscanned render camera of a render `render_size` (W_o, H_o): the plate's K, its principal
    point moved by half the growth (core/tools/overscan.py)."""
    w, h = (int(x) for x in cal.image_size)
    wo, ho = (int(x) for x in render_size)
    K = np.array(cal.K, dtype=float)
    K[0, 2] += (wo - w) / 2
    K[1, 2] += (ho - h) / 2
    return OverscanCamera(max(wo / w, ho / h), (wo, ho), K, (w, h))


def nuke_script(cal: Calibration, undistort_map: str, redistort_map: str, render_size, region=None,
                haperture_mm: float = 36.0, fit_over: str = "trusted") -> str:
    """The .nk text (module docstring).

    Args:
        cal: the calibration (skew 0).
        undistort_map, redistort_map: the names of the map files beside the script.
        render_size: (W_o, H_o) of the overscanned render the redistort map samples.
        region: the trusted (H, W) mask, or None (exchange/fidelity.py).
        haperture_mm: the camera's horizontal aperture, millimetres.
        fit_over: for the LensDistortion node's fit (exchange/fidelity.convert).
    """
    cam = nuke_camera_from_intrinsics(cal.K, cal.image_size, haperture_mm)
    w, h = cam.format_size
    lines = [
        "#! nuke script written by zhang_calib",
        "version 12.0 v1",
        "Root {",
        " inputs 0",
        f' format "{w} {h} 0 0 {w} {h} {_n(cam.pixel_aspect)} zhang_calib_plate"',
        f" first_frame 1\n last_frame {max(1, len(cal.views))}",
        "}",
    ]
    lines += _camera_node(cal, cam)
    lines += _stmap_nodes(undistort_map, redistort_map, cal.image_size, render_size)
    lines += _render_nodes(cal, render_size, haperture_mm)
    if cal.model in TDE_ANAMORPHIC:  # 3DE's own node holds our anamorphic lens exactly
        lines += _tde_anamorphic_node(cal, haperture_mm)
    else:
        lines += _lens_distortion_nodes(cal, region, haperture_mm, fit_over)
    return "\n".join(lines) + "\n"


def _poses(cal: Calibration) -> list[str]:
    if not cal.views:
        return []
    poses = [nuke_pose(v.rvec, v.tvec) for v in cal.views]
    translate = np.array([p[0] for p in poses])
    rotate = np.array([p[1] for p in poses])
    return [" translate {" + " ".join("{" + _curve(translate[:, i])[1:] for i in range(3)) + "}",
            " rotate {" + " ".join("{" + _curve(rotate[:, i])[1:] for i in range(3)) + "}"]


def _projection(cam: NukeCamera) -> list[str]:
    return [f" focal {_n(cam.focal)}", f" haperture {_n(cam.haperture)}", f" vaperture {_n(cam.vaperture)}",
            f" win_translate {{{_n(cam.win_translate[0])} {_n(cam.win_translate[1])}}}"]


def nukify(name: str) -> str:
    """A 3DE name as LDPK's Nuke nodes name their knobs (nuke_ld_3de4_base.h: nukify_name): every run of
    characters other than [a-zA-Z0-9] one underscore, a leading digit prefixed with one."""
    out = re.sub(r"[^A-Za-z0-9]+", "_", name) or "_"
    return "_" + out if out[0].isdigit() else out


def _tde_anamorphic_node(cal: Calibration, haperture_mm: float) -> list[str]:
    """3DE's Nuke plugin node for its anamorphic model (LD_3DE4_Anamorphic_Standard_Degree_4, from LDPK),
    with the 3DE lens file's numbers (exchange/tde.py): the same model, so exact. NukeX's own
    LensDistortion is not written for an anamorphic lens: the ST maps beside it are exact too."""
    tde, values = tde_anamorphic_parameters(cal, haperture_mm)
    builtin = {"tde4_focal_length_cm": tde.focal_cm, "tde4_filmback_width_cm": tde.filmback_cm[0],
               "tde4_filmback_height_cm": tde.filmback_cm[1],
               "tde4_lens_center_offset_x_cm": tde.lens_center_offset_cm[0],
               "tde4_lens_center_offset_y_cm": tde.lens_center_offset_cm[1], "tde4_pixel_aspect": tde.pixel_aspect}
    out = [f"LD{nukify(TDE_ANAMORPHIC[cal.model])} {{", " inputs 0", " direction undistort"]
    out += [f" {name} {_n(value)}" for name, value in builtin.items()]
    out += [f" {nukify(name)} {_n(value)}" for name, value in values.items()]
    out += [" name zhang_calib_lens_distortion",
            f" label {_quote('3DE4 anamorphic, exact (3DE LDPK plugin node); the ST maps are exact too')}", "}"]
    return out


def _camera_node(cal: Calibration, cam: NukeCamera) -> list[str]:
    out = ["Camera2 {", " inputs 0", " rot_order ZXY"] + _poses(cal) + _projection(cam)
    out += [
        f" name {CAMERA_NAME}",
        f" label {_quote('calibrated by zhang_calib; frame N = view N; focal and apertures in mm')}",
        " addUserKnob {20 zhang_calib}",
        " addUserKnob {1 zhang_calib_model l model}",
        f" zhang_calib_model {cal.model}",
        " addUserKnob {1 zhang_calib_distortion l distortion}",
        " zhang_calib_distortion " + _quote(" ".join(f"{k} {_n(cal.distortion.get(k, 0.0))}" for k in model_names(cal.model))),
        " addUserKnob {1 zhang_calib_image_size l \"image size\"}",
        f" zhang_calib_image_size \"{cal.image_size[0]} {cal.image_size[1]}\"",
        " addUserKnob {1 zhang_calib_views l views}",
        " zhang_calib_views " + _quote(" ".join(v.name for v in cal.views)),
        "}",
    ]
    return out


def _render_nodes(cal: Calibration, render_size, haperture_mm: float) -> list[str]:
    """The overscanned render camera and the render's format, for the redistort path."""
    render = render_camera(cal, render_size)
    wo, ho = render.size
    cam = nuke_camera_from_intrinsics(render.K, render.size, haperture_mm * render.scale_x)
    pa = _n(cam.pixel_aspect)
    label = (f"render CG through this camera at {wo}x{ho} for the redistort ST map: the plate camera "
             f"overscanned (focal kept, apertures x {render.scale_x:.6f}); focal and apertures in mm")
    return (["Camera2 {", " inputs 0", " rot_order ZXY"] + _poses(cal) + _projection(cam)
            + [f" name {RENDER_CAMERA_NAME}", f" label {_quote(label)}", "}",
               "Constant {", " inputs 0", " channels rgb", f' format "{wo} {ho} 0 0 {wo} {ho} {pa} zhang_calib_render"',
               " name zhang_calib_render_format",
               f" label {_quote(f'the {wo}x{ho} render format: connect to the ScanlineRender bg input')}", "}"])


def _beside_script(name: str) -> str:
    """A Read node's file knob for a file beside the script: Nuke resolves a bare relative name against
    its project directory, so the script's own folder is asked for with a Tcl expression."""
    return '"[file dirname [value root.name]]/' + re.sub(r'([\\"\[\]$])', r"\\\1", name) + '"'


def _stmap_nodes(undistort_map: str, redistort_map: str, plate_size, render_size) -> list[str]:
    w, h = plate_size
    wo, ho = render_size
    return [
        "Read {", " inputs 0", f" file {_beside_script(undistort_map)}", " raw true",
        " name zhang_calib_undistort_map", f" label {_quote(f'undistort ST map: plate {w}x{h} in, ideal {wo}x{ho} out')}", "}",
        "NoOp {", " inputs 0", " name zhang_calib_plate_in", f" label {_quote('connect the plate here')}", "}",
        "STMap {", " inputs 2", " channels rgba", " uv rgb", " name zhang_calib_undistort",
        f" label {_quote('exact undistort (ST map)')}", "}",
        "Read {", " inputs 0", f" file {_beside_script(redistort_map)}", " raw true",
        " name zhang_calib_redistort_map", f" label {_quote(f'redistort ST map: render {wo}x{ho} in, plate {w}x{h} out')}", "}",
        "NoOp {", " inputs 0", " name zhang_calib_cg_in", f" label {_quote(f'connect the {wo}x{ho} overscanned CG render here')}", "}",
        "STMap {", " inputs 2", " channels rgba", " uv rgb", " name zhang_calib_redistort",
        f" label {_quote('exact redistort (ST map)')}", "}",
    ]


#: 3DE's Radial - Standard, Degree 4 parameters -> NukeX LensDistortion knobs (as 3DE's own export
#: script for NukeX's LensDistortion node maps them).
LENS_DISTORTION_KNOBS = {
    "Distortion - Degree 2": "distortionNumerator0",
    "U - Degree 2": "distortionNumeratorT0",
    "V - Degree 2": "distortionNumeratorU0",
    "Quartic Distortion - Degree 4": "distortionNumerator1",
    "U - Degree 4": "distortionNumeratorT1",
    "V - Degree 4": "distortionNumeratorU1",
}


def filmback_scale(cal: Calibration, haperture_mm: float = 36.0) -> float | None:
    """The vertical scale (about the format's centre) that gives the plate the film back's aspect, for
    the LensDistortion node; None when W / H is the film back's aspect within FILMBACK_ASPECT_TOLERANCE."""
    tde = tde_camera_from_intrinsics(cal.K, cal.image_size, haperture_mm)
    w, h = cal.image_size
    film_aspect = tde.filmback_cm[0] / tde.filmback_cm[1]
    if abs(w / h - film_aspect) < FILMBACK_ASPECT_TOLERANCE:
        return None
    return (w / h) / film_aspect


def _transform(name: str, scale_y: float, size, label: str, inputs: int) -> list[str]:
    w, h = size
    return ["Transform {", f" inputs {inputs}", f" scale {{1 {_n(scale_y)}}}", f" center {{{_n(w / 2)} {_n(h / 2)}}}",
            " filter Cubic", f" name {name}", f" label {_quote(label)}", "}"]


def _lens_distortion_nodes(cal: Calibration, region, haperture_mm: float, fit_over: str) -> list[str]:
    tde = tde_camera_from_intrinsics(cal.K, cal.image_size, haperture_mm)
    conversion = convert(cal, "3de-radial4", region, fit_over=fit_over)
    w_fb, h_fb = tde.filmback_cm
    r2 = 2.0 * tde.half_diagonal_cm  # the centre knob is the lens centre offset over half the diagonal
    threshold = trust_threshold(cal)
    holds = conversion.holds(threshold)
    loss = (f"3DE4 Radial Degree 4 fit: {conversion.badge}; frame max {conversion.frame.worst:.3f} px"
            + ("" if conversion.trusted is None else f", covered region max {conversion.trusted.worst:.3f} px")
            + ("; the ST maps are exact" if holds else
               f"; more than the {threshold:g} px the lens is trusted to, so disabled: use the ST maps")
            + "; focal and sensor in cm, as 3DE's")
    scale = filmback_scale(cal, haperture_mm)
    out = []
    if scale is not None:
        out += _transform("zhang_calib_filmback_in", scale, cal.image_size,
                          f"to the film back's aspect ({w_fb / h_fb:.6f}) for LensDistortion", 0)
    out += [
        "LensDistortion2 {",
        f" inputs {0 if scale is None else 1}",
        " output Undistort",
        ' distortionModelPreset "3DEqualizer/3DE4 Radial - Standard, Degree 4"',
        ' lensType "Beam Splitter"',
        ' distortionModelType "Radial-Tangential/R-T Uncoupled"',
        " distortionOrder {2 0}",
        " distortionDomain Rectilinear",
        " normalisationType Diagonal",
        f" focal {_n(tde.focal_cm)}",
        f" sensorSize {{{_n(w_fb)} {_n(h_fb)}}}",
        f" centre {{{_n(tde.lens_center_offset_cm[0] / r2 * 2)} {_n(tde.lens_center_offset_cm[1] / r2 * 2)}}}",
    ]
    for name, knob in LENS_DISTORTION_KNOBS.items():
        out.append(f" {knob} {_n(conversion.parameters[name])}")
    out += [" beamSplitterDirection 0", " beamSplitterBending 0"] + ([] if holds else [" disable true"])
    out += [" name zhang_calib_lens_distortion", f" label {_quote(loss)}", "}"]
    if scale is not None:
        out += _transform("zhang_calib_filmback_out", 1.0 / scale, cal.image_size, "back to the plate's aspect", 1)
    return out


def write_nuke(cal: Calibration, path: str | os.PathLike, region=None, haperture_mm: float = 36.0,
               overscan="auto", fit_over: str = "trusted") -> list[Path]:
    """Write the script and its two ST maps beside it. Returns the files written.

    Args:
        overscan: "auto", a factor >= 1, or an OverscanCamera (core/tools/overscan.fov_camera for a fisheye).

    Raises:
        InputError: skew, a bad overscan, an unwritable folder.
    """
    from .exr import write_exr  # cv2, only when the maps are written

    path = Path(path)
    render = overscan if isinstance(overscan, OverscanCamera) else overscan_camera(cal, overscan)
    undistort_path, redistort_path = map_paths(path)
    text = nuke_script(cal, undistort_path.name, redistort_path.name, render.size, region, haperture_mm, fit_over)
    write_exr(undistort_path, build_stmap(cal, "undistort", render).rgba())
    write_exr(redistort_path, build_stmap(cal, "redistort", render).rgba())
    write_text(path, text)
    return [path, undistort_path, redistort_path]


# ---- reading a script back -----------------------------------------------------------------------

def _node_body(text: str, node_class: str, name: str | None = None) -> str | None:
    for match in re.finditer(r"^" + re.escape(node_class) + r" \{\n(.*?)^\}", text, re.S | re.M):
        body = match.group(1)
        if name is None or re.search(r"^ name " + re.escape(name) + r"$", body, re.M):
            return body
    return None


def _knob(body: str, knob: str) -> str | None:
    match = re.search(r"^ " + re.escape(knob) + r" (.*)$", body, re.M)
    return None if match is None else match.group(1).strip()


def _unquote(value: str) -> str:
    if len(value) >= 2 and value[0] == value[-1] == '"':
        return re.sub(r"\\(.)", r"\1", value[1:-1])
    return value


def _numbers(value: str | None, count: int, what: str, where: str) -> list[float]:
    if value is None:
        raise InputError(f"{where} has no {what}")
    try:
        numbers = [float(x) for x in value.strip("{}").split()]
    except ValueError:
        raise InputError(f"{where}: {what} must be numbers (animated cameras are not read), not {value!r}") from None
    if len(numbers) != count:
        raise InputError(f"{where}: {what} needs {count} numbers, not {len(numbers)}")
    return numbers


def read_nuke(path: str | os.PathLike) -> Calibration:
    """Read the camera back from a script we wrote: K from the Camera2 knobs and the Root format, our lens
    from its user knobs (exact), and one view per keyed frame.

    Raises:
        InputError: unreadable, no Camera2 node, knobs missing or animated by expressions.
    """
    path = Path(path)
    text = read_text(path)
    where = str(path)
    body = _node_body(text, "Camera2", CAMERA_NAME) or _node_body(text, "Camera2") or _node_body(text, "Camera")
    if body is None:
        raise InputError(f"{where} has no Camera node")
    root = _node_body(text, "Root") or ""
    format_value = _knob(root, "format")
    size_value = _knob(body, "zhang_calib_image_size")
    if format_value is not None:
        fields = _unquote(format_value).split()
        w, h, pa = int(fields[0]), int(fields[1]), float(fields[6]) if len(fields) > 6 else 1.0
    elif size_value is not None:
        w, h = (int(x) for x in _unquote(size_value).split())
        pa = 1.0
    else:
        raise InputError(f"{where} does not say the image size (no Root format)")
    focal = _numbers(_knob(body, "focal"), 1, "focal", where)[0]
    haperture = _numbers(_knob(body, "haperture") or "24.576", 1, "haperture", where)[0]
    win = _numbers(_knob(body, "win_translate") or "{0 0}", 2, "win_translate", where)
    K = intrinsics_from_nuke_camera(NukeCamera(focal, haperture, 0.0, (win[0], win[1]), (w, h), pa))
    model = _unquote(_knob(body, "zhang_calib_model") or "none")
    if model not in MODELS:
        raise InputError(f"{where}: unknown zhang_calib_model {model!r}")
    fields = _unquote(_knob(body, "zhang_calib_distortion") or "").split()
    try:
        distortion = {fields[i]: float(fields[i + 1]) for i in range(0, len(fields) - 1, 2)}
    except ValueError:
        raise InputError(f"{where}: zhang_calib_distortion must be name value pairs") from None
    cal = calibration_from_intrinsics(K, (w, h), model, distortion)
    if model == "none" and _knob(body, "zhang_calib_model") is None:
        cal.warnings.append("a Nuke camera holds no lens distortion: only K was read")
    cal.views = _keyed_views(body, _unquote(_knob(body, "zhang_calib_views") or "").split(), where)
    return cal


def _curve_values(value: str | None) -> list[list[float]] | None:
    if value is None or "curve" not in value:
        return None
    channels = re.findall(r"\{curve ([^}]*)\}", value)
    out = []
    for channel in channels:
        pairs = re.findall(r"x(\d+) (\S+)", channel)
        out.append([float(v) for _, v in sorted(pairs, key=lambda kv: int(kv[0]))])
    return out


def _keyed_views(body: str, names: list[str], where: str) -> list[ViewResult]:
    translate = _curve_values(_knob(body, "translate"))
    rotate = _curve_values(_knob(body, "rotate"))
    if translate is None or rotate is None or len(translate) != 3 or len(rotate) != 3:
        return []
    n = len(translate[0])
    views = []
    for i in range(n):
        rvec, tvec = pose_from_nuke([c[i] for c in translate], [c[i] for c in rotate])
        name = names[i] if i < len(names) else f"frame{i + 1}"
        views.append(ViewResult(name, rvec, tvec, float("nan"), np.zeros(0, int), np.zeros((0, 2)), np.zeros(0, bool)))
    return views


# ---- .chan ---------------------------------------------------------------------------------------

def chan_text(cal: Calibration) -> str:
    """One line per view: `frame tx ty tz rx ry rz vfov` (frames from 1, metres, degrees, ZXY, Y up;
    vfov the vertical field of view, 2 atan(H / (2 fy)), which Nuke's import turns into the focal length).

    Raises:
        InputError: a calibration without views (an imported one) has no poses.
    """
    if not cal.views:
        raise InputError("this calibration has no views, so there are no camera poses for a .chan file")
    vfov = math.degrees(2.0 * math.atan(cal.image_size[1] / (2.0 * cal.fy)))
    lines = []
    for frame, view in enumerate(cal.views, start=1):
        t, r = nuke_pose(view.rvec, view.tvec)
        lines.append(f"{frame} " + " ".join(_n(x) for x in (*t, *r, vfov)))
    return "\n".join(lines) + "\n"


def write_chan(cal: Calibration, path: str | os.PathLike) -> list[Path]:
    """Write `chan_text(cal)` to `path`."""
    write_text(path, chan_text(cal))
    return [Path(path)]


def read_chan(path: str | os.PathLike) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """[(frame, rvec (3,), tvec (3,) metres)] of T_cam_board from a .chan file.

    Raises:
        InputError: unreadable, or a line that is not 7 numbers (an 8th, the vertical field of view, is ignored).
    """
    path = Path(path)
    lines = read_text(path).splitlines()
    out = []
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            values = [float(x) for x in line.split()]
        except ValueError:
            raise InputError(f"{path} line {number}: a .chan line is frame tx ty tz rx ry rz, numbers only") from None
        if len(values) not in (7, 8):
            raise InputError(f"{path} line {number}: a .chan line is frame tx ty tz rx ry rz, not {len(values)} numbers")
        rvec, tvec = pose_from_nuke(values[1:4], values[4:7])
        out.append((int(values[0]), rvec, tvec))
    return out
