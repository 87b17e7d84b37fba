"""The later steps of the critical fit (App. B): the 68 % and 95 % intervals (:func:`interval_estimates`),
the cross-checks and the correction to scaling with its likelihood-ratio decision (:func:`run_checks`), the
corrected fit's Wald intervals and the reliability of the numbers (:func:`reliability`). Dimensionless.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from .collapse import houdayer_hartmann
from .correction import fit_with_correction, likelihood_ratio
from .grid import GridSearchResult, grid_search_data
from .intervals import Interval, bootstrap_intervals, bootstrap_refits, profile_intervals
from .options import FitOptions
from .scan import (
    data_needed,
    is_clean,
    lmin_drift_table,
    union_interval,
)
from .steps import GOOD_CHI2_PER_DOF, Choice, FitInput, WindowScan
from .window_fit import N_PARAMS, PARAM_NAMES

__all__ = ["Checks", "Intervals", "interval_estimates", "reliability", "run_checks", "wald_intervals"]

_CRIT = ("sigma_c", "nu", "beta_over_nu")
#: the standard normal's quantiles of the two levels (Wald intervals of the corrected fit)
_Z = {"68": 1.0, "95": 1.959963984540054}


@dataclass(frozen=True, eq=False)
class Intervals:
    """Step 4: the profile and bootstrap intervals and what is reported (``ci68``, ``ci95``: their union)."""

    profile: dict | None
    bootstrap: dict | None
    bootstrap_err: dict | None
    n_ok: int
    n_total: int
    n_failed: int
    n_bound: int
    ci68: dict
    ci95: dict
    method: str
    open_ends: dict
    details: tuple = ()


def interval_estimates(inp: FitInput, choice: Choice, options: FitOptions | None = None) -> Intervals:
    """Step 4: 68 % and 95 % intervals from the profile of chi^2 on the primary window's points and from the
    bootstrap percentiles over the runs (failed refits counted), reported as their union; ``open_ends`` maps
    each parameter whose 95 % interval reaches the search box (or is unbounded) to [open low, open high]."""
    o = options or FitOptions()
    d, prim = inp.data, choice.primary
    dof = prim.lm.n - N_PARAMS
    prof = None
    if o.intervals:
        prof, _ = profile_intervals(
            d,
            prim.sel,
            prim.lm.x[:3],
            np.array([choice.lm_err[n] for n in _CRIT]),
            prim.lm.chi2,
            dof,
            inp.bounds,
        )
    boot_err, n_ok, n_failed, n_bound, boot_ci = None, 0, 0, 0, None
    details = []
    n_boot = inp.n_bootstrap
    if n_boot:
        samples, n_failed, n_bound = bootstrap_refits(
            inp.runs, inp.kept, prim.sel, prim.lm.x, inp.bounds, n_boot, o.seed
        )
        good_rows = np.all(np.isfinite(samples), axis=1)
        n_ok = int(good_rows.sum())
        if n_ok >= 2:
            boot_err = {n: float(v) for n, v in zip(PARAM_NAMES, samples[good_rows].std(axis=0, ddof=1))}
        boot_ci = bootstrap_intervals(samples[:, :3], n_boot)
        if n_failed or n_bound:
            details.append(
                f"bootstrap: {n_failed} of {n_boot} refits failed (counted beyond both ends of the "
                f"percentile intervals) and {n_bound} ended at a bound of the box (kept there)"
            )

    def pick(level: str, n: str):
        a = None if prof is None else prof[level][n]
        b = None if boot_ci is None else boot_ci[level][n]
        if a is None:
            return None if b is None else b.as_list()
        return union_interval(a, b)

    ci68 = {n: pick("68", n) for n in _CRIT}
    ci95 = {n: pick("95", n) for n in _CRIT}
    method = " and ".join(
        m for m, src in (("profile chi^2", prof), ("bootstrap percentiles", boot_ci)) if src is not None
    )
    method = (method + (" (their union)" if prof is not None and boot_ci is not None else "")) or "none"
    open_ends = {}
    for n in _CRIT:
        lo_open = (prof is not None and prof["95"][n].open_low) or (
            ci95[n] is not None and ci95[n][0] is None
        )
        hi_open = (prof is not None and prof["95"][n].open_high) or (
            ci95[n] is not None and ci95[n][1] is None
        )
        if lo_open or hi_open:
            open_ends[n] = [bool(lo_open), bool(hi_open)]
    return Intervals(
        prof,
        boot_ci,
        boot_err,
        n_ok,
        n_boot,
        n_failed,
        n_bound,
        ci68,
        ci95,
        method,
        open_ends,
        tuple(details),
    )


@dataclass(frozen=True, eq=False)
class Checks:
    """The cross-checks of the primary fit: the grid search, the L_min drift, the correction to scaling (with
    the likelihood-ratio decision in ``correction["decision"]``) and the Houdayer-Hartmann collapse."""

    grid: GridSearchResult | None
    grid_disagrees: bool
    drift: pd.DataFrame
    correction: dict | None
    collapse: dict | None
    warnings: tuple = ()
    details: tuple = ()

    @property
    def correction_kept(self) -> bool:
        return bool(self.correction and self.correction.get("decision", {}).get("kept"))


def run_checks(
    inp: FitInput, scan: WindowScan, choice: Choice, ivs: Intervals, options: FitOptions | None = None
) -> Checks:
    """The grid search on the primary window's points (a minimum lower by Delta chi^2 > 1 than LM's means LM
    stopped in a local minimum), the L_min drift at the primary X_max, the fit with the correction to scaling
    and its likelihood-ratio test (:func:`~.correction.likelihood_ratio`), and the collapse cross-check."""
    o = options or FitOptions()
    d, prim = inp.data, choice.primary
    dof = prim.lm.n - N_PARAMS
    chi2n = choice.chi2_per_dof
    warn: list[str] = []
    details: list[str] = []
    g_res, grid_disagrees = None, False
    if o.grid:
        g_res = grid_search_data(
            d, prim.sel, prim.X_max, prim.L_min, inp.bounds, o.grid_shape, refine=2, fixed=True
        )
        if g_res.at_edge:
            details.append(f"grid search: minimum on the edge of the box in {', '.join(g_res.at_edge)}")
        if (g_res.chi2_per_dof - chi2n) * dof < -1.0:
            grid_disagrees = True
            warn.append(
                f"grid search found chi2/n = {g_res.chi2_per_dof:.4g} at (Sigma_c, nu, beta/nu) = "
                f"({g_res.sigma_c:.4g}, {g_res.nu:.4g}, {g_res.beta_over_nu:.4g}), below LM's {chi2n:.4g}: "
                "LM may have stopped in a local minimum"
            )
    drift = lmin_drift_table(scan.windows, prim.X_max)
    okd = drift[drift["status"] == "ok"]
    if len(okd) >= 2:
        first, last = okd.iloc[0], okd.iloc[-1]
        moved = [
            n for n in _CRIT if abs(last[n] - first[n]) > 2 * math.hypot(first[f"{n}_err"], last[f"{n}_err"])
        ]
        if moved:
            details.append(
                f"L_min drift at X_max = {prim.X_max:g}: "
                + ", ".join(f"{n} {first[n]:.4g} -> {last[n]:.4g}" for n in moved)
                + f" as L_min goes {first['L_min']:g} -> {last['L_min']:g} (more than 2 sigma): corrections "
                "to scaling, or small sizes outside the scaling regime"
            )
    corr = None
    if o.fits_correction:
        corr = fit_with_correction(d, prim.sel, prim.lm.x, o.omega, inp.bounds)
        decision = likelihood_ratio(prim.lm.chi2, corr)
        if o.correction == "always" and "error" not in corr:
            decision = {**decision, "kept": True, "criterion": "always kept (correction='always')"}
        corr["decision"] = decision
        if corr.get("at_bound"):
            details.append(
                f"the fit with a correction to scaling ends at a bound in {', '.join(corr['at_bound'])}: these "
                "data cannot separate the correction from beta/nu (fix omega, or add sizes)"
            )
        elif "error" in corr:
            details.append(f"correction to scaling: {corr['error']}")
        if decision["kept"]:
            warn.append(
                f"the data ask for a correction to scaling Y = L^(-beta/nu) (1 + b L^(-omega)) g(u) "
                f"(b = {corr['b']:.3g}, omega = {corr['omega']:.3g}; {decision['criterion']}: Delta chi2 = "
                f"{decision['delta_chi2']:.3g} > {decision['threshold']:.3g}): the values are the corrected "
                f"fit's (without it: Sigma_c {prim.lm.x[0]:.4g}, nu {prim.lm.x[1]:.4g}, beta/nu "
                f"{prim.lm.x[2]:.4g})"
            )
    cc = houdayer_hartmann(d, prim.sel, prim.lm.x[:3], inp.bounds) if o.collapse_check else None
    if cc is not None:
        vals, lm_err = choice.values, choice.lm_err
        far = [
            n
            for n in _CRIT
            if cc[f"{n}_err"] is not None and abs(cc[n] - vals[n]) > 2 * math.hypot(cc[f"{n}_err"], lm_err[n])
        ]
        if far:
            warn.append(
                "the Houdayer-Hartmann collapse disagrees with the cubic fit by more than 2 sigma in "
                + ", ".join(f"{n} ({cc[n]:.4g} against {vals[n]:.4g})" for n in far)
            )
    return Checks(g_res, grid_disagrees, drift, corr, cc, tuple(warn), tuple(details))


def wald_intervals(corr: dict, bounds: tuple) -> tuple[dict, dict, dict]:
    """68 % and 95 % Wald intervals of the corrected fit (value +- z sd), cut at the box (then open there):
    ``{level: {name: Interval}}``, the same as lists, and {name: [open low, open high]} of the 95 % ones."""
    ci: dict = {"68": {}, "95": {}}
    opened = {}
    for k, n in enumerate(_CRIT):
        v, s = corr[n], corr[f"{n}_err"]
        lo_b, hi_b = bounds[k]
        for level, z in _Z.items():
            lo, hi = v - z * s, v + z * s
            ol, oh = lo <= lo_b, hi >= hi_b
            ci[level][n] = Interval(max(lo, lo_b), min(hi, hi_b), ol, oh)
            if level == "95" and (ol or oh or not math.isfinite(s)):
                opened[n] = [bool(ol or not math.isfinite(s)), bool(oh or not math.isfinite(s))]
    lists = {lv: {n: iv.as_list() for n, iv in per.items()} for lv, per in ci.items()}
    return ci, lists, opened


def reliability(inp, scan, choice, ivs, chk, open_ends) -> tuple[bool, str]:
    """Whether the numbers can be quoted, and one sentence: what makes them unreliable and what data fix it.

    Unreliable: a fallback window (none of the paper's windows gave a clean fit: at a bound of the box,
    unsettled or one-sided), a primary window given by hand that is not clean, chi2/n > 2, or a grid search
    that found a lower minimum. A 95 % interval that reaches the search box is reported open there (a warning
    when on both sides) and leaves the fit reliable: such an interval is honest, it says the data do not bound
    the value (on the paper's 2D design with Sigma within +-0.02 of Sigma_c, a quarter of the draws have a
    Sigma_c interval spanning the whole grid, and the intervals still cover the truth in 96 % of draws). The
    rule is judged by its error rates on designs that can and cannot see Sigma_c
    (benchmarks/fit_calibration.py).
    """
    prim, d = choice.primary, inp.data
    if choice.fallback is not None:
        return False, "not reliable: " + choice.fallback
    if not is_clean(d, prim):
        return False, (
            "not reliable: the primary window was chosen by hand and is not clean (at a bound, unsettled or "
            "one-sided); " + data_needed(d, float(prim.lm.x[0]), prim.X_max, float(prim.L_min))
        )
    if choice.chi2_per_dof > GOOD_CHI2_PER_DOF:
        return False, (
            f"not reliable: chi2/n = {choice.chi2_per_dof:.3g} > {GOOD_CHI2_PER_DOF:g}, the scaling form does not "
            "describe these data within their errors: look for points outside the scaling regime (small L, far "
            "from Sigma_c) or errors that are too small"
        )
    if chk.grid_disagrees:
        return (
            False,
            "not reliable: the grid search found a lower chi2 than LM (a local minimum); fit with --initial",
        )
    both = [n for n, (lo, hi) in open_ends.items() if lo and hi]
    note = (
        f" ({', '.join(both)} not bounded by the data: its 95 % interval spans the search box)"
        if both
        else ""
    )
    return True, f"reliable: a clean fit in the paper's windows, chi2/n <= 2, the grid search agrees{note}"
