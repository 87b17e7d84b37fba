"""The window scan of the critical fit: each window from several starts, how its fits are ranked, what the
data lack, the L_min drift and the paper's scatter. Internal to :mod:`.critical`; dimensionless (L in D).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from ..errors import ParameterError
from .window_fit import MIN_POINTS, N_PARAMS, PARAM_NAMES, FitData, WindowFit, fit_window

__all__ = [
    "data_needed",
    "fit_window_multi",
    "is_clean",
    "is_one_sided",
    "lmin_drift_table",
    "rank_fit",
    "union_interval",
    "weighted_sd",
]


def weighted_sd(values, errors) -> float:
    """Scatter of window results: their standard deviation about the mean, each weighted by 1/error^2.

    A plain range would be set by the window with the fewest points, where nu is barely constrained (LM
    errors of 1-3 against 0.1-0.3 in the large windows); weighting reads the scatter as one reads Fig. 8.
    """
    v, e = np.asarray(values, dtype=float), np.asarray(errors, dtype=float)
    if v.size < 2:
        return 0.0
    w = np.where(e > 0, 1.0 / np.maximum(e, 1e-300) ** 2, 0.0)
    if not w.sum() > 0:
        return float(np.std(v))
    m = np.sum(w * v) / w.sum()
    return float(np.sqrt(np.sum(w * (v - m) ** 2) / w.sum()))


def is_one_sided(d: FitData, w: WindowFit) -> bool:
    sig = d.sigma[w.sel]
    return not (np.any(sig < w.lm.x[0]) and np.any(sig > w.lm.x[0]))


def is_clean(d: FitData, w: WindowFit) -> bool:
    """A window fit one can quote: fitted, interior, settled and with points on both sides of its Sigma_c."""
    return w.status == "ok" and not w.lm.at_bound and w.settled and not is_one_sided(d, w)


def rank_fit(d: FitData, w: WindowFit) -> tuple:
    if w.status != "ok":
        return (1, 1, 1, 1, math.inf)
    return (0, bool(w.lm.at_bound), is_one_sided(d, w), not w.settled, w.lm.chi2 / max(w.lm.n - N_PARAMS, 1))


def fit_window_multi(d: FitData, X: float, Lm: float, starts, bnds, max_iter: int) -> WindowFit:
    """The window fitted from each start in turn until one gives a fit inside the box; else the best of them.

    (A window that cycles or is one-sided is a property of the data about that Sigma_c, which another start
    rarely changes; a fit at a bound or a failed one often is the start's.)"""
    best: WindowFit | None = None
    for name, st in starts:
        w = fit_window(d, X, Lm, st, bnds, max_iter)
        w.start = name
        if w.status == "ok" and not w.lm.at_bound:
            if best is None or rank_fit(d, w) < rank_fit(d, best):
                best = w
            return best
        if best is None or rank_fit(d, w) < rank_fit(d, best):
            best = w
    if best is None:
        raise ParameterError("no start values to fit from")
    return best


def data_needed(d: FitData, sigma_c: float, X: float, L_min: float) -> str:
    """What the data lack for a window X < X about sigma_c, in words."""
    lo, hi = sigma_c * (1 - X), sigma_c * (1 + X)
    inside = d.valid & (np.abs(d.sigma - sigma_c) < X * sigma_c) & (L_min <= d.L)
    below = int(np.sum(inside & (d.sigma < sigma_c)))
    above = int(np.sum(inside & (d.sigma > sigma_c)))
    n_sig = np.unique(d.sigma[inside]).size
    n_L = max(np.unique(d.L[d.valid & (L_min <= d.L)]).size, 1)
    need_sig = math.ceil(MIN_POINTS / n_L)
    text = (
        f"about Sigma_c = {sigma_c:.4g} the window X < {X:g} spans {lo:.4g} < Sigma < {hi:.4g}, where the "
        f"usable data hold {int(inside.sum())} point(s) at {n_sig} distinct Sigma ({below} below Sigma_c, "
        f"{above} above); "
    )
    if inside.sum() < MIN_POINTS:
        return text + (
            f"a fit needs >= {MIN_POINTS}: measure at least {need_sig} Sigma values in that range at each of "
            f"the {n_L} sizes L >= {L_min:g} (a spacing of {2 * X * sigma_c / max(need_sig, 1):.2g} or "
            "finer), or add sizes"
        )
    return text + (
        "the fit moves Sigma_c until its window holds too few points or none on one side: measure more "
        "Sigma values on the thin side (and enough runs that the points are not censoring-dominated)"
    )


def lmin_drift_table(windows: pd.DataFrame, X: float) -> pd.DataFrame:
    cols = ["L_min", "status", "n_points", "chi2_per_dof", "settled", "at_bound"]
    for n in PARAM_NAMES:
        cols += [n, f"{n}_err"]
    w = windows[np.isclose(windows["X_max"], X)]
    return w[cols].sort_values("L_min").reset_index(drop=True)


def union_interval(a, b):
    """The union of two [low, high] intervals (None: unbounded)."""
    if b is None:
        return a.as_list()
    lo = None if (a.low is None or b.low is None) else min(a.low, b.low)
    hi = None if (a.high is None or b.high is None) else max(a.high, b.high)
    return [lo, hi]
