"""ST maps: lens distortion as a per-pixel lookup that Nuke, Fusion and Blender apply exactly.

An ST map is an image the size of the *output*. Each pixel holds where to sample the *source* image, in
the Nuke/Fusion STMap convention (docs/stmaps.md):

    R = s = (u + 0.5) / W_src          u, v: the source position in our pixels (OpenCV's integer
    G = t = 1 - (v + 0.5) / H_src      centres, y down), so s, t count from the bottom-left corner
                                       and the centre of the bottom-left pixel is (0.5/W, 0.5/H).

Row 0 of the array is the top row of the image, as images are stored.

Two maps come from one calibration:
- the *undistort* map outputs the ideal pinhole image and samples the plate. Each output pixel is an
  ideal point, so it needs only the forward model: plate = K distort(K_ideal^-1 ideal).
- the *redistort* map outputs the plate-sized distorted image and samples an undistorted (CG) render.
  Each output pixel is a distorted point, so it needs the model's inverse (core/lens/undistort.py).

The ideal side may be overscanned (core/tools/overscan.py): then the undistort map is larger than the plate,
and the redistort map samples a render that is larger than the plate.

Where the model cannot be trusted (it folds back, or the inverse does not converge) `valid` is False,
the map holds (-1, -1) (outside the source, so samplers return black) and B = A = 0 in the RGBA image.
So it is where the plate pixel lies outside the image circle the photos show (core/lens/image_circle.py):
the frame is black there, and nothing is mapped to or from it.

Every model works here, the fisheye too. A fisheye plate that reaches 90 degrees from its axis has no
whole rectilinear image: its maps are made for a chosen field of view (`overscan.fov_camera`). For a
fisheye, and for any map made for a field of view, a pixel whose source lies outside the source image (a
plate pixel beyond what the render holds, or an ideal pixel beyond the plate) is invalid as well.
"""
from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from ..lens import image_circle
from ..lens.distortion import FISHEYE, distort_xy_derivatives, family, full_vector
from ..errors import InputError
from .overscan import OverscanCamera, overscan_camera
from ..lens.projection import normalised_from_pixels
from ..types import Calibration
from ..lens.undistort import DEFAULT_TOL, fold_radius_squared, undistort_normalised, undistort_pixels

DIRECTIONS = ("undistort", "redistort")
#: What an invalid pixel holds in s and t: outside [0, 1], so every sampler returns black there.
INVALID_ST = -1.0
#: Rows per block when building a map, so a 24-megapixel map does not need gigabytes at once.
_BLOCK_PIXELS = 1 << 18


@dataclass
class StMap:
    """An ST map and what it is for.

    Attributes:
        direction: "undistort" (output: ideal image; source: the plate) or "redistort" (output: the
            plate-sized distorted image; source: the ideal, possibly overscanned, render).
        st: (H_out, W_out, 2) float32 (s, t) per output pixel, STMap convention (module docstring);
            row 0 is the top row.
        valid: (H_out, W_out) bool, True where the model is one-to-one and (redistort) the inverse
            converged: the valid-intrinsics region. st holds INVALID_ST elsewhere.
        output_size: (W_out, H_out) pixels.
        source_size: (W_src, H_src) pixels.
        camera: the ideal (render) camera, overscanned or not.
    """

    direction: str
    st: np.ndarray
    valid: np.ndarray
    output_size: tuple[int, int]
    source_size: tuple[int, int]
    camera: OverscanCamera

    @property
    def valid_fraction(self) -> float:
        """The share of output pixels inside the valid region, 0..1."""
        return float(self.valid.mean())

    def rgba(self) -> np.ndarray:
        """(H_out, W_out, 4) float32 R = s, G = t, B = A = valid (1 or 0).

        B carries validity too because Blender 4.2's Map UV node reads the UV input's third channel as
        alpha; a zero there blanks the pixel, as it should for an invalid one.
        """
        out = np.empty(self.st.shape[:2] + (4,), np.float32)
        out[..., :2] = self.st
        out[..., 2] = self.valid
        out[..., 3] = self.valid
        return out


