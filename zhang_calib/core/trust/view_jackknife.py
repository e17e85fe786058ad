"""How far the views agree with each other: a jackknife over views, beside the pixel-noise covariance.

The pixel-noise covariance (core/trust/uncertainty.py) assumes every corner's error is independent of
every other's. Real photos break that: a board that is not flat, corners biased by blur, a board that
moved during a photo, or a lens model too simple give each view an error of its own that its many
corners share. Such errors do not average out over a view's corners, only over views; so the views
themselves measure them: leave one view out, see how far the lens moves, and do that for each view.

**The jackknife, linearised.** At the solution the reduced gradient of every view i is
e_i = sum of J_g^T r over its points (its pose's gradient is 0), and its reduced information is
S_i = U_i - W_i V_i^-1 W_i^T (core/solve/refine.py), with S = sum S_i. Without view i, one Gauss-Newton
step moves the lens by d_i = (S - S_i)^-1 e_i: exact for a linear problem, and within 10% of real
refits here (tests/test_view_jackknife.py). The delete-one jackknife covariance is
C_J = (n - 1) / n sum d_i d_i^T. It costs one Jacobian and n small solves: nothing beside the fit.

**Against what independent noise would give.** With independent noise of variance sigma^2 the
fitted residuals have covariance sigma^2 (I - H), so e_i has covariance sigma^2 (S_i - S_i S^-1 S_i),
and the jackknife would give E_0 = (n - 1) / n sum A_i sigma^2 (S_i - S_i S^-1 S_i) A_i with
A_i = (S - S_i)^-1: about sigma^2 S^-1 when the views are alike, more when one view carries much of
the information (the jackknife is conservative there). The ratio rho_k = C_J[k, k] / E_0[k, k] is how
many times more the views disagree on parameter k than their pixel noise explains, free of that
conservatism; the views' standard deviation of k is the pixel-noise one times sqrt(rho_k).

**The larger, where they differ.** A jackknife over n views is itself uncertain: under independent
noise rho_k is about chi^2_nu / nu with nu the effective number of views (Satterthwaite,
(sum v_i)^2 / sum v_i^2 over the views' shares v_i of E_0[k, k]). Two tests ask whether the views
disagree more than that: all parameters at once (tr(E_0^-1 C_J) / p, whose degrees of freedom come
the same way from the views' whitened shares), at level ALPHA, and each parameter on its own, at
ALPHA / p. When the first fires, every parameter whose rho_k exceeds 1 takes the views' std; otherwise
only those whose own test fires do, and the pixel-noise std stands for the rest. So clean data keep
their std (widened by chance in about 2 ALPHA of calibrations), and errors the views share widen it
to what the views show. The reported covariance is D Sigma D, D = diag(1 or sqrt(rho_k)): each
parameter's std the larger of the two, their correlations the pixel-noise model's. With fewer than
MIN_VIEWS views, or a view without which the lens is not determined, there is no jackknife: the
pixel-noise covariance stands, and the result says so.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..solve.refine import Parametrisation, RefineResult, normal_blocks
from ..lens.camera_model import StackedPoints

#: Fewer views than this leave too few to tell their disagreement from chance.
MIN_VIEWS = 6
#: The chance that the std are widened on data whose errors are independent: ALPHA for the test over
#: all parameters at once, and ALPHA shared among the parameters' own tests (ALPHA / p each).
ALPHA = 0.01
#: Below this reciprocal condition number of the scaled S - S_i, view i is essential: without it the
#: lens is not determined, and the linearised step says nothing.
ESSENTIAL_RCOND = 1e-10


@dataclass
class ViewSpread:
    """The jackknife over views of one fit, in the free parameters' order (Parametrisation.names).

    Attributes:
        names: the free parameters.
        ratio: (p,) rho_k, the views' variance over what independent noise would give them.
        limit: (p,) the ratio above which parameter k is widened (the 1 - ALPHA quantile).
        widened: (p,) bool, the parameters whose std is the views'.
        views: how many views the jackknife left out in turn.
        overall, overall_limit: the views' disagreement over all parameters at once, tr(E_0^-1 C_J) / p,
            and the ratio above which every parameter takes the views' std where it is the larger.
        jackknife, expected: (p, p) C_J, and E_0, what independent noise would make of it.
        reason: why there is no jackknife ("" when there is one).
    """

    names: list[str]
    ratio: np.ndarray = field(default_factory=lambda: np.zeros(0))
    limit: np.ndarray = field(default_factory=lambda: np.zeros(0))
    widened: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    views: int = 0
    reason: str = ""
    overall: float = 0.0
    overall_limit: float = 0.0
    jackknife: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    expected: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))

    @property
    def scale(self) -> np.ndarray:
        """(p,) the factor on each free parameter's pixel-noise std: sqrt(rho_k) where widened, else 1."""
        if not len(self.ratio):
            return np.ones(len(self.names))
        return np.where(self.widened, np.sqrt(np.maximum(self.ratio, 1.0)), 1.0)


