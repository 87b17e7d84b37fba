"""Which points enter the critical fit, by a stated rule: points whose mean is not an honest <gamma_ms> are left out.

Y = 1/<gamma_ms> of a point is the sample mean of its runs, or, with censored runs, the exponential
maximum-likelihood mean sum(values)/completed (:func:`~grainshear.analysis.censored_mean`). Two things make
that number untrustworthy, and each is tested per point, after a first test of the point's size:

- ``too_few_runs``: fewer than ``min_runs`` runs (default :data:`DEFAULT_MIN_RUNS` = 8). The fit weighs a
  point by 1/e_Y^2 with e_Y estimated from its own runs; from n runs that weight scatters about its true
  value like (n - 1)/chi^2_(n-1), whose mean is infinite for n <= 3 and (n - 1)/(n - 3) times the true
  weight above (3 at n = 4, 1.4 at n = 8), before the heavy tail of P(gamma_ms) adds to it. So a point of
  2-4 runs is not yet a measurement, and a size made of such points would count as a size in the window
  choice (measured on the large study: 3 runs at L = 40 turned its verdict). 8 is the fewest runs per
  point at which the fit's coverage was measured (benchmarks/fit_calibration.py, case ``few_runs``: the
  95 % intervals covered the truth in 96 % of draws) and the fewest the planner designs
  (:mod:`grainshear.study.planner.search`). From runs, or from a point table with an ``n`` column.

- ``non_exponential``: the point's mean leans on the exponential model, and its runs reject that model.
  The exponential form P(gamma_ms) ~ exp(-gamma_ms/<gamma_ms>) of Sec. III A enters the mean only through
  its censored runs: the MLE sum(values)/completed is n/completed times the model-free Kaplan-Meier mean
  of min(gamma_ms, cap) (both sum(values)/..., so they differ by (n - completed)/completed of the mean).
  A point is tested only when that difference exceeds the mean's standard error; it is left out when the
  parametric-bootstrap Kolmogorov-Smirnov test of :func:`~grainshear.analysis.exponential_fit` then gives
  p below ``ks_alpha``. A point without censored runs has the sample mean and its standard error, which
  need no model of P(gamma_ms), and is never left out for its shape. (Measured: with 450-900 runs per
  point, every point of the medium 2D study rejects the exponential, over-dispersed at L = 7 and
  under-dispersed at L = 14, coefficient of variation 1.07-1.31 and 0.70-0.83; a rule testing every point
  left one point of 27 to fit.) Needs the runs.
- ``censored_dominated``: the censored runs carry more than ``censored_share`` of the total strain
  sum(values) (the strain at which they were cut off), so that the mean is mostly the model's extrapolation
  beyond the cap: one run at gamma = 3 among 20 can triple the estimate. From runs, or from a point table
  with ``n_censored``, ``n_completed``, ``mean`` and ``km_tau`` (the cap) columns.

Dimensionless throughout (L in D).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..errors import ParameterError
from .censored import exponential_fit

__all__ = [
    "DEFAULT_CENSORED_SHARE",
    "DEFAULT_KS_ALPHA",
    "DEFAULT_MIN_RUNS",
    "check_min_runs",
    "select_points",
]

#: fewest runs a point needs to enter the fit (see the module's text: the weight of a point estimated from
#: fewer runs scatters too much, and 8 is the fewest at which the fit's coverage was measured)
DEFAULT_MIN_RUNS = 8

#: p-value below which a point's runs reject the exponential form. With ~100 points a few true exponentials
#: fall below 0.01 by chance (1 in 100), which costs them nothing but their weight; the points the issue
#: found (p < 0.005) are caught
DEFAULT_KS_ALPHA = 0.01
#: largest share of a point's total strain that its censored runs may carry
DEFAULT_CENSORED_SHARE = 0.5
#: Monte Carlo samples of each point's KS p-value (resolution 1/(n_mc + 1), well below DEFAULT_KS_ALPHA)
KS_N_MC = 400


def selection_rule(ks_alpha: float | None, censored_share: float | None, min_runs: int | None = None) -> str:
    """The rule in words, as the fit's output states it."""
    parts = []
    if min_runs is not None and min_runs > 1:
        parts.append(
            f"a point of fewer than {min_runs} runs (its error bar is not yet a measurement) is left out"
        )
    if ks_alpha is not None:
        parts.append(
            f"a point whose mean leans on the exponential P(gamma_ms) (its censored runs move the MLE from the "
            f"Kaplan-Meier mean by more than its error) and whose runs reject it (KS test with the mean "
            f"re-fitted, parametric bootstrap, p < {ks_alpha:g}) is left out"
        )
    if censored_share is not None:
        parts.append(
            f"a point whose censored runs carry more than {censored_share:.0%} of its total strain (its "
            "exponential-MLE mean is then mostly extrapolation beyond the cap) is left out"
        )
    return "; ".join(parts) if parts else "every point is used"


