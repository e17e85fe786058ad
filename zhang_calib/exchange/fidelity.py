"""One conversion engine: our calibrated lens in another tool's model, and how many pixels that costs.

Every exported lens is our lens written in someone else's formula (core/tools/lens_models.py). Where the
formula can hold our coefficients exactly (brown -> OpenCV, COLMAP OPENCV/FULL_OPENCV, Blender BROWN;
radial models -> POLYNOMIAL, SIMPLE_RADIAL, RADIAL) the coefficients are copied. Elsewhere they are
fitted with `scipy.optimize.least_squares`, in pixels, in the direction the target's formula is closed
(distorting for POLYNOMIAL, DIVISION, OpenCV and COLMAP; undistorting for NUKE and 3DE), over the
sampled plate pixels of the trusted region (over the whole plate when that is unknown): outside it our
own lens is an extrapolation, not a measurement. K is kept: only the distortion changes.

The fidelity is then *measured*, in both directions, on a set of rays named by plate pixels:
- **distort**: the ideal point of each plate pixel (our undistortion) through the target's distortion,
  compared with that pixel, in plate pixels. What redistorting a CG render through the target gets wrong.
- **undistort**: each plate pixel through the target's undistortion, compared with our ideal point,
  in ideal-image pixels (the same K). What undistorting the plate through the target gets wrong.
over two regions:
- **trusted**: the plate pixels where the calibration is trusted: a given (H, W) mask, or by default
  the convex hull of every corner the views observed (core/lens/observed_hull.py); None for a calibration
  without views (an imported one);
- **frame**: every plate pixel, whose ideal points reach into the overscan a CG render needs.
The plate is sampled on a regular grid (about 40,000 pixel centres) plus its outermost pixels, where
the largest errors usually are. A point the target cannot invert counts as an infinite error.

Badges: "exact" (a mapping that holds the coefficients, measured below 1e-6 px), "lossless within
0.01 px" (the worst error over the frame, both directions, at most 0.01 px), else "lossy".
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from scipy.optimize import least_squares

from ..core.tools.blender_camera import ClipCameraSettings
from ..core.tools.blender_clip import CLIP_LENS_MODELS, clip_settings
from ..core.lens.distortion import DIVISION, FISHEYE, POLYNOMIAL, family, fisheye_k, full_vector
from ..core.errors import CalibrationError, InputError
from ..core.options import FIT_OVER, TRUST_THRESHOLD_PX
from ..core.tools.lens_models import LensModel, lens_model, nuke_scale
from ..core.lens.observed_hull import inside_hull, observed_pixels
from ..core.trust.quality import trusted_mask
from ..core.tools.overscan import frame_edge_pixels
from ..core.lens.projection import normalised_from_pixels
from ..core.tools.tde import tde_camera_from_intrinsics
from ..core.types import Calibration
from ..core.lens.undistort import undistort_normalised

EXACT = "exact"
LOSSLESS = "lossless within 0.01 px"
LOSSY = "lossy"
#: The worst error, pixels, below which a fit is called lossless.
LOSSLESS_PX = 0.01
#: An exact mapping must reproduce our lens to this, pixels.
EXACT_PX = 1e-6
#: About this many grid samples of the plate.
GRID_SAMPLES = 40_000
#: A fisheye's rays farther than this from the axis are not converted to any target (plate_samples).
PINHOLE_REACH_DEG = 75.0


@dataclass(frozen=True)
class ErrorStats:
    """Errors of a conversion over one region, pixels.

    Attributes:
        distort_rms, distort_max: ideal -> plate through the target vs through our lens.
        undistort_rms, undistort_max: plate -> ideal through the target vs through our lens.
        points: how many sampled plate pixels the region holds.
    """

    distort_rms: float
    distort_max: float
    undistort_rms: float
    undistort_max: float
    points: int

    @property
    def worst(self) -> float:
        """The larger of the two maxima."""
        return max(self.distort_max, self.undistort_max)

    @property
    def rms(self) -> float:
        """The larger of the two RMS figures."""
        return max(self.distort_rms, self.undistort_rms)


@dataclass
class Conversion:
    """Our lens written in a target model, with its measured fidelity.

    Attributes:
        target: the target's name (TARGETS), e.g. "3de-radial4".
        label: what the target is called in its tool.
        model: the formula (core/tools/lens_models.py).
        parameters: {coefficient name: value}, in the model's own units.
        scale: the model's units per normalised unit (1 except NUKE and 3DE).
        exact: True when the coefficients were copied, not fitted.
        trusted: errors over the trusted region, or None when it is unknown.
        frame: errors over the whole plate (its ideal side reaching into the overscan).
        badge: EXACT, LOSSLESS or LOSSY.
        reach, trusted_reach: the share of the frame (of the trusted region) the figures cover
            (`Samples.reach`): less than 1 for a fisheye that sees past PINHOLE_REACH_DEG.
    """

    target: str
    label: str
    model: LensModel
    parameters: dict[str, float]
    scale: float
    exact: bool
    trusted: ErrorStats | None
    frame: ErrorStats
    badge: str
    reach: float = 1.0
    trusted_reach: float | None = None

    @property
    def values(self) -> tuple[float, ...]:
        return tuple(self.parameters[n] for n in self.model.parameters)

    @property
    def judged(self) -> ErrorStats:
        """The errors a target is judged by: over the trusted region when it is known, else the frame."""
        return self.frame if self.trusted is None else self.trusted

    @property
    def judged_reach(self) -> float:
        """The share of the judged region the figures cover."""
        return self.reach if self.trusted is None or self.trusted_reach is None else self.trusted_reach

    def holds(self, threshold_px: float) -> bool:
        """True when the target reproduces our lens within `threshold_px`, both ways, where it is judged,
        and (unless it holds our coefficients exactly) all of that region is within its reach."""
        return self.judged.worst <= threshold_px and (self.exact or self.judged_reach >= 0.999)


@dataclass(frozen=True)
class Target:
    """A tool's lens model as an export target.

    Attributes:
        name: the target's name, e.g. "blender-nuke".
        label: e.g. "Blender clip NUKE".
        model: a core/tools/lens_models.py name, or a function of the calibration giving one (COLMAP picks its
            model from the lens).
        scale: the model's units per normalised unit, from the calibration.
        exact: the coefficients when the model holds our lens exactly, else None.
        start: where the fit starts.
    """

    name: str
    label: str
    model: str | Callable[[Calibration], str]
    scale: Callable[[Calibration], float] = lambda cal: 1.0
    exact: Callable[[Calibration, np.ndarray], tuple | None] = lambda cal, full: None
    start: Callable[[Calibration, np.ndarray, float], tuple] | None = None

    def model_for(self, cal: Calibration) -> LensModel:
        return lens_model(self.model(cal) if callable(self.model) else self.model)


def _only(full: np.ndarray, names: tuple[str, ...]) -> bool:
    """True when every FULL_ORDER coefficient outside `names` is zero."""
    order = ("k1", "k2", "p1", "p2", "k3", "k4")
    return all(full[i] == 0.0 for i, n in enumerate(order) if n not in names)


def _take(full: np.ndarray, names: tuple[str, ...]) -> tuple:
    order = ("k1", "k2", "p1", "p2", "k3", "k4")
    return tuple(float(full[order.index(n)]) for n in names)


def colmap_model_name(cal: Calibration) -> str:
    """The simplest COLMAP model that holds the lens exactly, or FULL_OPENCV to be fitted (r^8 term).

    SIMPLE_RADIAL and RADIAL have one focal length, so they are chosen only when fx == fy exactly. A
    fisheye is COLMAP's OPENCV_FISHEYE, the same formula; a division lens is fitted with FULL_OPENCV.
    """
    if family(cal.model) == FISHEYE:
        return "colmap-opencv-fisheye"
    if family(cal.model) == DIVISION:
        return "colmap-full-opencv"
    full = full_vector(cal.model, cal.distortion)
    square = cal.fx == cal.fy
    if square and _only(full, ("k1",)):
        return "colmap-simple-radial"
    if square and _only(full, ("k1", "k2")):
        return "colmap-radial"
    if _only(full, ("k1", "k2", "p1", "p2")):
        return "colmap-opencv"
    return "colmap-full-opencv"


def _colmap_exact(cal, full):
    name = colmap_model_name(cal)
    if name == "colmap-simple-radial":
        return _take(full, ("k1",))
    if name == "colmap-radial":
        return _take(full, ("k1", "k2"))
    if name == "colmap-opencv":
        return _take(full, ("k1", "k2", "p1", "p2"))
    if full[5] == 0.0:
        return _take(full, ("k1", "k2", "p1", "p2", "k3")) + (0.0, 0.0, 0.0)
    return None


def _nuke_scale(cal: Calibration) -> float:
    return nuke_scale(cal.fx, cal.image_size, cal.fy / cal.fx)


def _tde_scale(cal: Calibration, sensor_mm: float = 36.0) -> float:
    # The scale does not depend on the sensor width: focal and filmback scale together.
    return tde_camera_from_intrinsics(cal.K, cal.image_size, sensor_mm).scale


def _zeros_if_pinhole(n: int):
    return lambda cal, full: (0.0,) * n if not np.any(full) else None


def _wide_exact(cal: Calibration, name: str, full: np.ndarray) -> tuple | None:
    """The exact copy of a fisheye or division lens in target `name`, or None: Blender's DIVISION holds
    our division models, COLMAP's OPENCV_FISHEYE our fisheye; nothing else holds either."""
    if name == "blender-division" and family(cal.model) == DIVISION:
        return _take(full, ("k1", "k2"))
    if name == "colmap" and family(cal.model) == FISHEYE:
        return tuple(float(c) for c in fisheye_k(full))
    return None


