"""The first steps of the critical fit (App. B): the points it may use (:func:`fit_input`), every window
fitted (:func:`scan_windows`) and the primary window with the paper's uncertainty (:func:`choose_window`).
:mod:`.critical` runs them with the later ones (:mod:`.checks`). Dimensionless (L in D).
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..errors import ParameterError
from .grid import default_bounds
from .options import FitOptions
from .points import load_points
from .scan import (
    data_needed,
    fit_window_multi,
    is_clean,
    is_one_sided,
    rank_fit,
    weighted_sd,
)
from .selection import select_points, selection_rule
from .start import start_candidates
from .window_fit import MIN_POINTS, N_PARAMS, PARAM_NAMES, FitData, WindowFit, fit_window, values_errors

__all__ = [
    "GOOD_CHI2_PER_DOF",
    "PAPER_X_RANGE",
    "Choice",
    "FitInput",
    "WindowScan",
    "choose_window",
    "fit_input",
    "scan_windows",
]

log = logging.getLogger(__name__)

#: largest chi2/n of a fit accepted as good when choosing the primary window: the paper calls chi2/n ~ 1.5
#: "nearly independent of L_min" and good, and chi2/n > 2.5 "a poor fit" (App. B)
GOOD_CHI2_PER_DOF = 2.0
#: the X_max range whose scatter gives the paper's uncertainty (App. B)
PAPER_X_RANGE = (0.1, 0.2)
_CRIT = ("sigma_c", "nu", "beta_over_nu")
#: the 97.5 % point of the standard normal (Wald intervals of the corrected fit)
_Z = {"68": 1.0, "95": 1.959963984540054}


def _in_range(w: WindowFit) -> bool:
    lo, hi = PAPER_X_RANGE
    return lo - 1e-12 <= w.X_max <= hi + 1e-12


@dataclass(frozen=True, eq=False)
class FitInput:
    """Step 0: the points (all, and those kept), the runs, the selection, the fit's data and search box.
    ``warnings`` say what a reader of the numbers must know; ``details`` are the fit's bookkeeping."""

    points: pd.DataFrame
    runs: pd.DataFrame | None
    keep: np.ndarray
    excluded: tuple
    rule: str
    kept: pd.DataFrame
    data: FitData
    bounds: tuple
    n_bootstrap: int
    warnings: tuple = ()
    details: tuple = ()


def fit_input(source, options: FitOptions | None = None) -> FitInput:
    """Step 0: read and check the source (:func:`~.points.load_points`), leave out the untrustworthy points
    (:func:`~.selection.select_points`), and set the search box. Raises ParameterError when too few remain."""
    o = options or FitOptions()
    ks = o.ks_alpha if o.select else None
    share = o.censored_share if o.select else None
    few = o.min_runs if o.select else None
    pts_all, runs, notes = load_points(source, o.value, few)
    keep, excluded = select_points(
        pts_all, runs, ks_alpha=ks, censored_share=share, min_runs=few, seed=o.seed
    )
    rule = selection_rule(ks, share, few)
    pts = pts_all[keep].reset_index(drop=True)
    warn = list(notes)
    if excluded:
        by: dict[str, list[str]] = {}
        for e in excluded:
            by.setdefault(e["reason"], []).append(f"(sigma={e['sigma']:g}, L={e['L']})")
        warn.append(
            f"{len(excluded)} point(s) left out of the fit ({rule}): "
            + "; ".join(f"{r}: {', '.join(v)}" for r, v in by.items())
        )
    if pts["L"].nunique() < 2 or pts["sigma"].nunique() < 2:
        raise ParameterError(
            f"after the selection ({rule}) {len(pts)} point(s) remain, at {pts['L'].nunique()} size(s) and "
            f"{pts['sigma'].nunique()} Sigma value(s): too few to fit; {len(excluded)} point(s) were left out "
            "(select=False, or grainshear fit --keep-all-points, uses them anyway)"
        )
    d = FitData.from_points(pts)
    if o.u_max is not None:
        d = dataclasses.replace(d, u_max=float(o.u_max))
    n_boot = o.n_bootstrap
    details = []
    if n_boot is None:
        n_boot = 200 if runs is not None else 0
    elif n_boot and runs is None:
        details.append(
            "n_bootstrap ignored: the source held points, not runs, so there is nothing to resample"
        )
        n_boot = 0
    return FitInput(
        points=pts_all,
        runs=runs,
        keep=keep,
        excluded=tuple(excluded),
        rule=rule,
        kept=pts,
        data=d,
        bounds=default_bounds(d, None if o.bounds is None else dict(o.bounds)),
        n_bootstrap=int(n_boot),
        warnings=tuple(warn),
        details=tuple(details),
    )