def st_from_pixels(uv: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """(..., 2) pixels (OpenCV centres, y down) of an image of `size` (W, H) to (..., 2) STMap (s, t)."""
    uv = np.asarray(uv, dtype=float)
    return np.stack([(uv[..., 0] + 0.5) / size[0], 1.0 - (uv[..., 1] + 0.5) / size[1]], axis=-1)


def pixels_from_st(st: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """(..., 2) STMap (s, t) to (..., 2) pixels of an image of `size` (W, H): the inverse of st_from_pixels."""
    st = np.asarray(st, dtype=float)
    return np.stack([st[..., 0] * size[0] - 0.5, (1.0 - st[..., 1]) * size[1] - 0.5], axis=-1)


def inside(uv: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """(...,) True where pixels (..., 2) lie on an image of `size` (W, H), edges of the edge pixels included."""
    return (uv[..., 0] >= -0.5) & (uv[..., 0] <= size[0] - 0.5) & (uv[..., 1] >= -0.5) & (uv[..., 1] <= size[1] - 0.5)


def map_pixels(lookup, out_size: tuple[int, int], src_size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """The (s, t) and validity of every pixel of an output image of `out_size` (W, H), built in blocks of rows.

    Args:
        lookup: lookup(grid (rows, W, 2) output pixels (u, v)) -> (source pixels (rows, W, 2), ok (rows, W)).
        src_size: the source image's (W, H), which s and t are fractions of.
    Returns:
        (st (H, W, 2) float32 with INVALID_ST where not ok, valid (H, W) bool).
    """
    w, h = int(out_size[0]), int(out_size[1])
    st = np.empty((h, w, 2), np.float32)
    valid = np.empty((h, w), bool)
    rows_per_block = max(1, _BLOCK_PIXELS // w)
    u = np.arange(w, dtype=float)
    for r0 in range(0, h, rows_per_block):
        rows = np.arange(r0, min(h, r0 + rows_per_block), dtype=float)
        src, ok = lookup(np.stack(np.meshgrid(u, rows), axis=-1))
        block = st_from_pixels(src, src_size)
        block[~ok] = INVALID_ST
        st[r0:r0 + len(rows)] = block
        valid[r0:r0 + len(rows)] = ok
    return st, valid


def _camera(cal: Calibration, overscan) -> OverscanCamera:
    if isinstance(overscan, OverscanCamera):
        if tuple(overscan.plate_size) != tuple(cal.image_size):
            raise InputError(
                f"the overscan camera was made for a {overscan.plate_size[0]}x{overscan.plate_size[1]} "
                f"plate, but the calibration is {cal.image_size[0]}x{cal.image_size[1]}"
            )
        return overscan
    return overscan_camera(cal, overscan)


def build_stmap(cal: Calibration, direction: str, overscan: float | str | OverscanCamera = 1.0,
                workers: int | None = None) -> StMap:
    """Compute an ST map.

    Args:
        cal: the calibration (K, image_size, model and distortion are used).
        direction: "undistort" or "redistort" (module docstring).
        overscan: 1.0 (none), a factor >= 1, "auto" (what the distortion needs, core/tools/overscan.py), or
            an OverscanCamera from `overscan_camera`.
        workers: threads computing blocks of rows at once (numpy releases the GIL); default: one per core.
    Returns:
        The StMap. Undistort: output size = the render camera's size, source = the plate.
        Redistort: output size = the plate, source = the render camera's size.
    Raises:
        InputError: an unknown direction or a bad overscan.
    """
    if direction not in DIRECTIONS:
        raise InputError(f"the ST map direction must be 'undistort' or 'redistort', not {direction!r}")
    camera = _camera(cal, overscan)
    plate_size = (int(cal.image_size[0]), int(cal.image_size[1]))
    if direction == "undistort":
        out_size, src_size = camera.size, plate_size
    else:
        out_size, src_size = plate_size, camera.size
    w, h = out_size
    st = np.empty((h, w, 2), np.float32)
    valid = np.empty((h, w), bool)
    compute = _MapBlocks(cal, direction, camera, src_size, st, valid)
    rows_per_block = max(1, _BLOCK_PIXELS // w)
    blocks = [(r0, min(h, r0 + rows_per_block)) for r0 in range(0, h, rows_per_block)]
    workers = max(1, min(len(blocks), workers or os.cpu_count() or 1))
    if workers == 1:
        for rows in blocks:
            compute(rows)
    else:
        pool = ThreadPoolExecutor(max_workers=workers)
        try:
            for future in [pool.submit(compute, rows) for rows in blocks]:
                future.result()  # Ctrl-C lands here, between blocks; the queued ones are dropped
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
    return StMap(direction, st, valid, out_size, src_size, camera)


#: The redistort map's first solve is on a grid of plate pixels this far apart; every pixel then starts
#: Newton's method from the grid's bilinear interpolation, a few 1e-4 px from its root.
COARSE_STEP = 8
#: Newton steps from that start: two take it below 1e-12 (quadratic convergence); a pixel that is not
#: there yet, or whose solution is not in the valid region, is solved again from scratch.
POLISH_STEPS = 2


class _MapBlocks:
    """Fills blocks of rows of an ST map (st, valid) in place: `build_stmap`'s work, one block per call.

    Undistort (ideal pixel -> plate pixel): the forward model and its Jacobian in one pass; a pixel is
    valid inside the fold radius with a positive Jacobian determinant (core/lens/undistort.valid_ideal).
    Redistort (plate pixel -> ideal pixel): the inverse, solved exactly as core/lens/undistort.py does
    (converged to DEFAULT_TOL and valid), but from the interpolated solution of a coarse grid, so each
    pixel needs POLISH_STEPS Newton steps instead of a dozen with line searches. The fisheye is
    inverted on its ray angle by undistort_pixels directly.
    """

    def __init__(self, cal, direction, camera, src_size, st, valid):
        self.direction, self.camera, self.src_size, self.st, self.valid = direction, camera, src_size, st, valid
        self.model = cal.model
        self.full = full_vector(cal.model, cal.distortion)
        self.K_plate = np.asarray(cal.K, dtype=float)
        self.K_ideal = np.asarray(camera.K, dtype=float)
        self.fold_r2 = fold_radius_squared(self.full, cal.model)
        self.clipped = camera.fov_deg is not None or family(cal.model) == FISHEYE
        self.circle = (cal.quality or {}).get("image_circle")  # the photos' image circle, if they show one
        self.polish = direction == "redistort" and family(cal.model) != FISHEYE and np.any(self.full)
        if self.polish:
            self._coarse(cal.image_size)

    def _coarse(self, size):
        w, h = size
        self.grid_u = np.unique(np.append(np.arange(0, w, COARSE_STEP, dtype=float), w - 1.0))
        self.grid_v = np.unique(np.append(np.arange(0, h, COARSE_STEP, dtype=float), h - 1.0))
        nodes = np.stack(np.meshgrid(self.grid_u, self.grid_v), axis=-1)
        xy, ok = undistort_normalised(normalised_from_pixels(self.K_plate, nodes), self.full, model=self.model)
        self.grid_xy = np.where(ok[..., None], xy, np.nan)

    def __call__(self, rows: tuple[int, int]) -> None:
        r0, r1 = rows
        w = self.st.shape[1]
        u = np.arange(w, dtype=float)[None, :]
        v = np.arange(r0, r1, dtype=float)[:, None]
        if self.direction == "undistort":
            src, ok = self._distort(u, v)
        elif self.polish:
            src, ok = self._undistort_polished(u, v)
        else:
            grid = np.stack(np.broadcast_arrays(u, v), axis=-1)
            src, ok = undistort_pixels(self.K_plate, self.full, grid, K_ideal=self.K_ideal, model=self.model)
            src = (src[..., 0], src[..., 1])
        su, sv = src
        if self.clipped:  # the render holds part of the plate: nothing outside the source is valid
            ok &= inside(np.stack(np.broadcast_arrays(su, sv), axis=-1), self.src_size)
        if self.circle:  # the plate pixel: the source of an undistort map, the output of a redistort map
            plate = np.stack(np.broadcast_arrays(su, sv) if self.direction == "undistort"
                             else np.broadcast_arrays(u, v), axis=-1)
            ok &= image_circle.inside(self.circle, plate)
        block = self.st[r0:r1]
        block[..., 0] = np.where(ok, (su + 0.5) / self.src_size[0], INVALID_ST)
        block[..., 1] = np.where(ok, 1.0 - (sv + 0.5) / self.src_size[1], INVALID_ST)
        self.valid[r0:r1] = ok

    def _distort(self, u, v):
        """Plate pixels (u, v) of the ideal pixels, and where the model is one-to-one."""
        Ki, Kp = self.K_ideal, self.K_plate
        y = (v - Ki[1, 2]) / Ki[1, 1]
        x = (u - Ki[0, 2] - Ki[0, 1] * y) / Ki[0, 0]
        x, y = np.broadcast_arrays(x, y)
        (xd, yd), ((a, b), (c, d)), _ = distort_xy_derivatives(self.model, x, y, self.full, ())
        with np.errstate(invalid="ignore"):
            ok = (x * x + y * y < self.fold_r2) & (a * d - b * c > 0)
        return (Kp[0, 0] * xd + Kp[0, 1] * yd + Kp[0, 2], Kp[1, 1] * yd + Kp[1, 2]), ok

    def _undistort_polished(self, u, v):
        """Ideal pixels (u, v) of the plate pixels, and which are exact (module docstring)."""
        Kp, Ki = self.K_plate, self.K_ideal
        target_y = np.broadcast_to((v - Kp[1, 2]) / Kp[1, 1], (v.shape[0], u.shape[1]))
        target_x = (u - Kp[0, 2] - Kp[0, 1] * target_y) / Kp[0, 0]
        x, y = self._start(u, v)
        for step in range(POLISH_STEPS + 1):
            (xd, yd), ((a, b), (c, d)), _ = distort_xy_derivatives(self.model, x, y, self.full, ())
            xd -= target_x
            yd -= target_y
            det = a * d - b * c
            if step == POLISH_STEPS:
                break
            with np.errstate(divide="ignore", invalid="ignore"):
                x = x - (d * xd - b * yd) / det
                y = y - (a * yd - c * xd) / det
        with np.errstate(invalid="ignore"):
            ok = (xd * xd + yd * yd <= DEFAULT_TOL**2) & (x * x + y * y < self.fold_r2) & (det > 0)
        again = ~ok  # not there from the start: solved from scratch, as undistort_normalised does
        if again.any():
            xy, ok_again = undistort_normalised(np.stack([target_x[again], target_y[again]], axis=-1), self.full,
                                                model=self.model)
            x[again], y[again] = xy[:, 0], xy[:, 1]
            ok[again] = ok_again
        return (Ki[0, 0] * x + Ki[0, 1] * y + Ki[0, 2], Ki[1, 1] * y + Ki[1, 2]), ok

    def _start(self, u, v):
        """Bilinear interpolation of the coarse solution at the plate pixels (NaN next to a node that
        did not solve: those pixels fall through to the full solve)."""
        def cell(axis, values):
            i = np.clip(np.searchsorted(axis, values, side="right") - 1, 0, len(axis) - 2)
            return i, (values - axis[i]) / (axis[i + 1] - axis[i])

        i, fu = cell(self.grid_u, u[0])
        j, fv = cell(self.grid_v, v[:, 0])
        fv = fv[:, None]
        out = []
        for k in (0, 1):  # first along v on the coarse columns (small), then along u to every pixel
            g = self.grid_xy[..., k]
            rows = g[j] * (1 - fv) + g[j + 1] * fv
            out.append(rows[:, i] * (1 - fu) + rows[:, i + 1] * fu)
        return out[0], out[1]


def bilinear_taps(stmap: StMap) -> list[np.ndarray]:
    """The map split into four nearest-neighbour lookups whose weighted sum is bilinear interpolation.

    Blender 4.2's Map UV node offers only nearest and EWA ("anisotropic") filtering, and EWA shifts a
    sub-pixel lookup by up to a tenth of a pixel. But it multiplies its result by the UV input's third
    channel, so four nearest lookups of the neighbouring pixel centres, each carrying its bilinear weight
    in that channel, add up to exact bilinear interpolation (blender/scene/stmap_nodes.py adds them).

    Returns:
        4 arrays (H_out, W_out, 4) float32: R, G = (s, t) of the k-th neighbour's pixel centre,
        B = A = its weight (0 where the map is invalid). Order: (x0, y0), (x0+1, y0), (x0, y0+1),
        (x0+1, y0+1), with (x0, y0) the source pixel at or above-left of the sample, y down.
    """
    src = pixels_from_st(stmap.st, stmap.source_size)
    x0 = np.floor(src[..., 0])
    y0 = np.floor(src[..., 1])
    fx = src[..., 0] - x0
    fy = src[..., 1] - y0
    taps = []
    for dx, dy in ((0, 0), (1, 0), (0, 1), (1, 1)):
        weight = (fx if dx else 1 - fx) * (fy if dy else 1 - fy)
        weight = np.where(stmap.valid, weight, 0.0)
        centre = st_from_pixels(np.stack([x0 + dx, y0 + dy], axis=-1), stmap.source_size)
        centre[~stmap.valid] = INVALID_ST
        tap = np.empty(stmap.st.shape[:2] + (4,), np.float32)
        tap[..., :2] = centre
        tap[..., 2] = weight
        tap[..., 3] = weight
        taps.append(tap)
    return taps