TARGETS: dict[str, Target] = {t.name: t for t in (
    Target("blender-polynomial", "Blender clip POLYNOMIAL", "blender-polynomial",
           exact=lambda cal, full: _take(full, ("k1", "k2", "k3")) if _only(full, ("k1", "k2", "k3")) else None,
           start=lambda cal, full, s: _take(full, ("k1", "k2", "k3"))),
    Target("blender-division", "Blender clip DIVISION", "blender-division", exact=_zeros_if_pinhole(2),
           start=lambda cal, full, s: (-full[0], 0.0)),
    Target("blender-nuke", "Blender clip NUKE", "blender-nuke", scale=_nuke_scale, exact=_zeros_if_pinhole(2),
           start=lambda cal, full, s: (full[0] / s**2, 0.0)),
    Target("blender-brown", "Blender clip BROWN", "blender-brown",
           exact=lambda cal, full: _take(full, ("k1", "k2", "p1", "p2", "k3", "k4"))),
    Target("opencv", "OpenCV (k1 k2 p1 p2 k3)", "opencv",
           exact=lambda cal, full: _take(full, ("k1", "k2", "p1", "p2", "k3")) if full[5] == 0.0 else None,
           start=lambda cal, full, s: _take(full, ("k1", "k2", "p1", "p2", "k3"))),
    Target("colmap", "COLMAP", colmap_model_name, exact=_colmap_exact,
           start=lambda cal, full, s: _take(full, ("k1", "k2", "p1", "p2", "k3")) + (0.0, 0.0, 0.0)),
    Target("3de-radial4", "3DE4 Radial - Standard, Degree 4", "tde-radial4", scale=_tde_scale,
           exact=_zeros_if_pinhole(6), start=lambda cal, full, s: (-full[0] / s**2, 0, 0, 0, 0, 0)),
    Target("3de-classic", "3DE Classic LD Model", "tde-classic", scale=_tde_scale,
           exact=_zeros_if_pinhole(4), start=lambda cal, full, s: (-full[0] / s**2, 0, 0, 0)),
    # No exact case: with its coefficients 0 it is an equisolid-angle fisheye, never a pinhole.
    Target("3de-fisheye8", "3DE4 Radial - Fisheye, Degree 8", "tde-fisheye8", scale=_tde_scale),
)}


