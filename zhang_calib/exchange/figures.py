"""The report's figures, drawn with OpenCV and numpy (no plotting library to ship): BGR uint8 arrays.

- `coverage_figure`: where the board's corners fell, the 10 x 10 coverage cells shaded, and the
  trusted region's boundary;
- `uncertainty_figure`: the aligned projection std over the frame, colour-mapped, with contours at
  the trust threshold and a scale bar;
- `residual_figure`: one view's residual vectors, magnified by a factor written on the figure, over
  its photo when the photo can be found;
- `rms_bar_chart`: the per-view RMS with the median and the flagging line;
- `residual_histogram`: the residual norms against the Rayleigh curve that Gaussian noise of the
  calibration's sigma would give.
Figures are at most FIGURE_WIDTH pixels wide; the frame figures keep the image's aspect.
"""
from __future__ import annotations

import math

import cv2
import numpy as np

from ..core.trust.advice import VIEW_RMS_FACTOR
from ..core.lens.distortion import full_vector
from ..core.lens.observed_hull import observed_pixels
from ..core.lens.projection import project
from ..core.trust.quality import trusted_mask
from ..core.types import Calibration

FIGURE_WIDTH = 800
FONT = cv2.FONT_HERSHEY_SIMPLEX
INK = (40, 40, 40)
PAPER = (250, 250, 250)
TRUSTED_EDGE = (40, 160, 40)
OBSERVED = (200, 90, 20)
RESIDUAL = (20, 20, 220)


def _frame_scale(cal: Calibration) -> float:
    return min(1.0, FIGURE_WIDTH / cal.image_size[0])


def _text(image, text: str, origin, scale: float = 0.5, colour=INK, thickness: int = 1) -> None:
    x, y = int(origin[0]), int(origin[1])
    cv2.putText(image, text, (x, y), FONT, scale, (255, 255, 255), thickness + 3, cv2.LINE_AA)
    cv2.putText(image, text, (x, y), FONT, scale, colour, thickness, cv2.LINE_AA)


def _with_caption(image: np.ndarray, caption: str) -> np.ndarray:
    """`image` under its caption, wrapped onto as many lines as the figure's width needs."""
    lines, line = [], ""
    for word in caption.split():
        trial = f"{line} {word}".strip()
        if line and cv2.getTextSize(trial, FONT, 0.5, 1)[0][0] > image.shape[1] - 12:
            lines.append(line)
            line = word
        else:
            line = trial
    lines.append(line)
    band = np.full((8 + 20 * len(lines), image.shape[1], 3), PAPER, np.uint8)
    for k, text in enumerate(lines):
        _text(band, text, (6, 19 + 20 * k), 0.5)
    return np.vstack([band, image])


