"""The critical fit of Appendix B: :func:`fit_critical`, which returns a :class:`~.result.FitResult`.

Steps: the points the fit may use (:mod:`.selection`), start values (:mod:`.start`), the windowed LM fit
(:mod:`.window_fit`) scanned over (X_max, L_min) from several starts, the primary window and the paper's
uncertainty (the scatter over 0.1 <= X_max <= 0.2), profile and bootstrap intervals (:mod:`.intervals`), the
grid search (:mod:`.grid`), the L_min drift, an optional correction to scaling (:mod:`.correction`) and the
model-light collapse check (:mod:`.collapse`) in the primary window. Tables in, results out: a sweep's runs
come from ``grainshear.sweep.load_results``. Every quantity is dimensionless (L in D).

References
----------
Clark et al., Phys. Rev. E 97, 062901 (2018): Eq. (7), Appendix B (Figs. 7-9).
"""

from __future__ import annotations

import logging
import math

import numpy as np
import pandas as pd

from ..errors import ParameterError
from .collapse import houdayer_hartmann
from .correction import check_omega, fit_with_correction
from .grid import _check_shape, _default_bounds, _grid_search
from .intervals import bootstrap_intervals, bootstrap_refits, profile_intervals
from .points import load_points
from .result import FitResult
from .scaling import scaling_variable
from .scan import _clean, _data_needed, _drift, _fit_window_multi, _one_sided, _rank, _union, _weighted_sd
from .selection import DEFAULT_CENSORED_SHARE, DEFAULT_KS_ALPHA, select_points, selection_rule
from .start import start_candidates
from .window_fit import (
    _NAMES,
    DEFAULT_X_MAX,
    MIN_POINTS,
    N_PARAMS,
    _check_window_args,
    _Data,
    _fit_window,
    _values_errors,
    _WindowFit,
)

__all__ = ["FitResult", "fit_critical"]

log = logging.getLogger(__name__)

#: largest chi2/n of a fit accepted as good when choosing the primary window: the paper calls chi2/n ~ 1.5
#: "nearly independent of L_min" and good, and chi2/n > 2.5 "a poor fit" (App. B)
GOOD_CHI2_PER_DOF = 2.0
#: the X_max range whose scatter gives the paper's uncertainty (App. B)
PAPER_X_RANGE = (0.1, 0.2)
_CRIT = ("sigma_c", "nu", "beta_over_nu")