def trust_threshold(cal: Calibration) -> float:
    """The pixels within which the calibration is trusted: its quality object's threshold, else the
    default (core/options.py: TRUST_THRESHOLD_PX)."""
    return float(((cal.quality or {}).get("trusted") or {}).get("threshold_px", TRUST_THRESHOLD_PX))


def target(name: str) -> Target:
    """The Target called `name`, or an InputError naming the ones we know."""
    try:
        return TARGETS[name]
    except KeyError:
        raise InputError(f"unknown lens target {name!r}; choose one of {', '.join(TARGETS)}") from None


@dataclass
class Samples:
    """The rays a conversion is judged on, named by plate pixels.

    Attributes:
        pixels: (N, 2) plate pixels (our convention).
        distorted: (N, 2) their normalised (distorted) coordinates.
        ideal: (N, 2) their ideal normalised coordinates through our lens.
        trusted: (N,) bool, inside the trusted region; None when it is unknown.
        scale_px: (2,) pixels per normalised unit, (fx, fy).
        on_grid: (N,) bool, True for the regular grid's samples; the others are the frame's outermost
            pixels, added for the maximum and left out of the RMS (which would be biased to the edges).
        reach: the share of the frame's grid pixels that have an ideal (pinhole) point and so are here:
            1 for every pinhole lens, less for a fisheye that sees more than PINHOLE_REACH_DEG from its
            axis.
        trusted_reach: the same share of the trusted region's grid pixels; None without one.
    """

    pixels: np.ndarray
    distorted: np.ndarray
    ideal: np.ndarray
    trusted: np.ndarray | None
    scale_px: np.ndarray = field(default_factory=lambda: np.ones(2))
    on_grid: np.ndarray | None = None
    reach: float = 1.0
    trusted_reach: float | None = None