def normal_quantile(alpha: float) -> float:
    """z with P(Z > z) = alpha for a standard normal Z, 0 < alpha < 0.5: bisection on erfc(z / sqrt 2) / 2,
    which falls with z (statistics.NormalDist would cost its import on every run)."""
    low, high = 0.0, 40.0
    for _ in range(60):
        middle = 0.5 * (low + high)
        if 0.5 * math.erfc(middle / math.sqrt(2.0)) > alpha:
            low = middle
        else:
            high = middle
    return 0.5 * (low + high)


def chi2_ratio_quantile(nu, alpha: float = ALPHA) -> np.ndarray:
    """The upper `alpha` quantile of chi^2_nu / nu (Wilson and Hilferty 1931: (chi^2_nu / nu)^(1/3) is
    nearly normal with mean 1 - 2 / (9 nu) and variance 2 / (9 nu))."""
    z = normal_quantile(alpha)
    nu = np.asarray(nu, float)
    a = 2.0 / (9.0 * nu)
    return (1.0 - a + z * np.sqrt(a)) ** 3


def jackknife(result: RefineResult, param: Parametrisation, pts: StackedPoints, weights: np.ndarray,
              sigma2: float) -> ViewSpread:
    """The linearised delete-one-view jackknife of the free global parameters (module docstring).

    Args:
        result: the refinement at its solution; param: the free parameters.
        pts: the stacked points; weights: (S,) per-slot weights (0 for padding and dropped points).
        sigma2: the pixel-noise variance per coordinate the covariance uses.
    """
    names = list(param.names)
    n = pts.n_views
    if n < MIN_VIEWS:
        return ViewSpread(names, reason=f"{n} views are too few to compare (at least {MIN_VIEWS})")
    if not names:
        return ViewSpread(names, reason="no free lens parameter")
    sqrt_w = np.sqrt(pts.valid * weights)
    known = result.linearised  # the refinement's own blocks at its solution, if of these points and weights
    if known is not None and known[0] is pts and known[1] is param and np.array_equal(known[2], sqrt_w):
        U, e, W, V, _ = known[3]
    else:
        U, e, W, V, _ = normal_blocks(result.g, result.poses, pts, param, sqrt_w)
    # e_i is the gradient of J^T r with r = projected - observed; the sign does not matter below.
    Y = np.transpose(np.linalg.solve(V, np.transpose(W, (0, 2, 1))), (0, 2, 1))  # W_i V_i^-1
    S_i = U - Y @ np.transpose(W, (0, 2, 1))
    S = S_i.sum(axis=0)
    d = np.sqrt(np.maximum(np.diag(S), 1e-300))
    without = (S[None] - S_i) / np.outer(d, d)  # scaled S - S_i, (n, p, p)
    eigen = np.linalg.eigvalsh(without)
    if np.any(eigen[:, 0] <= ESSENTIAL_RCOND * eigen[:, -1]):
        return ViewSpread(names, reason="some view is essential: without it the lens is not determined")
    A = np.linalg.inv(without) / np.outer(d, d)  # (S - S_i)^-1
    steps = np.einsum("nij,nj->ni", A, e)
    C_J = (n - 1) / n * steps.T @ steps
    S_inv = np.linalg.inv(S)
    Q = S_i - S_i @ S_inv @ S_i  # the covariance of e_i / sigma^2 under independent noise
    shares = (n - 1) / n * sigma2 * A @ Q @ A  # (n, p, p): each view's share of E_0
    E0 = shares.sum(axis=0)
    own = np.diagonal(shares, axis1=1, axis2=2)  # (n, p)
    ratio = np.diag(C_J) / np.maximum(np.diag(E0), 1e-300)
    nu = np.diag(E0) ** 2 / np.maximum((own ** 2).sum(axis=0), 1e-300)
    limit = chi2_ratio_quantile(nu, ALPHA / len(names))
    # All parameters at once: the views' disagreement in E_0's whitened frame, tr(E_0^-1 C_J) / p.
    try:
        E0_inv = np.linalg.inv(E0)
    except np.linalg.LinAlgError:  # pixel noise would leave some direction with no spread at all
        return ViewSpread(names, reason="the views cannot be compared: some direction of the lens does not vary")
    overall = float(np.trace(E0_inv @ C_J)) / len(names)
    whitened = E0_inv @ shares  # (n, p, p): tr((E_0^-1 share_i)^2) is view i's weight in the sum
    nu_all = len(names) ** 2 / max(float(np.einsum("nij,nji->", whitened, whitened)), 1e-300)
    overall_limit = float(chi2_ratio_quantile(nu_all))
    widened = ratio > limit
    if overall > overall_limit:
        widened = ratio > 1.0
    return ViewSpread(names, ratio, limit, widened, n, overall=overall, overall_limit=overall_limit,
                      jackknife=C_J, expected=E0)