@dataclass(frozen=True, eq=False)
class WindowScan:
    """Steps 1-3: the start values tried (best first), every window's fit, the scan as a table, the X_max
    scanned (``extended``: the wider :attr:`FitOptions.extend_X_max` had to be added)."""

    starts: list
    fits: list
    windows: pd.DataFrame
    X_max: tuple
    L_scan: tuple
    extended: bool = False
    details: tuple = ()

    @property
    def ok(self) -> list:
        """The windows that were fitted."""
        return [w for w in self.fits if w.status == "ok"]


def _starts(d: FitData, inp: FitInput, X_list: tuple, o: FitOptions) -> list:
    if o.initial is not None:
        return [("initial", np.asarray(o.initial, dtype=float))]
    Ls = np.unique(d.L)
    starts = start_candidates(d, float(Ls[0]), inp.bounds)
    # try each once on the widest paper window; the one with the best fit goes first everywhere
    lo, hi = PAPER_X_RANGE
    X_ref = max([x for x in X_list if lo - 1e-12 <= x <= hi + 1e-12] or X_list)
    trial = [(fit_window(d, X_ref, float(Ls[0]), st, inp.bounds, o.max_iter), st) for _, st in starts]
    order = sorted(range(len(trial)), key=lambda i: rank_fit(d, trial[i][0]))
    return [starts[i] for i in order]


def _scan(d: FitData, inp: FitInput, X_list: tuple, L_scan: tuple, starts, o: FitOptions) -> list:
    Ls = np.unique(d.L)
    fits: list[WindowFit] = []
    for X in X_list:
        for Lm in L_scan:
            n0 = int(d.window(starts[0][1][0], X, Lm, starts[0][1][1]).sum())
            if o.L_min is None and n0 < MIN_POINTS and Lm > Ls[0]:
                # larger L_min only removes points: stop this X_max's scan here
                fits.append(WindowFit(X, Lm, f"too few points ({n0} < {MIN_POINTS})"))
                break
            fits.append(fit_window_multi(d, X, Lm, starts, inp.bounds, o.max_iter))
    return fits


def scan_windows(inp: FitInput, options: FitOptions | None = None, starts=None) -> WindowScan:
    """Steps 1-3: start values (:func:`~.start.start_candidates`, the best on the widest paper window first),
    then every window X < X_max, L >= L_min fitted from the starts in turn (:func:`~.scan.fit_window_multi`).
    When none can be fitted, the wider :attr:`FitOptions.extend_X_max` are scanned too; when still none,
    a ParameterError names what the data lack. ``starts`` (a list of (name, (Sigma_c, nu, beta/nu)), tried
    in that order) replaces the start values: the restart from the grid search's minimum uses it."""
    o = options or FitOptions()
    d = inp.data
    L_scan = tuple(np.unique(d.L)) if o.L_min is None else o.L_min
    X_list = o.X_max
    starts = _starts(d, inp, X_list, o) if starts is None else list(starts)
    fits = _scan(d, inp, X_list, L_scan, starts, o)
    extended = False
    wider = tuple(x for x in o.extend_X_max if x > max(X_list) + 1e-12)
    if not any(w.status == "ok" for w in fits) and wider:
        X_list, extended = X_list + wider, True
        fits += _scan(d, inp, wider, L_scan, starts, o)
    if not any(w.status == "ok" for w in fits):
        sc_guess = float(starts[0][1][0])
        raise ParameterError(
            f"no window has enough points to fit {N_PARAMS} parameters (each needs >= {MIN_POINTS} points): "
            + "; ".join(f"X_max={w.X_max:g}, L_min={w.L_min:g}: {w.status}" for w in fits)
            + f". What would fix it: {data_needed(d, sc_guess, max(X_list), float(min(L_scan)))}"
            + (f" ({len(inp.excluded)} point(s) were left out by the selection rule)" if inp.excluded else "")
        )
    details = []
    groups: dict[str, list[str]] = {"few": [], "failed": [], "one_sided": [], "bound": [], "unsettled": []}
    for w in fits:
        tag = f"(X_max={w.X_max:g}, L_min={w.L_min:g})"
        if w.status != "ok":
            groups["few" if w.status.startswith("too few") else "failed"].append(f"{tag}: {w.status}")
            continue
        if is_one_sided(d, w):
            groups["one_sided"].append(tag)
        if w.lm.at_bound:
            groups["bound"].append(f"{tag} ({', '.join(w.lm.at_bound)})")
        if not w.settled:
            groups["unsettled"].append(tag)
    text = {
        "few": f"too few points (< {MIN_POINTS}) in {{n}} window(s), not fitted: {{w}}",
        "failed": "fit failed in: {w}",
        "one_sided": "no points on one side of Sigma_c in window(s) {w}; excluded from the scatter",
        "bound": "fit at a parameter bound in window(s) {w}; excluded from the scatter",
        "unsettled": "the window did not settle as Sigma_c moved (it cycles between point sets; the cycle's "
        "best fit is kept) in {w}; excluded from the scatter",
    }
    for key, items in groups.items():
        if items:
            sep = "; " if key in ("few", "failed") else ", "
            details.append(text[key].format(n=len(items), w=sep.join(items)))
    windows = pd.DataFrame([w.row(d) for w in fits])
    return WindowScan(starts, fits, windows, X_list, L_scan, extended, tuple(details))