def _trusted_outline(cal: Calibration, image: np.ndarray, scale: float) -> None:
    """Draw the trusted region's boundary on `image` (already scaled by `scale`)."""
    mask = trusted_mask(cal)
    if mask is None:
        return
    small = cv2.resize(mask.astype(np.uint8) * 255, (image.shape[1], image.shape[0]), interpolation=cv2.INTER_NEAREST)
    contours, _ = cv2.findContours(small, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    cv2.drawContours(image, contours, -1, TRUSTED_EDGE, 2, cv2.LINE_AA)


def coverage_figure(cal: Calibration) -> np.ndarray:
    """(H, W, 3) uint8 BGR: the frame with the covered cells, every observed corner and the trusted edge."""
    scale = _frame_scale(cal)
    w, h = (int(round(s * scale)) for s in cal.image_size)
    image = np.full((h, w, 3), 255, np.uint8)
    quality = cal.quality or {}
    if "coverage" in quality:
        covered = np.array(quality["coverage"]["covered"], dtype=bool)
        rows, cols = covered.shape
        for r in range(rows):
            for c in range(cols):
                if covered[r, c]:
                    cv2.rectangle(image, (c * w // cols, r * h // rows), ((c + 1) * w // cols, (r + 1) * h // rows),
                                  (235, 225, 210), -1)
        for k in range(1, cols):
            cv2.line(image, (k * w // cols, 0), (k * w // cols, h), (225, 225, 225), 1)
        for k in range(1, rows):
            cv2.line(image, (0, k * h // rows), (w, k * h // rows), (225, 225, 225), 1)
    for x, y in observed_pixels(cal) * scale:
        cv2.circle(image, (int(round(x)), int(round(y))), 1, OBSERVED, -1, cv2.LINE_AA)
    _trusted_outline(cal, image, scale)
    cv2.rectangle(image, (0, 0), (w - 1, h - 1), INK, 1)
    caption = "coverage: cells with corners shaded, corners in blue, trusted region inside the green edge"
    if "coverage" in quality:
        caption = (f"coverage {100 * quality['coverage']['covered_fraction']:.0f}% of cells, trusted "
                   f"{100 * quality['trusted']['fraction']:.0f}% (green edge); corners in blue")
    return _with_caption(image, caption)


def _colour_bar(values_max: float, height: int) -> np.ndarray:
    ramp = np.linspace(255, 0, height).astype(np.uint8)[:, None].repeat(18, axis=1)
    bar = cv2.applyColorMap(ramp, cv2.COLORMAP_VIRIDIS)
    panel = np.full((height, 90, 3), 255, np.uint8)
    panel[:, 6:24] = bar
    for fraction in (0.0, 0.5, 1.0):
        y = int((1 - fraction) * (height - 12)) + 8
        _text(panel, f"{fraction * values_max:.2g} px", (28, y), 0.4)
    return panel


def uncertainty_figure(cal: Calibration) -> np.ndarray:
    """(H, W, 3) uint8 BGR: the aligned projection std (viridis, clipped at 4 x the trust threshold),
    its contour at the threshold, and the trusted edge."""
    scale = _frame_scale(cal)
    w, h = (int(round(s * scale)) for s in cal.image_size)
    quality = cal.quality or {}
    layout = quality.get("projection_std_aligned_px")
    if not layout:
        blank = np.full((h, w, 3), 255, np.uint8)
        _text(blank, "no uncertainty map in this calibration", (10, h // 2))
        return _with_caption(blank, "projection uncertainty: unknown")
    values = np.array([[np.nan if v is None else v for v in row] for row in layout["values"]], dtype=float)
    threshold = quality["trusted"]["threshold_px"]
    top = 4 * threshold
    # Cell centres to the figure's pixels: resize the grid (each value covers one step x step cell).
    step = layout["step_px"]
    grid_w, grid_h = values.shape[1] * step * scale, values.shape[0] * step * scale
    norm = np.clip(np.nan_to_num(values, nan=top) / top, 0, 1)
    cells = cv2.resize((norm * 255).astype(np.uint8), (max(1, int(round(grid_w))), max(1, int(round(grid_h)))),
                       interpolation=cv2.INTER_LINEAR)
    image = np.full((h, w, 3), 255, np.uint8)
    coloured = cv2.applyColorMap(cells, cv2.COLORMAP_VIRIDIS)
    image[:min(h, coloured.shape[0]), :min(w, coloured.shape[1])] = coloured[:h, :w]
    folded = cv2.resize((~np.isfinite(values)).astype(np.uint8), (image.shape[1], image.shape[0]),
                        interpolation=cv2.INTER_NEAREST).astype(bool)
    image[folded] = (90, 90, 90)
    level = np.uint8(round(255 * threshold / top))
    above = (cv2.resize((norm * 255).astype(np.uint8), (w, h), interpolation=cv2.INTER_LINEAR) > level).astype(np.uint8)
    contours, _ = cv2.findContours(above, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    cv2.drawContours(image, contours, -1, (255, 255, 255), 1, cv2.LINE_AA)
    _trusted_outline(cal, image, scale)
    figure = np.hstack([image, _colour_bar(top, h)])
    return _with_caption(figure, f"projection std after re-aligning the rotation (white: {threshold:g} px; "
                                 "grey: the lens folds; green: trusted)")


def _magnification(wanted: float) -> float:
    """The largest of 1, 2, 5 x 10^k at most `wanted` (and at least 1): a factor easy to read."""
    if wanted <= 1:
        return 1.0
    power = 10 ** math.floor(math.log10(wanted))
    return float(max(m * power for m in (1, 2, 5) if m * power <= wanted))


def residual_figure(cal: Calibration, view_index: int, photo: np.ndarray | None = None) -> np.ndarray:
    """(H, W, 3) uint8 BGR: one view's residual vectors (observed minus projected), magnified, over
    its photo (grey, as displayed) when given."""
    view = cal.views[view_index]
    scale = _frame_scale(cal)
    w, h = (int(round(s * scale)) for s in cal.image_size)
    if photo is not None and photo.shape[1::-1] == tuple(cal.image_size):
        grey = photo if photo.ndim == 2 else cv2.cvtColor(photo[..., :3], cv2.COLOR_BGR2GRAY)
        if grey.dtype != np.uint8:
            grey = cv2.normalize(grey, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
        base = cv2.cvtColor(cv2.resize(grey, (w, h), interpolation=cv2.INTER_AREA), cv2.COLOR_GRAY2BGR)
        image = (0.45 * base + 0.55 * 255).astype(np.uint8)  # faded, so the arrows read
    else:
        image = np.full((h, w, 3), 255, np.uint8)
    full = full_vector(cal.model, cal.distortion)
    ids = np.asarray(view.point_ids, dtype=int)
    projected = project(np.asarray(cal.K, float), full, np.asarray(view.rvec, float), np.asarray(view.tvec, float),
                        cal.board.object_points[ids], model=cal.model) if len(cal.board.object_points) else np.zeros((0, 2))
    residuals = np.asarray(view.residuals, dtype=float).reshape(-1, 2)
    norms = np.linalg.norm(residuals, axis=1)
    largest = float(norms.max()) if len(norms) else 0.0
    magnify = _magnification(0.05 * w / max(largest * scale, 1e-9)) if largest > 0 else 1.0
    for (x, y), (dx, dy), keep in zip(projected, residuals, view.inlier):
        start = (int(round(x * scale)), int(round(y * scale)))
        end = (int(round((x + magnify * dx) * scale)), int(round((y + magnify * dy) * scale)))
        cv2.circle(image, start, 2, OBSERVED, -1, cv2.LINE_AA)
        cv2.arrowedLine(image, start, end, RESIDUAL if keep else (0, 140, 255), 1, cv2.LINE_AA, tipLength=0.25)
    _text(image, f"arrows x{magnify:g}: observed - projected; largest {largest:.2f} px", (8, h - 10), 0.45)
    return _with_caption(image, f"{view.name}: RMS {view.rms_px:.3f} px over {int(np.sum(view.inlier))} points"
                                + (" (orange: dropped)" if not np.all(view.inlier) else ""))


def rms_bar_chart(cal: Calibration) -> np.ndarray:
    """(H, W, 3) uint8 BGR: one bar per view, the median, and the line above which a view is flagged."""
    n = max(1, len(cal.views))
    w, h, left, bottom = FIGURE_WIDTH, 260, 50, 70
    image = np.full((h, w, 3), 255, np.uint8)
    values = np.array([v.rms_px for v in cal.views]) if cal.views else np.zeros(1)
    median = float(np.median(values))
    top = max(values.max(), VIEW_RMS_FACTOR * median) * 1.1 or 1.0
    plot_h = h - bottom - 20
    width = (w - left - 10) / n

    def y_of(value):
        return int(h - bottom - value / top * plot_h)

    for i, (view, value) in enumerate(zip(cal.views, values)):
        x0 = int(left + i * width + 1)
        x1 = int(left + (i + 1) * width - 1)
        flagged = len(cal.views) >= 3 and value > VIEW_RMS_FACTOR * median
        cv2.rectangle(image, (x0, y_of(value)), (max(x0, x1), h - bottom), (60, 60, 220) if flagged else (200, 140, 60), -1)
        if n <= 40:
            label = view.name if len(view.name) <= 14 else view.name[:13] + "~"
            cv2.putText(image, label, (x0, h - bottom + 12), FONT, 0.33, INK, 1, cv2.LINE_AA)
    for value, colour, name in ((median, INK, "median"), (VIEW_RMS_FACTOR * median, (60, 60, 220), f"{VIEW_RMS_FACTOR:g} x median")):
        cv2.line(image, (left, y_of(value)), (w - 10, y_of(value)), colour, 1, cv2.LINE_AA)
        _text(image, f"{name} {value:.3f} px", (w - 190, y_of(value) - 4), 0.4, colour)
    cv2.line(image, (left, 20), (left, h - bottom), INK, 1)
    cv2.line(image, (left, h - bottom), (w - 10, h - bottom), INK, 1)
    _text(image, f"{top:.2g}", (4, 26), 0.4)
    _text(image, "0", (30, h - bottom), 0.4)
    return _with_caption(image, "per-view RMS, px (red: over the flagging line: retake or drop)")


def residual_histogram(cal: Calibration) -> np.ndarray:
    """(H, W, 3) uint8 BGR: the inlier residual norms, with the Rayleigh curve of Gaussian noise of the
    calibration's own sigma (sigma = RMS / sqrt 2) scaled to the same count."""
    norms = np.concatenate([np.linalg.norm(np.asarray(v.residuals, float).reshape(-1, 2)[np.asarray(v.inlier, bool)], axis=1)
                            for v in cal.views]) if cal.views else np.zeros(0)
    w, h, left, bottom = FIGURE_WIDTH, 260, 50, 40
    image = np.full((h, w, 3), 255, np.uint8)
    if len(norms) == 0:
        _text(image, "no residuals", (10, h // 2))
        return _with_caption(image, "residual norms")
    sigma = cal.rms_px / math.sqrt(2) if cal.rms_px > 0 else float(np.std(norms))
    edge = max(float(np.percentile(norms, 99.5)), 4 * sigma)
    bins = np.linspace(0, edge, 41)
    counts, _ = np.histogram(norms, bins)
    centres = (bins[:-1] + bins[1:]) / 2
    expected = len(norms) * (bins[1] - bins[0]) * centres / sigma**2 * np.exp(-centres**2 / (2 * sigma**2))
    top = max(counts.max(), expected.max()) * 1.1
    plot_w, plot_h = w - left - 10, h - bottom - 20
    for (a, b), count in zip(zip(bins[:-1], bins[1:]), counts):
        x0, x1 = left + int(a / edge * plot_w), left + int(b / edge * plot_w) - 1
        cv2.rectangle(image, (x0, h - bottom - int(count / top * plot_h)), (x1, h - bottom), (200, 140, 60), -1)
    curve = np.array([[left + c / edge * plot_w, h - bottom - e / top * plot_h] for c, e in zip(centres, expected)], np.int32)
    cv2.polylines(image, [curve], False, (40, 40, 200), 2, cv2.LINE_AA)
    cv2.line(image, (left, h - bottom), (w - 10, h - bottom), INK, 1)
    for value in np.linspace(0, edge, 5):
        x = left + int(value / edge * plot_w)
        _text(image, f"{value:.2g}", (x - 8, h - bottom + 16), 0.4)
    beyond = int(np.sum(norms > edge))
    note = f"; {beyond} beyond {edge:.2g} px" if beyond else ""
    return _with_caption(image, f"residual norms, px (red: Rayleigh of sigma {sigma:.3f} px per axis){note}")
