"""The result of the critical fit, :class:`FitResult`, and its JSON form.

Every quantity is dimensionless (L in D).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from .grid import GridSearchResult
from .scaling import scaling_function_g
from .window_fit import finite_or_none

__all__ = ["FitResult"]

_CRIT = ("sigma_c", "nu", "beta_over_nu")


def _plain(v):
    """A JSON-ready scalar: NaN and inf become None, numpy scalars Python ones."""
    if isinstance(v, (float, np.floating)):
        return finite_or_none(v)
    if isinstance(v, np.generic):
        return v.item()
    return v


def _frame_records(df: pd.DataFrame | None) -> list:
    if df is None:
        return []
    return [{k: _plain(v) for k, v in rec.items()} for rec in df.to_dict("records")]


@dataclass(frozen=True, eq=False)
class FitResult:
    """Critical values from the finite-size-scaling fit of Appendix B, with their intervals and checks.

    Attributes
    ----------
    sigma_c, nu, beta_over_nu, beta : float, dimensionless
        Best values: the LM fit in the primary window (``X_max``, ``L_min``).
    sigma_c_err, nu_err, beta_over_nu_err, beta_err : float
        The paper's uncertainty: the scatter of the values over the windows with 0.1 <= X_max <= 0.2 (their
        standard deviation, each window weighted by 1/LM error^2), plus the median LM standard deviation of
        those windows. Windows whose fit ended at a parameter bound or has no point on one side of its Sigma_c
        are left out of both (and named in ``warnings``).
    ci68, ci95 : dict
        Per critical parameter (sigma_c, nu, beta_over_nu): the reported interval [low, high] (None for an
        unbounded end) at 68.27 % and 95 %: the union of the profile-chi^2 interval and, when there was a
        bootstrap, its percentile interval (``interval_method`` says which entered); None when neither was
        computed (``intervals=False`` and no bootstrap).
    profile_ci, bootstrap_ci : dict
        ``{"68": {name: Interval}, "95": {...}}`` of each method (``bootstrap_ci`` None without a bootstrap).
    coeffs : tuple of 4 float
        a0..a3 of ln g(u), u = (Sigma - Sigma_c) L^(1/nu), in the primary window.
    chi2_per_dof : float
        chi^2/n of the primary fit, n = points - 7.
    n_points, dof : int
        Points in the primary window, and n = n_points - 7.
    X_max, L_min : float
        The primary window.
    lm_err, scatter : dict
        Per parameter (keys sigma_c, nu, beta_over_nu, beta): the primary fit's own LM standard deviation, and
        the weighted scatter over the paper's windows (the scatter part of the paper's uncertainty).
    bootstrap_err : dict or None
        Standard deviation of the primary-window refits over resamplings of the runs within each point, over
        the refits that gave a value (those at a bound included).
    n_bootstrap : int
        Bootstrap refits that gave a value (inside the box or at its edge).
    n_bootstrap_total, n_bootstrap_failed, n_bootstrap_at_bound : int
        Resamplings drawn; refits that failed (counted beyond both ends of the percentile intervals); refits
        that ended at a bound of the box (kept, at the bound).
    at_bound : tuple of str
        Parameters of the primary fit at the edge of the box (empty for an interior minimum).
    settled : bool
        False when the primary window's re-selection cycled between point sets (the cycle's best fit kept).
    fallback : str or None
        Why the primary window is not one the paper would use (outside 0.1 <= X_max <= 0.2, at a bound,
        unsettled, one-sided), and which data would fix it; None when it is.
    reliable : bool
        True when the primary fit is clean (interior, settled, two-sided) inside the paper's X_max range, with
        chi2/n <= 2 and agreeing with the grid search (an interval reaching the search box is reported open,
        not unreliable). Its error rates on designs that can and cannot see Sigma_c are measured by
        benchmarks/fit_calibration.py.
    reliability : str
        One sentence: why the numbers are (not) reliable, and which data would fix it.
    start : dict
        ``{"method": ..., "sigma_c": ..., "nu": ..., "beta_over_nu": ...}``: the start value used, and the
        other candidates tried (``candidates``).
    points_excluded : tuple of dict
        Points left out by the selection rule: ``sigma``, ``L``, ``reason``, ``detail``.
    selection_rule : str
        The rule, in words.
    lmin_drift : pandas.DataFrame
        At the primary X_max, one row per L_min: status, n_points, chi2_per_dof and each parameter with its LM
        error: how the values move as the smallest sizes are dropped.
    correction : dict or None
        The fit with a correction to scaling, Y = L^(-beta/nu) (1 + b L^(-omega)) g(u) (omega 1 by default),
        with ``decision`` (the likelihood-ratio test: ``kept``, ``delta_chi2``, ``threshold``, ``criterion``);
        None when not fitted. When kept, the best values, errors (the corrected fit's Jacobian) and intervals
        (Wald) are the corrected fit's.
    uncorrected : dict or None
        When the correction is kept: the fit without it (values, ``*_err``, ``ci95``, ``chi2_per_dof``).
    collapse_check : dict or None
        The model-light cross-check (Houdayer-Hartmann collapse quality) in the primary window.
    covariance : (7, 7) ndarray
        LM covariance of (Sigma_c, nu, beta/nu, a0..a3) in the primary window.
    windows : pandas.DataFrame
        One row per scanned window (X_max, L_min): status, n_points, n_below, n_above, dof, chi2_per_dof,
        each parameter with its LM error, settled, n_iter, at_bound, start (Figs. 8 and 9).
    points : pandas.DataFrame
        Every point (sigma, L, y, y_err), with u, X, in_window for the primary fit and ``excluded`` (the
        reason, or "" for a point the fit may use).
    grid : GridSearchResult or None
        The brute-force cross-check in the primary window.
    bounds : tuple of 3 (lo, hi)
        The search box of (Sigma_c, nu, beta/nu).
    warnings : tuple of str
        What a reader of the numbers should know (the first screen).
    details : tuple of str
        The fit's bookkeeping (side windows with too few points, at a bound, unsettled; bootstrap refits at a
        bound; the L_min drift): ``grainshear fit --verbose`` and the JSON.
    open_intervals : dict
        ``{name: [open_low, open_high]}`` of each parameter whose 95 % interval reaches the search box (or is
        unbounded) there: the data do not bound it on that side.
    options : FitOptions or None
        The options of the fit.
    """

    sigma_c: float
    sigma_c_err: float
    nu: float
    nu_err: float
    beta_over_nu: float
    beta_over_nu_err: float
    beta: float
    beta_err: float
    coeffs: tuple
    chi2_per_dof: float
    n_points: int
    dof: int
    X_max: float
    L_min: float
    lm_err: dict
    scatter: dict
    bootstrap_err: dict | None
    n_bootstrap: int
    covariance: np.ndarray = field(repr=False)
    windows: pd.DataFrame = field(repr=False)
    points: pd.DataFrame = field(repr=False)
    grid: GridSearchResult | None = field(repr=False)
    warnings: tuple = ()
    ci68: dict = field(default_factory=dict)
    ci95: dict = field(default_factory=dict)
    interval_method: str = ""
    profile_ci: dict | None = field(default=None, repr=False)
    bootstrap_ci: dict | None = field(default=None, repr=False)
    n_bootstrap_total: int = 0
    n_bootstrap_failed: int = 0
    n_bootstrap_at_bound: int = 0
    at_bound: tuple = ()
    settled: bool = True
    fallback: str | None = None
    reliable: bool = True
    start: dict = field(default_factory=dict)
    points_excluded: tuple = ()
    selection_rule: str = ""
    lmin_drift: pd.DataFrame | None = field(default=None, repr=False)
    correction: dict | None = None
    collapse_check: dict | None = None
    bounds: tuple = field(default=(), repr=False)
    details: tuple = ()
    reliability: str = ""
    uncorrected: dict | None = None
    open_intervals: dict = field(default_factory=dict)
    options: Any = field(default=None, repr=False)

    def g(self, u) -> np.ndarray:
        """The fitted scaling function g(u), dimensionless (valid over the fitted u range)."""
        return scaling_function_g(u, self.coeffs)

    def to_dict(self) -> dict:
        """The result as plain JSON-ready Python (NaN and inf become None)."""
        out: dict[str, Any] = {
            "sigma_c": self.sigma_c,
            "sigma_c_err": self.sigma_c_err,
            "nu": self.nu,
            "nu_err": self.nu_err,
            "beta_over_nu": self.beta_over_nu,
            "beta_over_nu_err": self.beta_over_nu_err,
            "beta": self.beta,
            "beta_err": self.beta_err,
            "chi2_per_dof": self.chi2_per_dof,
            "n_points": self.n_points,
            "dof": self.dof,
            "X_max": self.X_max,
            "L_min": self.L_min,
            "coeffs": list(self.coeffs),
            "lm_err": dict(self.lm_err),
            "scatter": dict(self.scatter),
            "bootstrap_err": None if self.bootstrap_err is None else dict(self.bootstrap_err),
            "n_bootstrap": self.n_bootstrap,
            "grid": None if self.grid is None else self.grid.to_dict(),
            "windows": _frame_records(self.windows),
            "warnings": list(self.warnings),
        }
        for k in (
            "sigma_c",
            "sigma_c_err",
            "nu",
            "nu_err",
            "beta_over_nu",
            "beta_over_nu_err",
            "beta",
            "beta_err",
            "chi2_per_dof",
        ):
            out[k] = finite_or_none(out[k])
        for k in ("lm_err", "scatter", "bootstrap_err"):
            if out[k] is not None:
                out[k] = {name: finite_or_none(v) for name, v in out[k].items()}
        for name in _CRIT:
            out[f"{name}_ci68"] = self.ci68.get(name)
            out[f"{name}_ci95"] = self.ci95.get(name)
        out["interval_method"] = self.interval_method
        out["intervals"] = {
            method: None
            if src is None
            else {
                level: {
                    name: {"interval": iv.as_list(), "open_low": iv.open_low, "open_high": iv.open_high}
                    for name, iv in per.items()
                }
                for level, per in src.items()
            }
            for method, src in (("profile", self.profile_ci), ("bootstrap", self.bootstrap_ci))
        }
        out.update(
            {
                "n_bootstrap_total": self.n_bootstrap_total,
                "n_bootstrap_failed": self.n_bootstrap_failed,
                "n_bootstrap_at_bound": self.n_bootstrap_at_bound,
                "at_bound": list(self.at_bound),
                "settled": self.settled,
                "fallback": self.fallback,
                "reliable": self.reliable,
                "start": {k: _plain(v) for k, v in self.start.items()},
                "points_excluded": [{k: _plain(v) for k, v in p.items()} for p in self.points_excluded],
                "selection_rule": self.selection_rule,
                "lmin_drift": _frame_records(self.lmin_drift),
                "correction": self.correction,
                "uncorrected": self.uncorrected,
                "collapse_check": self.collapse_check,
                "details": list(self.details),
                "reliability": self.reliability,
                "open_intervals": dict(self.open_intervals),
                "options": None if self.options is None else self.options.to_dict(),
            }
        )
        return out