def _leans_on_the_model(t: np.ndarray, c: np.ndarray) -> bool:
    """Whether the exponential MLE of these runs differs from their Kaplan-Meier mean by more than its error.

    Both are sum(t) over a count: the MLE over the completed runs d, the Kaplan-Meier mean of min(t, cap)
    (censored at the cap, the largest value) over all n, so they differ by sum(t) (n - d) / (n d); the MLE's
    standard error is its value over sqrt(d).
    """
    n, d = t.size, int(np.count_nonzero(~c))
    if d < 2 or n < 5 or d == n:
        return False
    return (n - d) / n > 1.0 / np.sqrt(d)


def check_min_runs(min_runs) -> int | None:
    """``min_runs`` as an int >= 1 (or None); a ParameterError names it otherwise (bool, float, str refused)."""
    if min_runs is None:
        return None
    if isinstance(min_runs, bool) or not isinstance(min_runs, (int, np.integer)) or min_runs < 1:
        raise ParameterError(f"min_runs must be an integer >= 1 or None (got {min_runs!r})")
    return int(min_runs)


def _check(ks_alpha, censored_share, min_runs=None) -> None:
    check_min_runs(min_runs)
    if ks_alpha is not None and not (0.0 < float(ks_alpha) < 1.0):
        raise ParameterError(f"ks_alpha must be in (0, 1) or None (got {ks_alpha})")
    if censored_share is not None and not (0.0 < float(censored_share) <= 1.0):
        raise ParameterError(f"censored_share must be in (0, 1] or None (got {censored_share})")


def select_points(
    points: pd.DataFrame,
    runs: pd.DataFrame | None = None,
    *,
    ks_alpha: float | None = DEFAULT_KS_ALPHA,
    censored_share: float | None = DEFAULT_CENSORED_SHARE,
    min_runs: int | None = DEFAULT_MIN_RUNS,
    seed: int = 0,
) -> tuple[np.ndarray, list[dict]]:
    """Test each point; return which to keep and why the others were left out.

    Parameters
    ----------
    points : pandas.DataFrame
        The point table (:func:`~grainshear.analysis.load_points`), columns sigma, L and, for the censoring
        test without runs, n_censored, n_completed, mean, km_tau.
    runs : pandas.DataFrame, optional
        The cleaned runs (columns L, sigma, value, censored), as :func:`load_points` returns them.
    ks_alpha : float or None
        Significance of the exponential test (None: no test).
    censored_share : float or None
        Largest share of the total strain carried by censored runs (None: no test).
    min_runs : int or None
        Fewest runs a point needs (None: no test); counted from ``runs``, or from the points' ``n`` column.
    seed : int
        Seed of the KS Monte Carlo (point j uses ``seed + j``).

    Returns
    -------
    keep : (n_points,) bool ndarray, in the order of ``points``
    excluded : list of dict
        One per point left out: ``sigma``, ``L``, ``reason`` (``"too_few_runs"``,
        ``"non_exponential"`` or ``"censored_dominated"``), ``detail`` (the number behind it).
    """
    _check(ks_alpha, censored_share, min_runs)
    n = len(points)
    keep = np.ones(n, dtype=bool)
    excluded: list[dict] = []
    groups = {} if runs is None else {k: g for k, g in runs.groupby(["sigma", "L"], sort=False)}  # noqa: C416
    cols = set(points.columns)
    for j, row in enumerate(points.itertuples(index=False)):
        sigma, L = float(row.sigma), int(row.L)
        grp = groups.get((sigma, L))
        reason = detail = None
        share = np.nan
        if grp is not None:
            t = grp["value"].to_numpy(dtype=float)
            c = grp["censored"].to_numpy(dtype=bool)
            total = t.sum()
            share = float(t[c].sum() / total) if total > 0 else 0.0
        elif {"n_censored", "n_completed", "mean", "km_tau"} <= cols:
            nc, nd = float(row.n_censored), float(row.n_completed)
            mean, tau = float(row.mean), float(row.km_tau)
            if nc > 0 and nd > 0 and mean > 0:
                share = nc * tau / (mean * nd)
            elif nc == 0:
                share = 0.0
        n_runs = len(grp) if grp is not None else (int(row.n) if "n" in cols else None)
        if min_runs is not None and n_runs is not None and n_runs < min_runs:
            reason, detail = "too_few_runs", f"{n_runs} run(s), fewer than {int(min_runs)}"
        elif censored_share is not None and np.isfinite(share) and share > censored_share:
            reason, detail = "censored_dominated", f"censored runs carry {share:.0%} of the total strain"
        elif ks_alpha is not None and grp is not None and _leans_on_the_model(t, c):
            fit = exponential_fit(np.maximum(t, 0.0), c, bins=10, n_mc=KS_N_MC, seed=seed + j)
            if fit.ks_pvalue < ks_alpha:
                reason = "non_exponential"
                detail = f"KS p = {fit.ks_pvalue:.3g} against the exponential of mean {fit.mean:.3g}"
        if reason is not None:
            keep[j] = False
            excluded.append({"sigma": sigma, "L": L, "reason": reason, "detail": detail})
    return keep, excluded
