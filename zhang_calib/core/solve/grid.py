"""The VFX lens grid: the distortion from one or a few straight-on shots of a chart filling the frame.

On a film set a lens is mapped with a grid chart shot square-on, filling the frame, not with thirty
tilted boards. Such a shot holds a lot about the distortion (the grid reaches every part of the frame)
and nothing about the focal length: a fronto-parallel board at distance Z looks the same through focal
f as through 2f at 2Z. So the focal length comes from outside, and this module says where from:

- given: `options.focal_px` (the command line's --focal-px, or --focal-mm with --sensor-mm, or the
  photos' EXIF; `options.focal_source` records which);
- or measured: a second shot of the chart tilted (20 to 45 degrees) gives it through Zhang's closed form
  with the principal point at the frame's centre and no skew, his n = 1 form (section 3.1: one view
  then fixes the two focal lengths), over every view; the refinement then moves it with the rest.

What a straight-on shot does hold, with the focal length known, is Zhang's n = 1 and n = 2 forms read
the other way round: the board's known geometry fixes each view's pose from its homography (section
3.1, K^-1 H = [r1 r2 t]), the squares' aspect the pixel aspect (an anamorphic squeeze: h1' B h1 =
h2' B h2 with the focal known), and then the linear distortion estimate (step 3) and the refinement
(step 4) run as for any calibration, with the focal length held. The principal point is free: one
straight-on shot pins it only through where the distortion is centred (a shift of it is a shift of
the board otherwise), and its uncertainty, which the trust map carries, says how well; it is held at
the frame's centre only when asked (--fix-principal-point).

The result is an ordinary Calibration, with `quality["grid"]` saying what was and was not determined
(docs/lens-grid.md) and the same trust map as any other.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..errors import DegenerateGeometryError, NotEnoughDataError
from ..lens.camera_model import global_vector, split_global, tied
from ..lens.distortion import ANAMORPHIC, FULL_ORDER, as_dict, family, full_vector, linear_coefficients, model_names
from ..options import AUTO, CalibrationOptions
from ..rotation import rodrigues_batch
from ..trust import advice, quality
from ..types import Calibration, Observations
from ..validation import check_observations, check_solution
from . import closed_form, homography
from .stages import (Problem, Progress, Seed, alternate, measure_uncertainty, outlier_pass, pack, refine, robust_pass,
                     stack)

#: The closed-form record's start for a grid.
GRID_START = "lens grid"
#: What a user reads when nothing gives the focal length.
MISSING_FOCAL = ("a straight-on chart cannot tell the focal length: give it with --focal-mm F and --sensor-mm S "
                 "(the sensor's width), or --focal-px F, or photos whose EXIF holds it, or add a shot of the "
                 "chart tilted by 20 to 45 degrees")
#: A view tilted less than this is straight-on (degrees); one tilted more can give the focal length.
STRAIGHT_ON_DEG = 5.0
#: A focal length measured from tilted shots to worse than this share is not measured (the tilt is too small).
FOCAL_SHARE = 0.01
#: A squeeze measured from the squares further than this from 1 makes `auto` fit an anamorphic lens.
SQUEEZE_SHOWS = 0.01
#: The seed's homographies use the points this close to the centre (share of the half diagonal) ...
CENTRAL_SHARE = 0.4
#: ... when a view has this many there.
CENTRAL_POINTS = 24
#: A principal point known worse than this (one std, pixels) is said out loud.
PRINCIPAL_POINT_PX = 1.0
#: With `auto`, the models a grid chooses from: spherical, or anamorphic when the squares show a squeeze.
SPHERICAL_MODEL, ANAMORPHIC_MODEL = "brown", "anamorphic4"


def _homographies(obs: Observations, pts) -> np.ndarray:
    """Each view's homography from its points in the middle of the frame (CENTRAL_SHARE of the half
    diagonal), where the distortion bends them least, when a view has CENTRAL_POINTS of them: the
    distortion's r^2 term and the board's distance trade off, and the seed's scale should be the lens's."""
    shape = (pts.n_views, pts.per_view)
    W, H = obs.image_size
    radius = np.hypot(pts.image[:, 0] - (W - 1) / 2.0, pts.image[:, 1] - (H - 1) / 2.0)
    central = (pts.valid & (radius < CENTRAL_SHARE * 0.5 * np.hypot(W, H))).reshape(shape)
    valid = pts.valid.reshape(shape).copy()
    enough = central.sum(axis=1) >= CENTRAL_POINTS
    valid[enough] = central[enough]
    return homography.estimate_batch(pts.board.reshape(*shape, 2), pts.image.reshape(*shape, 2), valid,
                                     [v.name for v in obs.views])


def measured_squeeze(homographies: np.ndarray, focal_px: float, centre: np.ndarray) -> float:
    """fy / fx from the board's squares, the focal length fy known: Zhang's two constraints per view
    (h1' B h2 = 0, h1' B h1 = h2' B h2, B = diag(1/fx^2, 1/fy^2, 1) about the principal point), linear
    in 1 / fx^2, solved by least squares over the views."""
    T = np.array([[1.0, 0.0, -centre[0]], [0.0, 1.0, -centre[1]], [0.0, 0.0, 1.0]])
    rows, rhs = [], []
    for H in homographies:
        h = T @ H
        h = h / np.linalg.norm(h)
        (a1, a2), (b1, b2), (c1, c2) = h[0, :2], h[1, :2], h[2, :2]
        rows += [a1 * a2, a1 * a1 - a2 * a2]
        rhs += [-(b1 * b2 / focal_px ** 2 + c1 * c2), -((b1 * b1 - b2 * b2) / focal_px ** 2 + (c1 * c1 - c2 * c2))]
    rows, rhs = np.array(rows), np.array(rhs)
    inverse_fx2 = float(rows @ rhs / (rows @ rows))
    if not inverse_fx2 > 0:
        raise DegenerateGeometryError("the chart's squares give no pixel aspect: the detections are wrong or the "
                                      "chart's settings (square size, counts) are")
    return focal_px * np.sqrt(inverse_fx2)


def _tilts_deg(poses: np.ndarray) -> np.ndarray:
    """Each view's board tilt against the image plane, degrees."""
    R = rodrigues_batch(poses[:, :3])[0]
    return np.degrees(np.arccos(np.minimum(1.0, np.abs(R[:, 2, 2]))))


def _grid_options(options: CalibrationOptions, model: str, focal: float | None) -> CalibrationOptions:
    """The options the solve runs with: the model, and the focal length held where it was given (both
    focal lengths for a spherical lens, fy for an anamorphic one); measured, a spherical lens keeps fx = fy."""
    fixed = {k: v for k, v in options.fixed.items() if k in ("skew", "cx", "cy") or k in model_names(model)}
    anamorphic = family(model) == ANAMORPHIC
    fix_aspect = False
    if focal is not None:
        fixed.update({"fy": focal} if anamorphic else {"fx": focal, "fy": focal})
    elif not anamorphic:
        fix_aspect = True  # square photosites: the tilted shot measures one focal length
    return replace(options, model=model, fixed=fixed, fix_aspect=fix_aspect, free_skew=False)


def _focal_from_tilted(homographies, obs: Observations, centre) -> float:
    """fy from Zhang's closed form with the principal point at `centre` and no skew, or the refusal."""
    if len(homographies) < 2:
        raise NotEnoughDataError(MISSING_FOCAL)
    try:
        K, _ = closed_form.intrinsics(list(homographies), obs.image_size, zero_skew=True, principal_point=centre)
    except DegenerateGeometryError:  # NoPinholeCameraError too: the views are all straight-on
        raise NotEnoughDataError(MISSING_FOCAL + " (these shots are all straight-on)") from None
    return float(np.sqrt(K[0, 0] * K[1, 1]))


def _choose_model(options: CalibrationOptions, squeeze: float) -> str:
    if options.model != AUTO:
        return options.model
    return ANAMORPHIC_MODEL if abs(squeeze - 1.0) > SQUEEZE_SHOWS else SPHERICAL_MODEL


def calibrate_grid(obs: Observations, options: CalibrationOptions, progress: Progress | None = None) -> Calibration:
    """Calibrate from straight-on shots of a chart (module docstring); `calibrate()` routes here for
    `options.grid`.

    Raises:
        NotEnoughDataError: nothing gives the focal length (MISSING_FOCAL), or the tilted shots measure it
            too poorly; and every error `calibrate()` raises.
    """
    options.check()
    check_observations(obs)
    W, H = obs.image_size
    centre = np.array([(W - 1) / 2.0, (H - 1) / 2.0])
    pts = stack(obs)
    homographies = _homographies(obs, pts)
    given = options.focal_px
    focal = given if given is not None else _focal_from_tilted(homographies, obs, centre)
    squeeze0 = measured_squeeze(homographies, focal, centre)
    model = _choose_model(options, squeeze0)
    run = _grid_options(options, model, given)
    anamorphic = family(model) == ANAMORPHIC
    if "squeeze" in run.fixed:
        squeeze0 = run.fixed["squeeze"]
    elif not anamorphic:
        squeeze0 = 1.0
    K0 = np.array([[focal / squeeze0, 0.0, centre[0]], [0.0, focal, centre[1]], [0.0, 0.0, 1.0]])
    for name, (i, j) in (("cx", (0, 2)), ("cy", (1, 2))):
        if name in run.fixed:
            K0[i, j] = run.fixed[name]
    poses = closed_form.extrinsics(K0, homographies)

    names = ["cx", "cy"] if not run.fix_principal_point else []
    if given is None:
        names = (["fy"] if anamorphic else ["fx", "fy"]) + names
    names += list(model_names(model))
    free = [n for n in ("fx", "fy", "cx", "cy") + FULL_ORDER if n in names and n not in run.fixed]
    problem = Problem(obs, run, pts, free, run.fix_principal_point, [])
    full = full_vector(model, {n: run.fixed[n] for n in model_names(model) if n in run.fixed})
    if anamorphic:
        full[FULL_ORDER.index("squeeze")] = squeeze0
    linear = [n for n in linear_coefficients(model) if n not in run.fixed]
    if progress is not None:
        progress("closed form", 0.0)
    g, poses = alternate(problem, tied(global_vector(K0, full), model), poses, linear)
    start = Seed(g, poses, {"K": K0.copy(), "distortion": as_dict(model, g[5:]), "start": GRID_START})
    if progress is not None:
        progress("refinement", 0.4)
    fit = outlier_pass(problem, robust_pass(problem, refine(problem, start)))
    errors2 = np.einsum("ni,ni->n", fit.result.residuals, fit.result.residuals)
    # No check of the boards' spread (stages.check_fit): straight-on shots are parallel by design.
    check_solution(split_global(fit.result.g)[0], obs.image_size, float(np.sqrt(errors2[fit.inlier].mean())))
    if progress is not None:
        progress("uncertainty", 0.9)
    stats = measure_uncertainty(problem, fit)
    cal = pack(problem, fit, stats, start)
    cal.quality = {**quality.assess(cal, stats.covariance, run.trust_px), **cal.quality}
    cal.quality["advice"] = advice.advise(cal)
    cal.quality["grid"] = _grid_record(cal, options, given, focal)
    cal.warnings.extend(_grid_warnings(cal))
    cal.warnings.extend(advice.undetermined_coefficients(cal))
    if options.model == AUTO:
        cal.options["model"] = AUTO
        cal.options["chosen_model"] = model
    if given is None and "fy" in cal.std and cal.std["fy"] > FOCAL_SHARE * cal.fy:
        raise NotEnoughDataError(
            f"the tilted shot(s) give the focal length only to +/- {100 * cal.std['fy'] / cal.fy:.1f}%: tilt the "
            f"chart by 20 to 45 degrees for that shot, or give the focal length (--focal-mm with --sensor-mm)")
    if progress is not None:
        progress("done", 1.0)
    return cal


def _grid_record(cal: Calibration, options: CalibrationOptions, given: float | None, focal0: float) -> dict:
    """`quality["grid"]`: where the focal length came from, which views were straight-on, and what the
    shots determined (a parameter's std) or did not (held, or given)."""
    poses = np.array([np.concatenate([v.rvec, v.tvec]) for v in cal.views])
    tilts = _tilts_deg(poses)
    straight = [v.name for v, t in zip(cal.views, tilts) if t < STRAIGHT_ON_DEG]
    tilted = [v.name for v, t in zip(cal.views, tilts) if t >= STRAIGHT_ON_DEG]
    if given is not None:
        source = options.focal_source or "given"
    else:
        source = "the tilted shot" + ("s " if len(tilted) > 1 else " ") + ", ".join(tilted)
    held = [n for n in ("fx", "fy", "cx", "cy") if n not in cal.std]
    return {
        "focal_px": float(cal.fy),
        "focal_source": source,
        "focal_measured": given is None,
        "focal_std_px": cal.std.get("fy"),
        "straight_on_views": straight,
        "tilted_views": tilted,
        "tilt_deg": [float(t) for t in tilts],
        "principal_point_std_px": [cal.std.get("cx"), cal.std.get("cy")] if "cx" in cal.std else None,
        "held": held,
    }


def _grid_warnings(cal: Calibration) -> list[str]:
    """What one straight-on shot could not tell, said where the user looks."""
    record = cal.quality["grid"]
    out = []
    if not record["focal_measured"]:
        out.append(f"the focal length was given, not measured: {record['focal_px']:.6g} px from "
                   f"{record['focal_source']}; a straight-on chart cannot tell it, so every figure here "
                   "assumes it")
    pp = record["principal_point_std_px"]
    if pp is not None and max(pp) > PRINCIPAL_POINT_PX:
        more = ("more tilted shots, tilted other ways, pin it better" if record["tilted_views"] else
                "a shot of the chart tilted by 20 to 45 degrees pins it")
        out.append(f"the principal point is known to +/- {max(pp):.2g} px only: a straight-on chart pins it only "
                   f"through where the distortion is centred; {more}")
    elif pp is None:
        out.append("the principal point was held at the frame's centre, as asked")
    return out