def widen(covariance_free: np.ndarray, spread: ViewSpread) -> np.ndarray:
    """D C D: the free parameters' covariance with each widened parameter's std taken from the views."""
    scale = spread.scale
    return covariance_free * np.outer(scale, scale)


def _global_names(name: str) -> list[str]:
    """The global parameters (GLOBAL_NAMES) a free parameter moves: 'fx=fy' (fixed aspect) moves both."""
    return name.split("=")


def times_phrase(times: dict[str, float], widened: list[str], most: int = 3) -> str:
    """'cx 2.1 times, cy 1.8, fx 1.5': the widened parameters, the most widened first."""
    ranked = sorted(widened, key=lambda name: -times[name])[:most]
    return ", ".join(f"{name} {times[name]:.1f}" + (" times" if i == 0 else "") for i, name in enumerate(ranked))


#: What makes views disagree more than their pixel noise: said wherever the wider std is reported.
LIKELY_CAUSES = ("a board that is not flat, corners biased by blur or glare, a board that moved during a photo, "
                 "a focus or zoom that changed between photos, or a lens model too simple for the lens")


def warnings(spread: ViewSpread) -> list[str]:
    """The sentence that says which std were widened, by how much, and why that happens."""
    if not spread.widened.any():
        return []
    block = agreement(spread, {}, {})
    return [f"the photos disagree with each other more than their pixel noise explains "
            f"({times_phrase(block['times'], block['widened'])}): the standard deviations, and the trusted region and "
            f"advice built on them, come from how far the photos disagree. Likely causes: {LIKELY_CAUSES}"]


def agreement(spread: ViewSpread | None, noise_std: dict[str, float], std: dict[str, float]) -> dict:
    """The quality object's `view_agreement` (docs/formats.md): which std the result reports, and both.

    Returns:
        {"views": how many were compared, "note": why they were not ("" when they were),
        "reported": "views" when some std is the views', else "pixel noise", "widened": [names],
        "times": {name: sqrt(rho)}, "limit_times": {name: the sqrt(rho) above which it is widened},
        "std_pixel_noise": {name: std}, "std_views": {name: std}}, in global parameter names.
    """
    if spread is None or not len(spread.ratio):
        return {"views": 0, "note": "" if spread is None else spread.reason, "reported": "pixel noise",
                "widened": [], "times": {}, "limit_times": {}, "std_pixel_noise": dict(noise_std), "std_views": {}}
    times, limits, widened = {}, {}, []
    for k, name in enumerate(spread.names):
        for g in _global_names(name):
            times[g] = float(np.sqrt(spread.ratio[k]))
            limits[g] = float(np.sqrt(spread.limit[k]))
            if spread.widened[k]:
                widened.append(g)
    return {"views": spread.views, "note": "", "reported": "views" if widened else "pixel noise",
            "widened": widened, "times": times, "limit_times": limits, "std_pixel_noise": dict(noise_std),
            "std_views": {g: noise_std[g] * times[g] for g in times if g in noise_std}}