def fit_critical(
    source,
    *,
    X_max=DEFAULT_X_MAX,
    L_min=None,
    primary: tuple | None = None,
    initial: tuple | None = None,
    bounds: dict | None = None,
    n_bootstrap: int | None = 0,
    grid: bool = True,
    grid_shape=(31, 29, 29),
    seed: int = 0,
    value: str | None = None,
    max_iter: int = 20,
    select: bool = True,
    ks_alpha: float = DEFAULT_KS_ALPHA,
    censored_share: float = DEFAULT_CENSORED_SHARE,
    omega=None,
    collapse_check: bool = True,
    strict: bool = False,
    intervals: bool = True,
) -> FitResult:
    """Fit Sigma_c, nu and beta/nu to Y = <gamma_ms>^-1 as Appendix B does, with the paper's error and checks.

    Parameters
    ----------
    source : pandas.DataFrame, str or os.PathLike
        Points (columns L, sigma, y, y_err), runs (L, sigma, gamma_ms or delta_ms, censored; a sweep's table
        from ``grainshear.sweep.load_results(path)``), or a CSV of either; see :func:`load_points`.
    X_max : sequence of float, optional
        Window half-widths in X = |Sigma - Sigma_c|/Sigma_c to scan (default the paper's 0.1, 0.15, 0.2, 0.3).
    L_min : sequence of float, optional, in D
        Smallest sizes to scan. Default: every measured L, as long as the window keeps at least
        2 x 7 = 14 points.
    primary : (X_max, L_min), optional
        The window whose fit gives the best values. Default: among the clean fits (interior, settled, points
        on both sides of Sigma_c) with 0.1 <= X_max <= 0.2 and chi2/n <= 2, the largest X_max with the
        smallest L_min (the most points); if none is that good, the one with the lowest chi2/n, with a
        warning; if no clean fit is in that range, the best other one, reported in ``fallback`` (and
        ``reliable`` False).
    initial : (sigma_c, nu, beta_over_nu), optional
        Starting values for every window. Default: several, tried in turn (step 1 of App. B; see the Notes).
    bounds : dict, optional
        Physical box ``{"sigma_c": (lo, hi), "nu": (lo, hi), "beta_over_nu": (lo, hi)}`` (defaults: Sigma_c
        over the interior of the measured Sigma values, nu in (0.5, 4), beta/nu in (-1, 3)). LM runs
        unbounded; a solution outside the box is refitted inside it and reported as at a bound. It is also the
        grid's box.
    n_bootstrap : int or None, optional
        Resamplings of the runs within each point for the bootstrap intervals and ``bootstrap_err`` (needs
        runs, not points), each refitted on the primary window's points. 0 skips it; None means 200 when the
        source holds runs and 0 otherwise.
    grid : bool, optional
        Run the brute-force grid search in the primary window as the global-minimum check.
    grid_shape : 3 ints, optional
        Coarse grid of the search in (Sigma_c, nu, beta/nu); refined twice around its minimum.
    seed : int, optional
        Seed of the bootstrap.
    value : str, optional
        Observable column of a run table (``gamma_ms``, ``delta_ms``).
    max_iter : int, optional
        Most re-selections of a window as Sigma_c moves.
    select : bool, optional
        Leave out the points whose mean is untrustworthy (:mod:`~grainshear.analysis.selection`): runs that
        reject the exponential form (KS p < ``ks_alpha``; needs runs) or censored runs carrying more than
        ``censored_share`` of the point's total strain. They are listed in ``points_excluded``.
    ks_alpha, censored_share : float, optional
        The thresholds of the two tests (defaults 0.01 and 0.5).
    omega : None, float or "fit", optional
        Also fit Y = L^(-beta/nu) (1 + b L^(-omega)) g(u) in the primary window, omega given or fitted
        (``correction``).
    collapse_check : bool, optional
        Minimise the Houdayer-Hartmann collapse quality in the primary window (``collapse_check``).
    intervals : bool, optional
        Compute the profile-chi^2 intervals (False: ``ci68``/``ci95`` come from the bootstrap alone, or are
        None without one; for speed when only the best values are wanted).
    strict : bool, optional
        Raise instead of falling back to a window the paper would not use (outside 0.1 <= X_max <= 0.2, at a
        bound, unsettled or one-sided); the message names the data that would fix it.

    Returns
    -------
    FitResult

    Raises
    ------
    ParameterError
        Bad input (see :func:`load_points`), bad options, or no window with enough points to fit.

    Notes
    -----
    Model (Eq. 7 in its single-branch form): ln Y = -(beta/nu) ln L + a0 + a1 u + a2 u^2 + a3 u^3 with
    u = (Sigma - Sigma_c) L^(1/nu). The residuals are (ln Y_i - model_i) / (e_Y,i / Y_i).

    Why ln Y and not Y: (i) the paper's step 1 fits the cubic to ln(Y L^(beta/nu)), so step 2 stays in the
    same space; (ii) for exponential ensembles the relative error e_Y/Y ~ 1/sqrt(n) hardly depends on the
    sample, whereas e_Y itself grows with the sample's own Y, so weighting Y by e_Y would pull the fit towards
    downward fluctuations; (iii) the cubic's coefficients enter linearly, which makes the grid search exact.
    To first order in e_Y/Y (7 % for 200 runs) this chi^2 equals the paper's chi^2 = sum (Delta_i / e_i)^2.

    Steps (App. B and issue 5):

    0. the points whose mean is untrustworthy are left out (``select``);
    1. start values (:mod:`~grainshear.analysis.start`): where the curves ln(Y L^(beta/nu)) of consecutive L
       cross, a collapse on coarse grids, and the centre of the box, each kept off the box's edges; each is
       tried on the widest paper window and the best goes first; every window falls back on the others when
       its fit is at a bound, unsettled or one-sided (the paper found its start by eye);
    2. Levenberg-Marquardt over the seven parameters (``scipy.optimize.least_squares(method="lm")``, analytic
       Jacobian), chi^2/n with n = points - 7, covariance (J^T J)^-1 multiplied by chi^2/n when that
       exceeds 1;
    3. the window X < X_max, L >= L_min re-selected at the fitted Sigma_c and refitted until it no longer
       changes (a window that cycles between point sets keeps the cycle's best fit, and is reported);
    4. the uncertainty as the paper states it; 68 % and 95 % intervals from the profile of chi^2 and from the
       bootstrap percentiles (failed refits counted), reported as their union; the grid search, the L_min
       drift, the correction to scaling and the Houdayer-Hartmann collapse on the primary window's points.
    """
    X_list = tuple(float(x) for x in np.atleast_1d(np.asarray(X_max, dtype=float)))
    if not X_list:
        raise ParameterError("X_max must list at least one window half-width")
    L_list = None if L_min is None else tuple(float(v) for v in np.atleast_1d(np.asarray(L_min, dtype=float)))
    _check_window_args(X_list, L_list)
    if n_bootstrap is not None and int(n_bootstrap) < 0:
        raise ParameterError(f"n_bootstrap must be >= 0 (got {n_bootstrap})")
    if int(max_iter) < 1:
        raise ParameterError(f"max_iter must be >= 1 (got {max_iter})")
    shape = _check_shape(grid_shape)
    omega = check_omega(omega)
    ks = ks_alpha if select else None
    share = censored_share if select else None
    pts_all, runs, notes = load_points(source, value)
    keep, excluded = select_points(pts_all, runs, ks_alpha=ks, censored_share=share, seed=seed)
    rule = selection_rule(ks, share)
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
    d = _Data.from_points(pts)
    bnds = _default_bounds(d, bounds)
    init = None
    if initial is not None:
        init = np.asarray(initial, dtype=float)
        if init.shape != (3,) or not np.all(np.isfinite(init)) or init[1] <= 0 or init[0] <= 0:
            raise ParameterError(f"initial must be (sigma_c > 0, nu > 0, beta_over_nu), finite (got {init})")
    if n_bootstrap is None:
        n_bootstrap = 200 if runs is not None else 0
    Ls = np.unique(d.L)
    L_scan = tuple(Ls) if L_list is None else L_list

    if primary is not None:
        try:
            pX, pL = float(primary[0]), float(primary[1])
        except (TypeError, ValueError, IndexError) as exc:
            raise ParameterError(f"primary must be (X_max, L_min) (got {primary!r})") from exc
        if not (any(abs(pX - x) < 1e-12 for x in X_list) and any(abs(pL - v) < 1e-12 for v in L_scan)):
            raise ParameterError(
                f"primary window X_max={pX:g}, L_min={pL:g} is not in the scan (X_max in {list(X_list)}, "
                f"L_min in {[float(v) for v in L_scan]})"
            )

    # 1. start values: the given ones, else the crossing of the curves, the collapse, the box's centre
    starts: list[tuple[str, np.ndarray]]
    if init is not None:
        starts = [("initial", init)]
    else:
        starts = start_candidates(d, float(Ls[0]), bnds)
        # try each once on the widest paper window; the one with the best fit goes first everywhere
        X_ref = max(
            [x for x in X_list if PAPER_X_RANGE[0] - 1e-12 <= x <= PAPER_X_RANGE[1] + 1e-12] or X_list
        )
        trial = [
            (_fit_window(d, X_ref, float(Ls[0]), st, bnds, int(max_iter)), name, st) for name, st in starts
        ]
        order = sorted(range(len(trial)), key=lambda i: _rank(d, trial[i][0]))
        starts = [starts[i] for i in order]

    # 2-3. every window, from the starts in turn until one gives a clean fit
    fits: list[_WindowFit] = []
    for X in X_list:
        for Lm in L_scan:
            n0 = int(d.window(starts[0][1][0], X, Lm).sum())
            if L_list is None and n0 < MIN_POINTS and Lm > Ls[0]:
                # larger L_min only removes points: stop this X_max's scan here
                fits.append(_WindowFit(X, Lm, f"too few points ({n0} < {MIN_POINTS})"))
                break
            fits.append(_fit_window_multi(d, X, Lm, starts, bnds, int(max_iter)))
    windows = pd.DataFrame([w.row(d) for w in fits])
    ok = [w for w in fits if w.status == "ok"]
    if not ok:
        sc_guess = float(starts[0][1][0])
        raise ParameterError(
            f"no window has enough points to fit {N_PARAMS} parameters (each needs >= {MIN_POINTS} points): "
            + "; ".join(f"X_max={w.X_max:g}, L_min={w.L_min:g}: {w.status}" for w in fits)
            + f". What would fix it: {_data_needed(d, sc_guess, max(X_list), float(min(L_scan)))}"
            + (f" ({len(excluded)} point(s) were left out by the selection rule)" if excluded else "")
        )
    few: list[str] = []
    one_sided: list[str] = []
    bound: list[str] = []
    unsettled: list[str] = []
    failed: list[str] = []
    for w in fits:
        tag = f"(X_max={w.X_max:g}, L_min={w.L_min:g})"
        if w.status != "ok":
            (few if w.status.startswith("too few") else failed).append(f"{tag}: {w.status}")
            continue
        if _one_sided(d, w):
            one_sided.append(tag)
        if w.lm.at_bound:
            bound.append(f"{tag} ({', '.join(w.lm.at_bound)})")
        if not w.settled:
            unsettled.append(tag)
    if few:
        warn.append(f"too few points (< {MIN_POINTS}) in {len(few)} window(s), not fitted: " + "; ".join(few))
    if failed:
        warn.append("fit failed in: " + "; ".join(failed))
    if one_sided:
        warn.append(
            "no points on one side of Sigma_c in window(s) "
            + ", ".join(one_sided)
            + "; excluded from the scatter"
        )
    if bound:
        warn.append(
            "fit at a parameter bound in window(s) " + ", ".join(bound) + "; excluded from the scatter"
        )
    if unsettled:
        warn.append(
            "the window did not settle as Sigma_c moved (it cycles between point sets; the "
            "cycle's best fit is kept) in " + ", ".join(unsettled) + "; excluded from the scatter"
        )

    # the primary window: the paper's range, clean fits only, unless nothing else exists (then say so)
    lo, hi = PAPER_X_RANGE

    def in_range(w):
        return lo - 1e-12 <= w.X_max <= hi + 1e-12

    clean = [w for w in ok if _clean(d, w)]
    clean_paper = [w for w in clean if in_range(w)]
    fallback = None
    if primary is not None:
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
            fallback = (
                f"{what}: the best values come from (X_max={prim.X_max:g}, L_min={prim.L_min:g}), which the "
                f"paper would not use; {_data_needed(d, float(prim.lm.x[0]), hi, float(prim.L_min))}"
            )
            warn.append("fallback: " + fallback)
            if strict:
                raise ParameterError(f"strict: {fallback}")
    scatter_pool = list(clean_paper) or list(clean) or [prim]
    if len(scatter_pool) < 2:
        warn.append("only one window in the paper's range fitted: the error has no scatter part")

    vals, lm_err = _values_errors(prim.lm)
    per_w = [_values_errors(w.lm) for w in scatter_pool]
    scatter = {n: _weighted_sd([v[n] for v, _ in per_w], [e[n] for _, e in per_w]) for n in _NAMES}
    typical = {n: float(np.median([e[n] for _, e in per_w])) for n in _NAMES}
    err = {n: scatter[n] + typical[n] for n in _NAMES}
    dof = prim.lm.n - N_PARAMS
    chi2n = prim.lm.chi2 / dof

    # 4. intervals: the profile of chi^2 on the primary window's points, and the bootstrap over runs
    best3 = prim.lm.x[:3]
    prof = None
    if intervals:
        prof, _ = profile_intervals(
            d, prim.sel, best3, np.array([lm_err[n] for n in _CRIT]), prim.lm.chi2, dof, bnds
        )
    boot_err, n_ok, n_failed, n_bound, boot_ci = None, 0, 0, 0, None
    if n_bootstrap and runs is None:
        warn.append("n_bootstrap ignored: the source held points, not runs, so there is nothing to resample")
        n_bootstrap = 0
    elif n_bootstrap:
        samples, n_failed, n_bound = bootstrap_refits(
            runs, pts, prim.sel, prim.lm.x, bnds, int(n_bootstrap), seed
        )
        good_rows = np.all(np.isfinite(samples), axis=1)
        n_ok = int(good_rows.sum())
        if n_ok >= 2:
            boot_err = {n: float(v) for n, v in zip(_NAMES, samples[good_rows].std(axis=0, ddof=1))}
        boot_ci = bootstrap_intervals(samples[:, :3], int(n_bootstrap))
        if n_failed or n_bound:
            warn.append(
                f"bootstrap: {n_failed} of {n_bootstrap} refits failed (counted beyond both ends of the "
                f"percentile intervals) and {n_bound} ended at a bound of the box (kept there)"
            )

    def pick(level: str, n: str):
        a = None if prof is None else prof[level][n]
        b = None if boot_ci is None else boot_ci[level][n]
        if a is None:
            return None if b is None else b.as_list()
        return _union(a, b)

    ci68 = {n: pick("68", n) for n in _CRIT}
    ci95 = {n: pick("95", n) for n in _CRIT}
    method = " and ".join(
        m for m, src in (("profile chi^2", prof), ("bootstrap percentiles", boot_ci)) if src is not None
    )
    method = (method + (" (their union)" if prof is not None and boot_ci is not None else "")) or "none"
    open_ends = [
        n
        for n in _CRIT
        if (prof is not None and (prof["95"][n].open_low or prof["95"][n].open_high))
        or (ci95[n] is not None and None in ci95[n])
    ]
    if open_ends:
        warn.append(
            "the 95 % interval of " + ", ".join(open_ends) + " reaches the search box (or is unbounded): "
            "the data do not bound it"
        )

    g_res = None
    grid_disagrees = False
    if grid:
        # the same points as the primary LM fit, so that both minimise the same chi^2 (see grid_search)
        g_res = _grid_search(d, prim.sel, prim.X_max, prim.L_min, bnds, shape, refine=2, fixed=True)
        if g_res.at_edge:
            warn.append(f"grid search: minimum on the edge of the box in {', '.join(g_res.at_edge)}")
        # a grid minimum lower by more than Delta chi^2 = 1 than LM's means LM stopped in a local minimum
        if (g_res.chi2_per_dof - chi2n) * dof < -1.0:
            grid_disagrees = True
            warn.append(
                f"grid search found chi2/n = {g_res.chi2_per_dof:.4g} at (Sigma_c, nu, beta/nu) = "
                f"({g_res.sigma_c:.4g}, {g_res.nu:.4g}, {g_res.beta_over_nu:.4g}), below LM's {chi2n:.4g}: "
                "LM may have stopped in a local minimum"
            )

    drift = _drift(windows, prim.X_max)
    okd = drift[drift["status"] == "ok"]
    if len(okd) >= 2:
        first, last = okd.iloc[0], okd.iloc[-1]
        moved = [
            n for n in _CRIT if abs(last[n] - first[n]) > 2 * math.hypot(first[f"{n}_err"], last[f"{n}_err"])
        ]
        if moved:
            warn.append(
                f"L_min drift at X_max = {prim.X_max:g}: "
                + ", ".join(f"{n} {first[n]:.4g} -> {last[n]:.4g}" for n in moved)
                + f" as L_min goes {first['L_min']:g} -> {last['L_min']:g} (more than 2 sigma): corrections "
                "to scaling, or small sizes outside the scaling regime"
            )

    corr = None
    if omega is not None:
        corr = fit_with_correction(d, prim.sel, prim.lm.x, omega, bnds)
        if corr.get("at_bound"):
            warn.append(
                f"the fit with a correction to scaling ends at a bound in {', '.join(corr['at_bound'])}: these "
                "data cannot separate the correction from beta/nu (fix omega, or add sizes)"
            )
        elif "error" in corr:
            warn.append(f"correction to scaling: {corr['error']}")
    cc = houdayer_hartmann(d, prim.sel, best3, bnds) if collapse_check else None
    if cc is not None:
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

    reliable = (
        _clean(d, prim)
        and in_range(prim)
        and chi2n <= GOOD_CHI2_PER_DOF
        and not grid_disagrees
        and not open_ends
    )
    sc, nu, b = best3
    p = pts_all[["sigma", "L", "y", "y_err"]].copy()
    p["u"] = scaling_variable(p["sigma"], p["L"], sc, nu)
    p["X"] = np.abs(p["sigma"] - sc) / sc
    in_win = np.zeros(len(pts_all), dtype=bool)
    in_win[np.flatnonzero(keep)] = prim.sel
    p["in_window"] = in_win
    reason = {(e["sigma"], e["L"]): e["reason"] for e in excluded}
    p["excluded"] = [reason.get((float(s_), int(L_)), "") for s_, L_ in zip(p["sigma"], p["L"])]
    for extra in ("n", "n_censored", "flag_censored"):
        if extra in pts_all.columns:
            p[extra] = pts_all[extra].to_numpy()
    log.info(
        "fit_critical: Sigma_c = %.4g +- %.2g, nu = %.3g +- %.2g, beta/nu = %.3g +- %.2g (chi2/n = %.3g)",
        sc,
        err["sigma_c"],
        nu,
        err["nu"],
        b,
        err["beta_over_nu"],
        chi2n,
    )
    start_used = dict(zip(_CRIT, (float(v) for v in dict(starts)[prim.start or starts[0][0]])))
    start_info = {
        "method": prim.start or starts[0][0],
        **start_used,
        "candidates": [{"method": nm, **dict(zip(_CRIT, (float(v) for v in st)))} for nm, st in starts],
    }
    return FitResult(
        sigma_c=float(sc),
        sigma_c_err=err["sigma_c"],
        nu=float(nu),
        nu_err=err["nu"],
        beta_over_nu=float(b),
        beta_over_nu_err=err["beta_over_nu"],
        beta=float(vals["beta"]),
        beta_err=err["beta"],
        coeffs=tuple(float(v) for v in prim.lm.x[3:]),
        chi2_per_dof=float(chi2n),
        n_points=int(prim.lm.n),
        dof=int(dof),
        X_max=float(prim.X_max),
        L_min=float(prim.L_min),
        lm_err=lm_err,
        scatter=scatter,
        bootstrap_err=boot_err,
        n_bootstrap=int(n_ok),
        covariance=prim.lm.cov,
        windows=windows,
        points=p,
        grid=g_res,
        warnings=tuple(warn),
        ci68=ci68,
        ci95=ci95,
        interval_method=method,
        profile_ci=prof,
        bootstrap_ci=boot_ci,
        n_bootstrap_total=int(n_bootstrap or 0),
        n_bootstrap_failed=int(n_failed),
        n_bootstrap_at_bound=int(n_bound),
        at_bound=tuple(prim.lm.at_bound),
        settled=bool(prim.settled),
        fallback=fallback,
        reliable=bool(reliable),
        start=start_info,
        points_excluded=tuple(excluded),
        selection_rule=rule,
        lmin_drift=drift,
        correction=corr,
        collapse_check=cc,
        bounds=tuple(bnds),
    )