@dataclass(frozen=True, eq=False)
class Choice:
    """The primary window's fit, why it is a fallback (None when the paper would use it), the windows whose
    scatter enters the paper's uncertainty, and the values with their errors."""

    primary: WindowFit
    fallback: str | None
    scatter_pool: list
    values: dict
    lm_err: dict
    scatter: dict
    err: dict
    warnings: tuple = ()
    details: tuple = ()

    @property
    def chi2_per_dof(self) -> float:
        return self.primary.lm.chi2 / (self.primary.lm.n - N_PARAMS)


def choose_window(inp: FitInput, scan: WindowScan, options: FitOptions | None = None) -> Choice:
    """The primary window and the paper's uncertainty.

    Among the clean fits (interior, settled, points on both sides of Sigma_c) with 0.1 <= X_max <= 0.2 and
    chi2/n <= 2, the largest X_max with the smallest L_min; if none is that good, the one with the lowest
    chi2/n (said so); if no clean fit is in that range, the best other one, reported in ``fallback``
    (``strict``: a ParameterError instead). The error of each value: the weighted scatter over the clean paper
    windows plus their median LM standard deviation (the paper's)."""
    o = options or FitOptions()
    d = inp.data
    ok = scan.ok
    warn: list[str] = []
    details: list[str] = []
    clean = [w for w in ok if is_clean(d, w)]
    clean_paper = [w for w in clean if _in_range(w)]
    fallback = None
    if o.primary is not None:
        pX, pL = o.primary
        if not (
            any(abs(pX - x) < 1e-12 for x in scan.X_max) and any(abs(pL - v) < 1e-12 for v in scan.L_scan)
        ):
            raise ParameterError(
                f"primary window X_max={pX:g}, L_min={pL:g} is not in the scan (X_max in {list(scan.X_max)}, "
                f"L_min in {[float(v) for v in scan.L_scan]})"
            )
        cand = [w for w in ok if abs(w.X_max - pX) < 1e-12 and abs(w.L_min - pL) < 1e-12]
        if not cand:
            raise ParameterError(
                f"primary window X_max={pX:g}, L_min={pL:g} could not be fitted (see the windows table)"
            )
        prim = cand[0]
    else:
        pool = clean_paper or clean or ok
        good = [w for w in pool if w.lm.chi2 / (w.lm.n - N_PARAMS) <= GOOD_CHI2_PER_DOF]
        if good:
            prim = max(good, key=lambda w: (w.X_max, -w.L_min))
        else:
            prim = min(pool, key=lambda w: w.lm.chi2 / (w.lm.n - N_PARAMS))
            best = prim.lm.chi2 / (prim.lm.n - N_PARAMS)
            warn.append(
                f"no candidate window has chi2/n <= {GOOD_CHI2_PER_DOF:g} (best {best:.3g}): "
                "the scaling form with a cubic g does not describe these data within their errors; "
                "the best values come from the window with the lowest chi2/n"
            )
        if not clean_paper:
            what = (
                "the only clean fits have X_max outside 0.1-0.2"
                if clean
                else "no window gives a clean fit (each is at a bound of the box, unsettled or one-sided)"
            )
            if scan.extended:
                what = (
                    f"none of the windows X_max = {', '.join(f'{x:g}' for x in o.X_max)} could be fitted, so "
                    f"the wider X_max = {', '.join(f'{x:g}' for x in o.extend_X_max)} were scanned; {what}"
                )
            fallback = (
                f"{what}: the best values come from (X_max={prim.X_max:g}, L_min={prim.L_min:g}), which the "
                f"paper would not use; {data_needed(d, float(prim.lm.x[0]), PAPER_X_RANGE[1], float(prim.L_min))}"
            )
            warn.append("fallback: " + fallback)
            if o.strict:
                raise ParameterError(f"strict: {fallback}")
    pool_s = list(clean_paper) or list(clean) or [prim]
    if len(pool_s) < 2:
        details.append("only one window in the paper's range fitted: the error has no scatter part")
    vals, lm_err = values_errors(prim.lm)
    per_w = [values_errors(w.lm) for w in pool_s]
    scatter = {n: weighted_sd([v[n] for v, _ in per_w], [e[n] for _, e in per_w]) for n in PARAM_NAMES}
    typical = {n: float(np.median([e[n] for _, e in per_w])) for n in PARAM_NAMES}
    err = {n: scatter[n] + typical[n] for n in PARAM_NAMES}
    return Choice(prim, fallback, pool_s, vals, lm_err, scatter, err, tuple(warn), tuple(details))
