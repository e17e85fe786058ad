"""How to calibrate: the one options type, with every default beside its definition.

The command line (`cli/calibrate.py: options_from_args`) and the Blender panel
(`blender/settings_bridge.py: calibration_options`) both build a `CalibrationOptions` and nothing
else; neither keeps defaults or rules of its own. "Off" is None here, whatever the panel shows.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from typing import Any

from .lens.distortion import ANAMORPHIC, family, model_names
from .errors import InputError

INTRINSIC_NAMES = ("fx", "fy", "skew", "cx", "cy")
#: The model name that lets the photos choose (core/trust/model_choice.py).
AUTO = "auto"
#: A candidate named "<model>+warp" is that model with the board's bow free (`board_warp`).
WARP_SUFFIX = "+warp"
#: The models `auto` chooses from, simplest first.
AUTO_CANDIDATES = ("none", "radial2", "radial3", "brown", "brown4", "brown" + WARP_SUFFIX)


def candidate_model(candidate: str) -> tuple[str, bool]:
    """(model name, board warp) of an `auto` candidate: "brown+warp" is ("brown", True)."""
    if candidate.endswith(WARP_SUFFIX):
        return candidate[:-len(WARP_SUFFIX)], True
    return candidate, False
ROBUST_LOSSES = ("huber", "cauchy")
#: With a robust loss and no threshold of the user's, points beyond this many sigma are dropped.
DEFAULT_OUTLIER_SIGMA = 4.0
#: How many of a clip's frames are calibrated on, at most (detect/frame_choice.py chooses them).
DEFAULT_MAX_FRAMES = 60
#: A pixel whose rotation-aligned projection std exceeds this is not trusted (docs/theory.md says why 1).
TRUST_THRESHOLD_PX = 1.0
#: Where a lossy lens conversion is fitted (exchange/fidelity.py): over the region the board covered,
#: or over the whole frame. Here, not in fidelity.py, so `export`'s parser does not load scipy.
FIT_OVER = ("trusted", "frame")


@dataclass
class CalibrationOptions:
    """How to calibrate.

    Attributes:
        model: distortion model, one of distortion.MODELS, or "auto": the simplest model the photos
            support, chosen by cross-validation over views (core/trust/model_choice.py).
        free_skew: estimate the skew (Blender cameras cannot show it); fixed at 0 otherwise.
        fix_aspect: fx = fy.
        fix_principal_point: hold (cx, cy) at the image centre ((W-1)/2, (H-1)/2).
        fixed: {name: value} for any parameter held at a value (fx, fy, skew, cx, cy, or a coefficient
            of the model, e.g. {"k3": 0.0}).
        robust: None, "huber" or "cauchy": a robust loss on each point's error norm.
        robust_scale_px: where the robust loss bends, pixels; None takes 2 sigma, sigma estimated from the
            median error of a plain fit.
        outlier_sigma: drop points whose error exceeds this many sigma and refit, until none is dropped;
            None means DEFAULT_OUTLIER_SIGMA with a robust loss and no rejection without one
            (`rejection_sigma`).
        alternations: rounds of distortion estimate / pose refinement after the closed form (Zhang's
            technical report, section 3.3). 0 by default: the full refinement that follows reaches
            the same result from the linear estimate, in at most one iteration more
            (bench/alternation.py), and each round costs four evaluations of every point's Jacobian.
        trust_px: the aligned projection std above which a pixel is not trusted (core/trust/quality.py).
        grid: the views are a lens grid, straight-on shots of a chart filling the frame (core/solve/grid.py):
            the focal length is `focal_px`, or measured from a tilted shot among them.
        focal_px: the focal length fy in pixels (fx too, for a spherical lens) where known from outside the
            photos: only with `grid`.
        focal_source: where `focal_px` came from, in words ("--focal-mm 35 with --sensor-mm 36", "EXIF"),
            for the record and the report.
        board_warp: estimate the board's bow along each axis with the lens (core/solve/board_warp.py),
            reported in mm with its uncertainty; otherwise the board is taken to be flat and a bow that
            matters is only warned about.
        weigh_points: weigh each point by the precision detection estimated for it, where every view
            has one (core/solve/point_weights.py); False weighs every point alike.
    """

    model: str = AUTO
    free_skew: bool = False
    fix_aspect: bool = False
    fix_principal_point: bool = False
    fixed: dict[str, float] = field(default_factory=dict)
    robust: str | None = None
    robust_scale_px: float | None = None
    outlier_sigma: float | None = None
    alternations: int = 0
    trust_px: float = TRUST_THRESHOLD_PX
    grid: bool = False
    focal_px: float | None = None
    focal_source: str | None = None
    weigh_points: bool = True
    board_warp: bool = False

    @property
    def rejection_sigma(self) -> float | None:
        """The outlier threshold in sigma that applies, or None for no rejection."""
        if self.outlier_sigma is not None:
            return self.outlier_sigma
        return DEFAULT_OUTLIER_SIGMA if self.robust else None

    def check(self) -> None:
        """Raise an InputError naming the first option that makes no sense, or return None."""
        if self.model == AUTO:  # a coefficient is fixed in each candidate that has it
            names = tuple(dict.fromkeys(n for model in AUTO_CANDIDATES for n in model_names(candidate_model(model)[0])))
        else:
            names = model_names(self.model)
        allowed = set(INTRINSIC_NAMES) | set(names)
        unknown = set(self.fixed) - allowed
        if unknown:
            raise InputError(
                f"cannot fix {', '.join(sorted(unknown))}: model {self.model!r} has "
                f"{', '.join(INTRINSIC_NAMES + names)}"
            )
        for name, value in self.fixed.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise InputError(f"the value fixed for {name} must be a finite number, not {value!r}")
            if name in ("fx", "fy") and not value > 0:
                raise InputError(f"a focal length is a positive number of pixels: cannot fix {name}={value:g}")
        if "skew" in self.fixed and self.free_skew:
            raise InputError("the skew cannot be both free (--free-skew) and fixed at a value")
        if self.fix_aspect and ({"fx", "fy"} & set(self.fixed)):
            raise InputError("with a fixed aspect (fx = fy), fix neither fx nor fy on its own")
        if self.fix_principal_point and ({"cx", "cy"} & set(self.fixed)):
            raise InputError("--fix-principal-point holds cx, cy at the image centre; do not also fix them")
        if self.model != AUTO and family(self.model) == ANAMORPHIC:
            self._check_anamorphic()
        if self.robust is not None and self.robust not in ROBUST_LOSSES:
            raise InputError(f"unknown robust loss {self.robust!r}; choose {' or '.join(ROBUST_LOSSES)}")
        if self.robust_scale_px is not None and not self.robust_scale_px > 0:
            raise InputError("the robust scale must be a positive number of pixels")
        if self.outlier_sigma is not None and not self.outlier_sigma > 1.0:
            raise InputError("outlier rejection needs a threshold above 1 sigma (3 to 5 is usual)")
        if isinstance(self.trust_px, bool) or not isinstance(self.trust_px, (int, float)) or not self.trust_px > 0 \
                or not math.isfinite(self.trust_px):
            raise InputError(f"the trust threshold must be a positive number of pixels, not {self.trust_px!r}")
        if self.focal_px is not None:
            if not self.grid:
                raise InputError("a focal length from outside the photos goes with --grid; for boards, hold it with "
                                 "--fix fx=F --fix fy=F")
            if isinstance(self.focal_px, bool) or not isinstance(self.focal_px, (int, float)) \
                    or not math.isfinite(self.focal_px) or not self.focal_px > 0:
                raise InputError(f"the focal length must be a positive number of pixels, not {self.focal_px!r}")
            if {"fx", "fy"} & set(self.fixed):
                raise InputError("give the focal length once: --focal-px (or --focal-mm) or --fix fx/fy, not both")
        if self.grid and self.free_skew:
            raise InputError("a lens grid holds the skew at 0: straight-on shots cannot tell it")
        if not isinstance(self.board_warp, bool):
            raise InputError(f"board_warp must be true or false, not {self.board_warp!r}")
        if not isinstance(self.weigh_points, bool):
            raise InputError(f"weigh_points must be true or false, not {self.weigh_points!r}")
        if isinstance(self.alternations, bool) or not isinstance(self.alternations, int) or self.alternations < 0:
            raise InputError(f"alternations must be a whole number, 0 or more, not {self.alternations!r}")

    def _check_anamorphic(self) -> None:
        """An anamorphic lens's fx is fy / squeeze (core/lens/anamorphic.py): fix those, not fx."""
        if "fx" in self.fixed:
            raise InputError(f"model {self.model!r} has fx = fy / squeeze: fix fy and squeeze, not fx")
        if self.fix_aspect:
            raise InputError(f"model {self.model!r} holds the squeeze as the pixel aspect fy / fx: fix squeeze=1 "
                             "for a spherical lens rather than --fix-aspect (or use a spherical model)")
        if self.free_skew:
            raise InputError(f"model {self.model!r} has no skew (3DE's anamorphic lenses have none)")
        for name in ("squeeze", "rescale"):
            if name in self.fixed and not self.fixed[name] > 0:
                raise InputError(f"the {name} is a positive number: cannot fix {name}={self.fixed[name]:g}")
        if "rescale" in model_names(self.model) and "rescale" not in self.fixed:
            raise InputError(f"model {self.model!r} needs the squeeze the plate was desqueezed by: give it with "
                             "--fix rescale=2 (the lens's own squeeze); a board shows it only through the lens "
                             "rotation, barely")

    def to_json(self) -> dict[str, Any]:
        """The options as a calibration file records them."""
        return asdict(self)

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> "CalibrationOptions":
        """Read `to_json()` back; unknown keys (e.g. an imported file's notes) are left out."""
        known = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in data.items() if k in known})


#: The defaults, for the command line's help and the panel's properties to read.
DEFAULTS = CalibrationOptions()


def parse_fixed(items) -> dict[str, float]:
    """{name: value} from "k3=0, p1=0" or ["k3=0", "p1=0"]: how the CLI and the panel fix parameters.

    Raises:
        InputError: an item that is not NAME=VALUE with a number, or one name given twice.
    """
    if isinstance(items, str):
        items = items.replace(";", ",").split(",")
    fixed: dict[str, float] = {}
    for item in items:
        if not item.strip():
            continue
        name, sep, value = item.partition("=")
        name = name.strip()
        try:
            if not sep or not name:
                raise ValueError
            number = float(value)
        except ValueError:
            raise InputError(f"fix parameters as NAME=VALUE, e.g. k3=0; got {item.strip()!r}") from None
        if name in fixed:
            raise InputError(f"{name} is fixed twice ({name}={fixed[name]:g} and {name}={number:g}); give it once")
        fixed[name] = number
    return fixed