def plate_samples(cal: Calibration, region: np.ndarray | None = None, samples: int = GRID_SAMPLES) -> Samples:
    """The sampled plate pixels, their rays through our lens, and which are trusted.

    Args:
        cal: the calibration.
        region: (H, W) bool mask of trusted plate pixels, or None for the calibration's own trusted
            region (core/quality.trusted_mask), or, without one, the convex hull of the observed corners
            (no trusted region for a calibration without views).
        samples: about how many grid samples.
    Raises:
        InputError: a mask of the wrong shape; a lens that cannot be undistorted anywhere.
    """
    w, h = (int(s) for s in cal.image_size)
    if region is None:
        region = trusted_mask(cal)  # None for a calibration without a quality object: then the hull
    mask = None if region is None else np.asarray(region, dtype=bool)
    if mask is not None and mask.shape != (h, w):
        raise InputError(f"the trusted region must be an (H, W) = ({h}, {w}) mask, not shape {mask.shape}")
    step = max(1, int(round(math.sqrt(w * h / samples))))
    u, v = np.meshgrid(np.arange(0, w, step, dtype=float), np.arange(0, h, step, dtype=float))
    grid = np.stack([u.ravel(), v.ravel()], axis=-1)
    # The largest errors are usually at the edges of the frame and of the trusted region: both are
    # sampled densely as well, for the maxima (they stay out of the RMS).
    edges = [frame_edge_pixels((w, h), per_edge=max(64, max(w, h) // step))]
    if mask is not None:
        edges.append(region_edge_pixels(mask, 8 * max(w, h)))
    pixels = np.concatenate([grid, *edges])
    on_grid = np.arange(len(pixels)) < len(grid)
    K = np.asarray(cal.K, dtype=float)
    distorted = normalised_from_pixels(K, pixels)
    # A fisheye pixel whose ray is 90 degrees or more from the axis has no ideal point: no target here,
    # all written on X/Z, can reach it. Nor, in practice, one past PINHOLE_REACH_DEG, whose ideal point
    # is over 3.7 focal lengths out: matching it would spend every coefficient of a target on the rim.
    # Both are left out (`Samples.reach` says how much of the frame that is).
    ideal, ok = undistort_normalised(distorted, full_vector(cal.model, cal.distortion), model=cal.model)
    if family(cal.model) == FISHEYE:
        ok &= np.hypot(ideal[:, 0], ideal[:, 1]) <= math.tan(math.radians(PINHOLE_REACH_DEG))
    if not ok.any():
        raise InputError("this lens cannot be undistorted anywhere in the frame, so it cannot be converted")
    if mask is not None:
        index = np.clip(np.rint(pixels).astype(int), 0, [w - 1, h - 1])
        trusted = mask[index[:, 1], index[:, 0]]
    else:
        corners = observed_pixels(cal)
        trusted = inside_hull(corners, pixels) if len(corners) >= 3 else None
    reach = float(ok[on_grid].mean())
    trusted_reach = None if trusted is None or not (trusted & on_grid).any() else float(ok[trusted & on_grid].mean())
    pixels, distorted, ideal, on_grid = pixels[ok], distorted[ok], ideal[ok], on_grid[ok]
    trusted = None if trusted is None else trusted[ok]
    return Samples(pixels, distorted, ideal, trusted, np.array([cal.fx, cal.fy]), on_grid, reach, trusted_reach)


def region_edge_pixels(mask: np.ndarray, limit: int) -> np.ndarray:
    """(N, 2) pixels (u, v) of a mask's edge: True pixels with a False (or outside) 4-neighbour,
    evenly thinned to at most `limit`."""
    padded = np.pad(mask, 1, constant_values=False)
    inner = padded[:-2, 1:-1] & padded[2:, 1:-1] & padded[1:-1, :-2] & padded[1:-1, 2:]
    v, u = np.nonzero(mask & ~inner)
    keep = slice(None, None, max(1, -(-len(u) // limit)))
    return np.column_stack([u[keep], v[keep]]).astype(float)


def _stats(distort_err: np.ndarray, undistort_err: np.ndarray, on_grid: np.ndarray) -> ErrorStats:
    def rms(e):
        e = e[on_grid] if on_grid.any() else e
        return float(np.sqrt(np.mean(e * e))) if len(e) else float("nan")

    def top(e):
        return float(e.max()) if len(e) else float("nan")

    return ErrorStats(rms(distort_err), top(distort_err), rms(undistort_err), top(undistort_err), len(distort_err))


def measure_errors(model: LensModel, values, scale: float, s: Samples):
    """Per-sample errors of `model` with coefficients `values`, pixels: (distort (N,), undistort (N,))."""
    distorted, ok_d = model.distort(s.ideal, values, scale)
    ideal, ok_u = model.undistort(s.distorted, values, scale)
    distort_err = np.hypot(*((distorted - s.distorted) * s.scale_px).T)
    undistort_err = np.hypot(*((ideal - s.ideal) * s.scale_px).T)
    distort_err[~ok_d] = np.inf
    undistort_err[~ok_u] = np.inf
    return distort_err, undistort_err


def fit_mask(s: Samples, n_parameters: int) -> np.ndarray:
    """(N,) bool: the samples a fit uses: the trusted ones when known (and enough), else all.

    Outside the trusted region our own lens is an extrapolation; matching it there would spend the
    target's few coefficients on a guess, at the cost of the region the board measured.
    """
    if s.trusted is not None and int(s.trusted.sum()) >= 4 * max(1, n_parameters):
        return s.trusted
    return np.ones(len(s.pixels), bool)


def fit(model: LensModel, start, scale: float, s: Samples, use: np.ndarray | None = None) -> tuple[float, ...]:
    """Coefficients of `model` closest to our lens, in pixels, in its closed direction.

    Args:
        model, scale: the target formula and its units (core/tools/lens_models.py).
        start: the coefficients to start from.
        s: the samples.
        use: (N,) bool, the samples to fit over (default `fit_mask`).
    """
    use = fit_mask(s, len(model.parameters)) if use is None else use
    # A sample without a ray (past our lens's reach) or without a pixel has nothing to fit to.
    use = use & np.all(np.isfinite(s.ideal), axis=-1) & np.all(np.isfinite(s.distorted), axis=-1)
    if model.direction == "distort":
        source, wanted = s.ideal[use], s.distorted[use]
    else:
        source, wanted = s.distorted[use], s.ideal[use]

    def residuals(p):
        return ((model.closed_form(source, p, scale) - wanted) * s.scale_px).ravel()

    start = np.asarray(start, dtype=float)
    if len(start) != len(model.parameters):
        start = np.zeros(len(model.parameters))
    if not use.any() or not np.all(np.isfinite(residuals(start))):
        raise CalibrationError(f"{model.label} cannot be fitted to this lens: its formula has no value at some of "
                               "the pixels the lens is known at")
    result = least_squares(residuals, start, method="lm", xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=2000)
    return tuple(float(c) for c in result.x)


def convert(cal: Calibration, name: str, region: np.ndarray | None = None, samples: Samples | None = None,
            fit_over: str = "trusted") -> Conversion:
    """Our lens in the target `name`, with its fidelity measured.

    Args:
        cal: the calibration (skew is ignored: no target has it; the writers refuse it).
        name: a TARGETS name.
        region: (H, W) bool trusted mask, or None (module docstring).
        samples: precomputed `plate_samples(cal, region)`, to convert to several targets at once.
        fit_over: "trusted" (the trusted region when known, else the frame) or "frame" (the whole plate:
            worse inside the region the board covered, better at the frame's corners).
    """
    if fit_over not in FIT_OVER:
        raise InputError(f"fit over 'trusted' or 'frame', not {fit_over!r}")
    spec = target(name)
    model = spec.model_for(cal)
    s = samples if samples is not None else plate_samples(cal, region)
    full = full_vector(cal.model, cal.distortion)
    scale = float(spec.scale(cal))
    polynomial = family(cal.model) == POLYNOMIAL
    values = spec.exact(cal, full) if polynomial else _wide_exact(cal, name, full)
    exact = values is not None
    if not exact:
        # The starts read our polynomial's coefficients; a wide lens's mean something else: start at 0.
        start = spec.start(cal, full, scale) if spec.start and polynomial else (0.0,) * len(model.parameters)
        use = fit_mask(s, len(model.parameters)) if fit_over == "trusted" else np.ones(len(s.pixels), bool)
        values = fit(model, start, scale, s, use)
    distort_err, undistort_err = measure_errors(model, values, scale, s)
    on_grid = s.on_grid if s.on_grid is not None else np.ones(len(s.pixels), bool)
    frame = _stats(distort_err, undistort_err, on_grid)
    trusted = None if s.trusted is None else _stats(distort_err[s.trusted], undistort_err[s.trusted], on_grid[s.trusted])
    if exact and frame.worst <= EXACT_PX:
        badge = EXACT
    elif frame.worst <= LOSSLESS_PX:
        badge = LOSSLESS
    else:
        badge = LOSSY
    label = spec.label if name != "colmap" else model.label
    return Conversion(name, label, model, dict(zip(model.parameters, values)), scale, exact, trusted, frame, badge,
                      s.reach, s.trusted_reach)


def fidelity_table(cal: Calibration, region: np.ndarray | None = None, names=None, fit_over: str = "trusted"
                   ) -> list[Conversion]:
    """Every target (or `names`) converted and measured, in TARGETS order (arguments as `convert`)."""
    s = plate_samples(cal, region)
    rows = []
    for n in (names or TARGETS):
        try:
            rows.append(convert(cal, n, samples=s, fit_over=fit_over))
        except CalibrationError:  # a target whose formula cannot be fitted to this lens: its figures fail
            rows.append(_unfitted(cal, n, s))
    return rows


def _unfitted(cal: Calibration, name: str, s: Samples) -> Conversion:
    """The row of a target `fit` could not fit to the lens: every figure NaN ("fails"), lossy."""
    spec = target(name)
    model = spec.model_for(cal)
    nothing = ErrorStats(*(4 * [float("nan")]), 0)
    return Conversion(name, spec.label if name != "colmap" else model.label, model, {}, float(spec.scale(cal)),
                      False, None if s.trusted is None else nothing, nothing, LOSSY, s.reach, s.trusted_reach)


def _px(x: float) -> str:
    if not math.isfinite(x):
        return "fails"
    return f"{x:.4f}" if x < 1e4 else f"{x:.3g}"  # a wide lens in a pinhole model can be millions off


def format_table(rows: list[Conversion]) -> str:
    """The fidelity table as text: RMS and max, trusted region / whole frame, both directions, badge."""
    head = (f"{'target':<34} {'trusted rms/max px':>20} {'frame rms/max px':>20}  badge\n"
            f"{'':<34} {'(worst direction)':>20} {'(worst direction)':>20}\n")
    lines = []
    for row in rows:
        t = "n/a (no views)" if row.trusted is None else f"{_px(row.trusted.rms)} / {_px(row.trusted.worst)}"
        f = f"{_px(row.frame.rms)} / {_px(row.frame.worst)}"
        lines.append(f"{row.label:<34} {t:>20} {f:>20}  {row.badge}")
    notes = []
    partial = [r for r in rows if r.reach < 0.999]
    if partial:
        r = partial[0]
        trusted = "" if r.trusted_reach is None else f" and {100 * r.trusted_reach:.0f}% of the trusted region"
        notes.append(f"the figures cover the {100 * r.reach:.0f}% of the frame{trusted} within {PINHOLE_REACH_DEG:g} "
                     "degrees of the axis; the rest is beyond every pinhole target (an exact target holds it too)")
    return head + "\n".join(lines) + "\n" + "".join(f"note: {n}\n" for n in notes)


# ---- Blender's clip: pick the best model the user allows ------------------------------------------

CLIP_MODELS = tuple(CLIP_LENS_MODELS)
_CLIP_TARGET = {"POLYNOMIAL": "blender-polynomial", "DIVISION": "blender-division", "NUKE": "blender-nuke",
                "BROWN": "blender-brown"}


@dataclass
class ClipChoice:
    """The clip lens model Build Scene should use.

    Attributes:
        model: 'POLYNOMIAL', 'DIVISION', 'NUKE' or 'BROWN'.
        conversion: its measured fidelity.
        settings: the clip camera to set (core/blender_camera.ClipCameraSettings).
        others: the fidelity of the other allowed models, for the panel.
        summary: one sentence saying what the choice loses.
    """

    model: str
    conversion: Conversion
    settings: ClipCameraSettings
    others: list[Conversion]
    summary: str

    @property
    def exact(self) -> bool:
        return self.conversion.badge == "exact"

    @property
    def message(self) -> str:
        """The line a build reports about the clip's lens."""
        return f"movie clip lens: {self.summary}"

    @property
    def lens_note(self) -> str | None:
        """What the clip keeps of what its lens model loses (movie_clip.LENS_NOTE); None when exact."""
        return None if self.exact else self.message


def best_clip_model(cal: Calibration, allowed=CLIP_MODELS, region: np.ndarray | None = None,
                    sensor_mm: float = 36.0, fit_over: str = "trusted") -> ClipChoice:
    """The allowed clip model that reproduces the lens best: the smallest worst error over the trusted
    region (over the frame when that is unknown).

    Args:
        cal: the calibration (skew 0).
        allowed: some of 'POLYNOMIAL', 'DIVISION', 'NUKE', 'BROWN'; ties go to the first allowed.
        region: (H, W) bool trusted mask, or None (the observed corners' hull).
        sensor_mm: the clip's sensor width.
        fit_over: as in `convert`.
    Raises:
        InputError: nothing allowed, or a name that is not one of the four.
    """
    allowed = tuple(allowed)
    if not allowed:
        raise InputError("allow at least one of Blender's clip models: POLYNOMIAL, DIVISION, NUKE or BROWN")
    for m in allowed:
        if m not in _CLIP_TARGET:
            raise InputError(f"Blender's clip has no {m!r} model; choose from {', '.join(CLIP_MODELS)}")
    s = plate_samples(cal, region)
    rows = [convert(cal, _CLIP_TARGET[m], samples=s, fit_over=fit_over) for m in allowed]
    def worst(row):  # judged where the lens is known, when that is known
        return row.frame.worst if row.trusted is None else row.trusted.worst

    best_index = min(range(len(rows)), key=lambda i: (worst(rows[i]), i))
    best, model = rows[best_index], allowed[best_index]
    settings = clip_settings(cal.K, cal.image_size, model, best.values, sensor_mm)
    if best.badge == EXACT:
        summary = f"{model} holds this lens exactly"
    else:
        trusted = "" if best.trusted is None else (
            f", {_px(best.trusted.worst)} px within the region the board covered")
        summary = (f"{model} is the closest allowed model; it is off by up to {_px(best.frame.worst)} px over "
                   f"the frame (RMS {_px(best.frame.rms)} px){trusted}; use the ST map for exact distortion")
    if s.reach < 0.999:  # more than the outermost pixels
        summary += (f"; {100 * (1 - s.reach):.1f}% of the frame sees more than {PINHOLE_REACH_DEG:g} degrees from "
                    "the axis, which no clip model is fitted to (Cycles' fisheye camera holds it)")
    return ClipChoice(model, best, settings, rows, summary)


# ---- import: another tool's lens back into ours ---------------------------------------------------

def lens_from_foreign(model: LensModel, values, scale: float, K: np.ndarray, image_size,
                      samples: int = GRID_SAMPLES) -> tuple[dict[str, float], float]:
    """Our brown lens (k1 k2 p1 p2 k3) fitted to a foreign lens over the whole frame.

    Args:
        model, values, scale: the foreign lens (core/tools/lens_models.py).
        K: (3, 3) pixels; image_size: (W, H).
    Returns:
        ({name: value} of our brown model, the worst error of the fit over the frame, pixels, in the
        foreign lens's closed direction). A pinhole foreign lens gives zeros exactly.
    """
    names = ("k1", "k2", "p1", "p2", "k3")
    if not np.any(np.asarray(values, dtype=float)):
        return dict.fromkeys(names, 0.0), 0.0
    w, h = (int(s) for s in image_size)
    step = max(1, int(round(math.sqrt(w * h / samples))))
    u, v = np.meshgrid(np.arange(0, w, step, dtype=float), np.arange(0, h, step, dtype=float))
    pixels = np.concatenate([np.stack([u.ravel(), v.ravel()], axis=-1), frame_edge_pixels((w, h))])
    K = np.asarray(K, dtype=float)
    distorted = normalised_from_pixels(K, pixels)
    ideal, ok = model.undistort(distorted, values, scale)
    s = Samples(pixels[ok], distorted[ok], ideal[ok], None, np.array([K[0, 0], K[1, 1]]))
    ours = lens_model("opencv")
    fitted = fit(ours, np.zeros(5), 1.0, s, np.ones(len(s.pixels), bool))
    residual = (ours.closed_form(s.ideal, fitted) - s.distorted) * s.scale_px
    return dict(zip(names, fitted)), float(np.hypot(*residual.T).max())
