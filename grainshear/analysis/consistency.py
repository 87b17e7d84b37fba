"""The consistency verdict: are the data consistent with given critical values (e.g. the paper's)?

Two numbers answer it. (1) With (Sigma_c, nu, beta/nu) held at the given values and only the cubic ln g
refitted, chi^2 of the points in the window X = |Sigma - Sigma_c|/Sigma_c < X_max, L >= L_min about the
given Sigma_c (the fit's X_max and L_min), with n = points - 4 degrees of freedom: chi^2/n and its p-value.
(2) Whether the given point lies inside the data's joint 95 % region of the three values: Delta chi^2 / s <=
7.81 (the 95 % quantile of chi^2 with 3 degrees of freedom) on the fit's primary window, Delta chi^2 from the
fit's minimum and s = max(1, chi^2_min/n) as for the intervals. :func:`joint_region` gives the two-parameter
regions (the third profiled out) that the figure draws.

Dimensionless throughout (L in D).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..errors import ParameterError
from .intervals import LEVELS, chi2_threshold, profile_chi2
from .window_fit import FitData, chi2_profiled

__all__ = ["PARAMETERS", "Consistency", "check_values", "consistency", "joint_region", "split_assignments"]

#: the critical values a comparison names
PARAMETERS = ("sigma_c", "nu", "beta_over_nu")


@dataclass(frozen=True)
class Consistency:
    """The verdict of :func:`consistency`.

    Attributes
    ----------
    values : dict
        The values held fixed (sigma_c, nu, beta_over_nu).
    chi2, dof, chi2_per_dof, p_value : float, int, float, float
        chi^2 of the points in the window about the given Sigma_c with only g refitted, n = points - 4, and
        the probability of a chi^2 at least this large if the values were right.
    n_points : int
        Points in that window.
    X_max, L_min : float
        The window.
    delta_chi2 : float
        (chi^2 at the values - the fit's minimum) / s on the fit's primary window's points.
    inside_joint_95 : bool or None
        ``delta_chi2 <= joint_threshold`` (7.81: 95 % of chi^2 with 3 degrees of freedom); None when the data
        could not be fitted (then there is no region, and ``delta_chi2`` is nan).
    joint_threshold : float
    """

    values: dict
    chi2: float
    dof: int
    chi2_per_dof: float
    p_value: float
    n_points: int
    X_max: float
    L_min: float
    delta_chi2: float
    inside_joint_95: bool | None
    joint_threshold: float

    def to_dict(self) -> dict:
        """JSON-ready; the keys ``chi2_per_dof``, ``p_value``, ``inside_joint_95`` first."""
        f = lambda v: float(v) if math.isfinite(v) else None  # noqa: E731
        return {
            "chi2_per_dof": f(self.chi2_per_dof),
            "p_value": f(self.p_value),
            "inside_joint_95": self.inside_joint_95,
            "values": dict(self.values),
            "chi2": f(self.chi2),
            "dof": int(self.dof),
            "n_points": int(self.n_points),
            "X_max": f(self.X_max),
            "L_min": f(self.L_min),
            "delta_chi2": f(self.delta_chi2),
            "joint_threshold": f(self.joint_threshold),
        }


def split_assignments(text: str):
    """Yield ``(item, name, value)`` for each non-empty item of a comma-separated ``"NAME=VALUE,..."`` list
    (how the command line gives critical values: ``sigma_c=0.11,nu=1.84``).

    ``item`` and ``name`` are stripped; ``value`` is the text after the first ``=``, unstripped, or None
    where the item has no ``=``. Checking the names and the values is the caller's.

    Examples
    --------
    >>> list(split_assignments(" sigma_c=0.11, ,nu"))
    [('sigma_c=0.11', 'sigma_c', '0.11'), ('nu', 'nu', None)]
    """
    for item in str(text).split(","):
        item = item.strip()
        if item:
            name, sep, value = item.partition("=")
            yield item, name.strip(), value if sep else None


def check_values(values) -> dict:
    """{sigma_c, nu, beta_over_nu} as floats; a ParameterError names an unknown, missing or bad one."""
    if not isinstance(values, dict):
        raise ParameterError(
            f"values must be a dict of {', '.join(PARAMETERS)} (got {type(values).__name__})"
        )
    unknown = sorted(set(values) - set(PARAMETERS))
    if unknown:
        raise ParameterError(
            f"unknown parameter(s) {', '.join(map(repr, unknown))}; compare names {', '.join(PARAMETERS)}"
        )
    missing = [p for p in PARAMETERS if p not in values]
    if missing:
        raise ParameterError(f"missing value(s) for {', '.join(missing)}: a comparison holds all three fixed")
    out = {}
    for p in PARAMETERS:
        try:
            v = float(values[p])
        except (TypeError, ValueError) as exc:
            raise ParameterError(f"{p} must be a number (got {values[p]!r})") from exc
        if not math.isfinite(v):
            raise ParameterError(f"{p} must be finite (got {values[p]!r})")
        out[p] = v
    if out["sigma_c"] <= 0:
        raise ParameterError(f"sigma_c must be > 0 (got {out['sigma_c']})")
    if out["nu"] <= 0:
        raise ParameterError(f"nu must be > 0 (got {out['nu']})")
    return out


def _kept(fit) -> tuple[FitData, np.ndarray]:
    """The fit's usable points as FitData, and its primary window's mask over them."""
    p = fit.points
    use = (p["excluded"] == "").to_numpy() if "excluded" in p.columns else np.ones(len(p), dtype=bool)
    pts = p[use].reset_index(drop=True)
    return FitData.from_points(pts), pts["in_window"].to_numpy(dtype=bool)


def consistency(fit_or_points, values, *, X_max: float | None = None, L_min: float | None = None, **fit_kw):
    """Consistency of the data with given critical values (held fixed, only g refitted).

    Parameters
    ----------
    fit_or_points : FitResult, or anything :func:`~grainshear.analysis.fit_critical` takes
        A table is fitted first (``fit_kw`` go to ``fit_critical``; default without bootstrap or grid); when
        it cannot be fitted, the test at fixed values is still made (on the points the selection keeps, X_max
        0.2, every L), and ``inside_joint_95`` is None.
    values : dict
        ``{"sigma_c": ..., "nu": ..., "beta_over_nu": ...}``, dimensionless.
    X_max, L_min : float, optional
        The window about the given Sigma_c (default: the fit's primary window's).

    Returns
    -------
    Consistency
    """
    from .critical import PAPER_X_RANGE, fit_critical
    from .points import load_points
    from .result import FitResult
    from .selection import DEFAULT_MIN_RUNS, select_points

    vals = check_values(values)
    fit = None
    if isinstance(fit_or_points, FitResult):
        fit = fit_or_points
        d, prim = _kept(fit)
    else:
        fit_kw.setdefault("n_bootstrap", 0)
        fit_kw.setdefault("grid", False)
        fit_kw.setdefault("collapse_check", False)
        try:
            fit = fit_critical(fit_or_points, **fit_kw)
            d, prim = _kept(fit)
        except ParameterError:
            # no fit of these data: the test at fixed values needs none, the joint region does
            pts, runs, _ = load_points(fit_or_points, fit_kw.get("value"))
            if fit_kw.get("select", True):
                keep, _ = select_points(pts, runs, min_runs=fit_kw.get("min_runs", DEFAULT_MIN_RUNS))
                pts = pts[keep].reset_index(drop=True)
            d, prim = FitData.from_points(pts), None
    X = (fit.X_max if fit is not None else PAPER_X_RANGE[1]) if X_max is None else float(X_max)
    Lm = (fit.L_min if fit is not None else float(d.L.min())) if L_min is None else float(L_min)
    if not (X > 0 and Lm >= 1):
        raise ParameterError(f"X_max must be > 0 and L_min >= 1 (got {X}, {Lm})")
    sc, nu, b = vals["sigma_c"], vals["nu"], vals["beta_over_nu"]
    mask = d.window(sc, X, Lm)
    n = int(mask.sum())
    if n <= 4:
        raise ParameterError(
            f"only {n} point(s) lie within X < {X:g} of Sigma_c = {sc:g} with L >= {Lm:g}: too few to test "
            "the values (a cubic g has 4 coefficients)"
        )
    chi2 = float(chi2_profiled(d, mask, sc, np.array([nu]), b)[0][0])
    dof = n - 4
    from scipy import stats  # here: scipy.stats costs 0.7 s to import

    p = float(stats.chi2.sf(chi2, dof))
    thr = chi2_threshold(LEVELS["95"], 3)
    delta, inside = math.nan, None
    if fit is not None and prim is not None:
        chi2_min = fit.chi2_per_dof * fit.dof
        s = max(1.0, fit.chi2_per_dof) if fit.dof > 0 else 1.0
        at = float(chi2_profiled(d, prim, sc, np.array([nu]), b)[0][0])
        delta = max(at - chi2_min, 0.0) / s
        inside = bool(delta <= thr)
    return Consistency(
        values=vals,
        chi2=chi2,
        dof=dof,
        chi2_per_dof=chi2 / dof,
        p_value=p,
        n_points=n,
        X_max=X,
        L_min=Lm,
        delta_chi2=float(delta),
        inside_joint_95=inside,
        joint_threshold=thr,
    )


def joint_region(fit, pair=("sigma_c", "nu"), n: int = 25, span: float = 1.6) -> pd.DataFrame:
    """Delta chi^2 / s of a pair of critical values on a grid, the third profiled out (the fit's window).

    The grid spans ``span`` times the 95 % profile interval of each (clipped to the box). Returns a long
    table with columns of the pair's names and ``delta_chi2``; the 68 % and 95 % regions are where it is
    below 2.30 and 5.99 (chi^2 with 2 degrees of freedom).
    """
    if len(pair) != 2 or not set(pair) <= set(PARAMETERS) or pair[0] == pair[1]:
        raise ParameterError(f"pair must name two of {', '.join(PARAMETERS)} (got {pair!r})")
    if fit.profile_ci is None:
        raise ParameterError(
            "the fit has no profile intervals (fit_critical(..., intervals=True) makes them)"
        )
    d, prim = _kept(fit)
    best = np.array([fit.sigma_c, fit.nu, fit.beta_over_nu])
    axes = []
    for name in pair:
        k = PARAMETERS.index(name)
        lo_b, hi_b = fit.bounds[k]
        iv = fit.profile_ci["95"][name]
        half = 0.5 * span * (iv.high - iv.low)
        mid = 0.5 * (iv.high + iv.low)
        axes.append(np.linspace(max(lo_b, mid - half), min(hi_b, mid + half), int(n)))
    chi2_min = fit.chi2_per_dof * fit.dof
    s = max(1.0, fit.chi2_per_dof) if fit.dof > 0 else 1.0
    steps = np.array([fit.lm_err[p] for p in PARAMETERS]) / 4
    rows = []
    for a in axes[0]:
        start = best.copy()
        for bv in axes[1]:
            c, x = profile_chi2(d, prim, {pair[0]: a, pair[1]: bv}, start, fit.bounds, steps=steps)
            rows.append({pair[0]: float(a), pair[1]: float(bv), "delta_chi2": max(c - chi2_min, 0.0) / s})
            start = x
    return pd.DataFrame(rows)
