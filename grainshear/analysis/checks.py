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
from .correction import B_PRIOR_SD, fit_with_correction, likelihood_ratio
from .grid import GridSearchResult, grid_search_data
from .intervals import (
    Interval,
    bootstrap_intervals,
    bootstrap_refits,
    correction_profile_intervals,
    profile_intervals,
)
from .options import FitOptions
from .scan import (
    data_needed,
    is_clean,
    lmin_drift_table,
    union_interval,
)
from .steps import GOOD_CHI2_PER_DOF, Choice, FitInput, WindowScan
from .window_fit import N_PARAMS, PARAM_NAMES

__all__ = [
    "MAX_DRIFT_Z",
    "MAX_RELATIVE_ERROR",
    "Checks",
    "Intervals",
    "interval_estimates",
    "lmin_drift",
    "reliability",
    "run_checks",
    "wald_intervals",
]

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


#: an interval's end within this share of the box's width from the box's edge lies on the box
_AT_BOX = 1e-6


def interval_estimates(inp: FitInput, choice: Choice, options: FitOptions | None = None) -> Intervals:
    """Step 4: 68 % and 95 % intervals from the profile of chi^2 on the primary window's points and from the
    bootstrap percentiles over the runs (failed refits counted), reported as their union; ``open_ends`` maps
    each parameter whose 95 % interval reaches the search box (or is unbounded) to [open low, open high]."""
    o = options or FitOptions()
    d, prim = inp.data, choice.primary
    dof = prim.lm.n - N_PARAMS
    prof = None
    details = []
    omega = o.omega if isinstance(o.omega, float) else None
    if o.intervals:
        args = (d, prim.sel, prim.lm.x[:3], np.array([choice.lm_err[n] for n in _CRIT]), prim.lm.chi2, dof)
        if o.correction == "marginal" and omega is not None:
            prof, rec = correction_profile_intervals(*args, inp.bounds, omega, B_PRIOR_SD)
            best_b = rec["b"][int(np.argmin(rec["delta"]))]
            details.append(
                f"the profile intervals count a correction Y (1 + b L^-{o.omega:g}) of the expected size (b ~ "
                f"N(0, {B_PRIOR_SD:g}^2), minimised over b = {', '.join(f'{v:g}' for v in rec['b'])}; the "
                f"lowest at b = {best_b:g}): correction='marginal'"
            )
        else:
            prof, _ = profile_intervals(*args, inp.bounds)
    boot_err, n_ok, n_failed, n_bound, boot_ci = None, 0, 0, 0, None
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
    for i, n in enumerate(_CRIT):
        # open where the profile says so, where the united interval is unbounded, or where its end lies on the
        # search box (a bootstrap percentile made of refits that stopped at the bound is not a measured end)
        b_lo, b_hi = inp.bounds[i]
        tol = _AT_BOX * (b_hi - b_lo)
        iv = ci95[n]
        lo_open = (prof is not None and prof["95"][n].open_low) or (
            iv is not None and (iv[0] is None or iv[0] <= b_lo + tol)
        )
        hi_open = (prof is not None and prof["95"][n].open_high) or (
            iv is not None and (iv[1] is None or iv[1] >= b_hi - tol)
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
    #: set when the grid's lower chi^2 proved not to be a fit of its own window (see
    #: :func:`~.critical.restart_from_grid`)
    grid_not_a_fit: bool = False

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
        prior = B_PRIOR_SD if o.correction == "prior" else None
        corr = fit_with_correction(d, prim.sel, prim.lm.x, o.omega, inp.bounds, b_prior=prior)
        decision = likelihood_ratio(prim.lm.chi2, corr)
        if o.correction == "always" and "error" not in corr:
            decision = {**decision, "kept": True, "criterion": "always kept (correction='always')"}
        if o.correction == "prior" and "error" not in corr:
            decision = {**decision, "kept": True,
                        "criterion": f"always kept, with the prior b ~ N(0, {prior:g}^2) (correction='prior')"}  # fmt: skip
        corr["decision"] = decision
        if corr.get("at_bound"):
            details.append(
                f"the fit with a correction to scaling ends at a bound in {', '.join(corr['at_bound'])}: these "
                "data cannot separate the correction from beta/nu (fix omega, or add sizes)"
            )
        elif "error" in corr:
            details.append(f"correction to scaling: {corr['error']}")
        if decision["kept"] and o.correction == "prior":
            details.append(
                f"the values are the fit with a correction to scaling Y = L^(-beta/nu) (1 + b L^(-omega)) g(u) "
                f"and the prior b ~ N(0, {prior:g}^2): b = {corr['b']:.3g} +- {corr['b_err']:.2g} (without it: "
                f"Sigma_c {prim.lm.x[0]:.4g}, nu {prim.lm.x[1]:.4g}, beta/nu {prim.lm.x[2]:.4g})"
            )
        elif decision["kept"]:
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


#: the largest median e_Y/Y of the primary window's points for which the fit's chi^2 is one: it treats ln Y as
#: Gaussian with standard deviation e_Y/Y, both estimated from the point's runs; for the mean of n exponential
#: runs the residual's variance is 1.7 at n = 8, 1.25 at n = 20 and 1.1 at n = 50 (its 5 % tail 12 %, 8 %, 6.5 %;
#: ``tests/analysis/test_reliability.py`` checks it), so below about 20 runs (e_Y/Y > 1/sqrt(20)) the intervals
#: lose their level
MAX_RELATIVE_ERROR = 1.0 / math.sqrt(20.0)


def _reaches(iv, box) -> tuple[bool, bool]:
    """Whether the interval [low, high] (None: unbounded) reaches the low and the high end of the box."""
    lo, hi = (None, None) if iv is None else iv
    tol = 1e-9 * max(abs(box[0]), abs(box[1]), 1.0)
    return (lo is None or lo <= box[0] + tol), (hi is None or hi >= box[1] - tol)


def _sigma_side(inp, ci68, ci95) -> str:
    """Which data would fix a Sigma_c that the data do not locate, in words: Sigma values beyond the end of the
    search box that Sigma_c's interval reaches (the 95 % one, else the 68 % one), or, when its 95 % interval
    spans the whole box, larger sizes, more runs or a wider grid."""
    box = inp.bounds[0]
    sig = np.unique(inp.data.sigma)
    Ls = np.unique(inp.data.L)
    if all(_reaches(ci95.get("sigma_c"), box)):
        return (
            f"Sigma_c's 95 % interval spans the whole search box ({box[0]:.4g}-{box[1]:.4g}): add larger sizes "
            f"(now L = {Ls[0]:g}-{Ls[-1]:g}) or more runs per point so that the sizes' curves separate, or widen "
            "the Sigma grid on both sides"
        )
    for iv in (ci95.get("sigma_c"), ci68.get("sigma_c")):
        low, high = _reaches(iv, box)
        if low != high:
            end, where = (box[0], "below") if low else (box[1], "above")
            return (
                f"Sigma_c's interval reaches the {'low' if low else 'high'} end of the search box ({end:.4g}): the "
                f"Sigma grid ({sig[0]:.4g}-{sig[-1]:.4g}) may not bracket the crossing; add Sigma values {where} "
                f"{end:.4g}"
            )
    return f"add larger sizes (now L = {Ls[0]:g}-{Ls[-1]:g}) or more runs per point"


#: how far (in combined standard deviations, sqrt(err_a^2 + err_b^2): a conservative scale, the two fits share
#: their larger sizes' points) an estimate may move between the primary window and one with a larger L_min at
#: the same X_max before the fit is not reliable (the estimates drift with L_min: the smallest sizes are not yet
#: in the scaling regime, or a correction to scaling matters that the likelihood-ratio test did not keep).
#: Measured by benchmarks/fit_calibration.py: the cases with a correction over L = 5-80 (wide_corr) drift, the
#: paper's design without one does not
MAX_DRIFT_Z = 2.5


def lmin_drift(
    drift: pd.DataFrame, L_min: float, sizes=None
) -> tuple[str, float, float, float, float, float] | None:
    """The largest move of Sigma_c, nu or beta/nu from the window at ``L_min`` to a clean window (status "ok")
    with a larger L_min in the L_min drift table (:func:`~.scan.lmin_drift_table`), in combined standard
    deviations: (name, z, L_min, value there, larger L_min, value there), or None when no such pair exists.
    With ``sizes`` (the data's L), only windows that keep at least three sizes count (two sizes fix nu and
    beta/nu by one crossing, with errors that the polynomial's freedom makes unreliable)."""
    ok = drift[drift["status"] == "ok"]
    base = ok[np.isclose(ok["L_min"], L_min)]
    if base.empty:
        return None
    a = base.iloc[0]
    best = None
    Ls = None if sizes is None else np.unique(np.asarray(sizes, dtype=float))
    for _, r in ok[ok["L_min"] > L_min + 1e-9].iterrows():
        if Ls is not None and np.sum(Ls >= float(r["L_min"]) - 1e-9) < 3:
            continue
        for n in _CRIT:
            s = math.hypot(float(a[f"{n}_err"]), float(r[f"{n}_err"]))
            if not (s > 0 and math.isfinite(s)):
                continue
            z = (float(r[n]) - float(a[n])) / s
            if best is None or abs(z) > abs(best[1]):
                best = (n, z, float(L_min), float(a[n]), float(r["L_min"]), float(r[n]))
    return best


def reliability(inp, scan, choice, ivs, chk, open_ends, ci68=None, ci95=None) -> tuple[bool, str]:
    """Whether the numbers can be quoted, and one sentence without a "reliable"/"not reliable" prefix (the flag
    says which): what makes them unreliable and what data fix it, or what makes them reliable.

    Unreliable, in this order: a fallback window that is not clean (no window gave a clean fit: each is at a
    bound of the box, unsettled or one-sided; or only the wider :attr:`~.options.FitOptions.extend_X_max`
    could be fitted), a primary window given by hand that is not clean, chi2/n > 2, a grid search that found
    a lower minimum that is a fit of its own window; and three rules about the data themselves. A clean
    window outside the paper's 0.1 <= X_max <= 0.2 (X_max = 0.3 of the default scan) is a fit like the
    others: the rules below judge it (on the calibration's designs that can see Sigma_c such draws cover
    the truth at the rate of the others).

    - the points are too noisy: the primary window's median e_Y/Y exceeds :data:`MAX_RELATIVE_ERROR`
      (fewer than about 20 runs per point), where the chi^2 in ln Y is no longer a chi^2;
    - the estimates drift with L_min (without a kept correction): one of them moves by more than
      :data:`MAX_DRIFT_Z` combined standard deviations from the primary window to a clean one with a larger
      L_min at the same X_max (:func:`lmin_drift`);
    - nu is not measured: its reported 68 % interval (``ci68``) reaches an end of the search box, i.e. the data
      do not bound nu even at one standard deviation. Sigma_c is defined by how the sizes' curves fan out
      (L^(1/nu)); when nu is free to reach the box (curves that barely fan out, nu = 4) the data cannot place
      the crossing. This is what designs that cannot see Sigma_c show: a Sigma grid entirely on one side of it
      (Sigma_c's interval then reaches that end of the data's Sigma range, and the sentence says to add Sigma
      values beyond it), sizes far below the correlation length (the Sigma_c interval spans the whole range).

    A 95 % interval of Sigma_c or beta/nu that reaches the search box is reported open there (a warning when on
    both sides) and by itself leaves the fit reliable: such an interval is honest (on the paper's 2D design with
    Sigma within +-0.02 of Sigma_c, most draws have a Sigma_c interval reaching an end of the grid, and the
    intervals still cover the truth at their level). The error rates of the rule on designs that can and cannot
    see Sigma_c are measured by benchmarks/fit_calibration.py.
    """
    prim, d = choice.primary, inp.data
    ci68 = ivs.ci68 if ci68 is None else ci68
    ci95 = ivs.ci95 if ci95 is None else ci95
    outside = choice.fallback is not None and is_clean(d, prim) and not scan.extended
    if choice.fallback is not None and not outside:
        return False, choice.fallback
    if not is_clean(d, prim):
        return False, (
            "the primary window was chosen by hand and is not clean (at a bound, unsettled or "
            "one-sided); " + data_needed(d, float(prim.lm.x[0]), prim.X_max, float(prim.L_min))
        )
    if choice.chi2_per_dof > GOOD_CHI2_PER_DOF:
        return False, (
            f"chi2/n = {choice.chi2_per_dof:.3g} > {GOOD_CHI2_PER_DOF:g}, the scaling form does not "
            "describe these data within their errors: look for points outside the scaling regime (small L, far "
            "from Sigma_c) or errors that are too small"
        )
    if chk.grid_disagrees:
        return (
            False,
            "the grid search found a lower chi2 than LM (a local minimum); fit with --initial",
        )
    rel = float(np.median(d.s[prim.sel]))
    if rel > MAX_RELATIVE_ERROR:
        return False, (
            f"the points are too noisy for the fit's chi^2: the window's median point has e_Y/Y = "
            f"{rel:.2g} (about {1.0 / rel**2:.0f} runs), and ln Y is Gaussian with that error only from about 20 "
            f"runs per point (e_Y/Y <= {MAX_RELATIVE_ERROR:.2g}): measure at least 20 runs per point"
        )
    moved = None if chk.correction_kept else lmin_drift(chk.drift, float(prim.L_min), d.L[d.valid])
    if moved is not None and abs(moved[1]) > MAX_DRIFT_Z:
        n, z, L0, v0, L1, v1 = moved
        return False, (
            f"the estimates drift with L_min: {n} {v0:.4g} at L >= {L0:g}, {v1:.4g} at L >= {L1:g} ({abs(z):.2g} "
            f"combined standard deviations, more than {MAX_DRIFT_Z:g}), so the smallest sizes are not yet in the "
            "scaling regime or a correction to scaling matters: add larger sizes, or fit with --l-min "
            f"{L1:g} or --correction always"
        )
    nu_box = inp.bounds[1]
    low, high = _reaches(ci68.get("nu"), nu_box)
    if low or high:
        iv = ci68.get("nu") or [None, None]
        shown = ", ".join("open" if v is None else f"{v:.3g}" for v in iv)
        return False, (
            f"nu is not measured (its 68 % interval [{shown}] reaches the search box's "
            f"{'lower' if low and not high else 'upper' if high and not low else 'both'} end"
            f"{'s' if low and high else ''}, {nu_box[0]:g}-{nu_box[1]:g}), so the data do not locate Sigma_c: "
            + _sigma_side(inp, ci68, ci95)
        )
    both = [n for n, (lo, hi) in open_ends.items() if lo and hi]
    note = (
        f" ({', '.join(both)} not bounded by the data: its 95 % interval spans the search box)"
        if both
        else ""
    )
    grid = ""
    if chk.grid is not None:
        grid = (
            ", the grid search's lower chi2 (on fixed points) is not a fit of its own window"
            if chk.grid_not_a_fit
            else ", the grid search agrees"
        )
    where = (
        f"a clean fit in the window X_max = {prim.X_max:g} (no clean fit in the paper's 0.1-0.2)"
        if outside
        else "a clean fit in the paper's windows"
    )
    return True, (f"{where}, chi2/n <= 2{grid}, the points hold enough runs and nu is bounded at 68 %{note}")
