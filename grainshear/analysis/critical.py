"""The critical fit of Appendix B as a few public steps, and :func:`fit_critical`, which runs them in turn.

    inp = fit_input(source, options)          # 0. the points the fit may use, its data and search box
    scan = scan_windows(inp, options)         # 1-3. start values, every window (X_max, L_min) fitted
    choice = choose_window(inp, scan, options)  # the primary window and the paper's uncertainty
    ivs = interval_estimates(inp, choice, options)  # 4. profile and bootstrap 68 % / 95 % intervals
    chk = run_checks(inp, scan, choice, ivs, options)  # grid search, L_min drift, correction, collapse
    scan, choice, ivs, chk = restart_from_grid(inp, scan, choice, ivs, chk, options)  # LM's local minimum
    result = assemble(inp, scan, choice, ivs, chk, options)  # a FitResult, its reliability and warnings

The options are one frozen, checked :class:`~.options.FitOptions`. Tables in, results out: a sweep's runs come
from ``grainshear.sweep.load_results``. Every quantity is dimensionless (L in D).

References
----------
Clark et al., Phys. Rev. E 97, 062901 (2018): Eq. (7), Appendix B (Figs. 7-9).
"""

from __future__ import annotations

import dataclasses
import logging
import math

import numpy as np

from .checks import Checks, Intervals, interval_estimates, reliability, run_checks, wald_intervals
from .options import FitOptions
from .result import FitResult
from .scaling import scaling_variable
from .steps import (
    GOOD_CHI2_PER_DOF,
    PAPER_X_RANGE,
    Choice,
    FitInput,
    WindowScan,
    choose_window,
    fit_input,
    scan_windows,
)
from .window_fit import N_PARAMS, PARAM_NAMES

__all__ = [
    "GOOD_CHI2_PER_DOF",
    "PAPER_X_RANGE",
    "Checks",
    "Choice",
    "FitInput",
    "FitOptions",
    "FitResult",
    "Intervals",
    "WindowScan",
    "assemble",
    "choose_window",
    "fit_critical",
    "fit_input",
    "interval_estimates",
    "restart_from_grid",
    "run_checks",
    "scan_windows",
]

log = logging.getLogger(__name__)
_CRIT = ("sigma_c", "nu", "beta_over_nu")


def restart_from_grid(
    inp: FitInput,
    scan: WindowScan,
    choice: Choice,
    ivs: Intervals,
    chk: Checks,
    options: FitOptions | None = None,
) -> tuple[WindowScan, Choice, Intervals, Checks]:
    """When the grid search found a lower chi^2 than LM on the primary window's points, every window fitted
    again with the grid's minimum tried first.

    The grid holds the primary window's points fixed while it moves Sigma_c; a fit re-selects the window at its
    own Sigma_c. So the grid's minimum is a fit only if LM started there, re-selecting as it goes, stays lower:
    then the steps again from there replace the first ones (said in the details). When LM returns to the first
    fit (or to a worse one), the grid's minimum lies at a Sigma_c whose own window holds other points: the
    first fit stands and the grid's finding goes to the details, not to the warnings and the reliability
    flag. Start values given by hand (:attr:`FitOptions.initial`) are never replaced."""
    o = options or FitOptions()
    if not chk.grid_disagrees or chk.grid is None or o.initial is not None:
        return scan, choice, ivs, chk
    g = chk.grid
    x = np.array([g.sigma_c, g.nu, g.beta_over_nu], dtype=float)
    scan2 = scan_windows(inp, o, starts=[("grid", x), *list(scan.starts)])
    choice2 = choose_window(inp, scan2, o)
    p1, p2 = choice.primary, choice2.primary
    moved = not np.allclose(p2.lm.x[:3], p1.lm.x[:3], rtol=1e-4, atol=1e-6)
    if moved and choice2.chi2_per_dof < choice.chi2_per_dof:
        ivs2 = interval_estimates(inp, choice2, o)
        chk2 = run_checks(inp, scan2, choice2, ivs2, o)
        note = (
            f"LM had stopped in a local minimum in (X_max={p1.X_max:g}, L_min={p1.L_min:g}) (chi2/n "
            f"{choice.chi2_per_dof:.4g}; the grid search found {g.chi2_per_dof:.4g}): every window was fitted "
            f"again from the grid's minimum first; the primary window is (X_max={p2.X_max:g}, "
            f"L_min={p2.L_min:g}), chi2/n {choice2.chi2_per_dof:.4g}"
        )
        return scan2, choice2, ivs2, dataclasses.replace(chk2, details=(*tuple(chk2.details), note))
    note = (
        f"the grid search found chi2/n = {g.chi2_per_dof:.4g} at (Sigma_c, nu, beta/nu) = ({g.sigma_c:.4g}, "
        f"{g.nu:.4g}, {g.beta_over_nu:.4g}) on the primary window's points held fixed, below LM's "
        f"{choice.chi2_per_dof:.4g}; LM started there, re-selecting the window at its own Sigma_c, returns to "
        "this fit (or a worse one), so that minimum is not a fit of its own window"
    )
    warnings = tuple(w for w in chk.warnings if not w.startswith("grid search found chi2/n"))
    return (
        scan,
        choice,
        ivs,
        dataclasses.replace(
            chk,
            grid_disagrees=False,
            grid_not_a_fit=True,
            warnings=warnings,
            details=(*tuple(chk.details), note),
        ),
    )


def assemble(
    inp: FitInput,
    scan: WindowScan,
    choice: Choice,
    ivs: Intervals,
    chk: Checks,
    options: FitOptions | None = None,
) -> FitResult:
    """The :class:`~.result.FitResult` of the steps: the corrected fit's values when the data ask for the
    correction (the uncorrected ones in ``uncorrected``), the reliability and its sentence, the warnings (what a
    reader of the numbers must know) and the details (the fit's bookkeeping: ``--verbose``)."""
    o = options or FitOptions()
    prim = choice.primary
    dof = prim.lm.n - N_PARAMS
    chi2n = choice.chi2_per_dof
    vals, err, lm_err = dict(choice.values), dict(choice.err), dict(choice.lm_err)
    ci68, ci95, prof, method, open_ends = ivs.ci68, ivs.ci95, ivs.profile, ivs.method, ivs.open_ends
    cov = prim.lm.cov
    uncorrected = None
    c = chk.correction
    if c is not None and chk.correction_kept:
        uncorrected = {
            **{n: float(vals[n]) for n in PARAM_NAMES},
            **{f"{n}_err": float(err[n]) for n in PARAM_NAMES},
            "ci95": ci95,
            "chi2_per_dof": float(chi2n),
        }
        _, lists, open_ends = wald_intervals(c, inp.bounds)
        ci68, ci95 = lists["68"], lists["95"]
        prof, method = None, "Wald (the corrected fit's covariance)"
        C = np.array(c["covariance"], dtype=float)
        cov = C
        for n in _CRIT:
            vals[n], err[n], lm_err[n] = c[n], c[f"{n}_err"], c[f"{n}_err"]
        vals["beta"] = c["beta_over_nu"] * c["nu"]
        g = np.array([0.0, c["beta_over_nu"], c["nu"]])
        err["beta"] = lm_err["beta"] = float(math.sqrt(max(g @ C[:3, :3] @ g, 0.0)))
    warn = list(inp.warnings) + list(choice.warnings) + list(chk.warnings)
    both = [n for n, (lo, hi) in open_ends.items() if lo and hi]
    one = {n: "low" if lo else "high" for n, (lo, hi) in open_ends.items() if not (lo and hi)}
    if both:
        warn.append(
            "the 95 % interval of " + ", ".join(both) + " reaches the search box on both sides (or is "
            "unbounded): the data do not bound it"
        )
    details = (
        list(inp.details) + list(scan.details) + list(choice.details) + list(ivs.details) + list(chk.details)
    )
    if one:
        details.append(
            "the 95 % interval reaches the search box at one end (open there): "
            + ", ".join(f"{n} ({side})" for n, side in one.items())
        )
    reliable, why = reliability(inp, scan, choice, ivs, chk, open_ends, ci68, ci95)
    sc, nu = prim.lm.x[:2]
    pts_all = inp.points
    p = pts_all[["sigma", "L", "y", "y_err"]].copy()
    p["u"] = scaling_variable(p["sigma"], p["L"], sc, nu)
    p["X"] = np.abs(p["sigma"] - sc) / sc
    in_win = np.zeros(len(pts_all), dtype=bool)
    in_win[np.flatnonzero(inp.keep)] = prim.sel
    p["in_window"] = in_win
    reason = {(e["sigma"], e["L"]): e["reason"] for e in inp.excluded}
    p["excluded"] = [reason.get((float(s_), int(L_)), "") for s_, L_ in zip(p["sigma"], p["L"])]
    for extra in ("n", "n_censored", "flag_censored"):
        if extra in pts_all.columns:
            p[extra] = pts_all[extra].to_numpy()
    log.info(
        "fit_critical: Sigma_c = %.4g +- %.2g, nu = %.3g +- %.2g, beta/nu = %.3g +- %.2g (chi2/n = %.3g)",
        vals["sigma_c"], err["sigma_c"], vals["nu"], err["nu"], vals["beta_over_nu"], err["beta_over_nu"], chi2n,
    )  # fmt: skip
    starts = scan.starts
    used = prim.start or starts[0][0]
    start_info = {
        "method": used,
        **dict(zip(_CRIT, (float(v) for v in dict(starts)[used]))),
        "candidates": [{"method": nm, **dict(zip(_CRIT, (float(v) for v in st)))} for nm, st in starts],
    }
    return FitResult(
        sigma_c=float(vals["sigma_c"]),
        sigma_c_err=float(err["sigma_c"]),
        nu=float(vals["nu"]),
        nu_err=float(err["nu"]),
        beta_over_nu=float(vals["beta_over_nu"]),
        beta_over_nu_err=float(err["beta_over_nu"]),
        beta=float(vals["beta"]),
        beta_err=float(err["beta"]),
        coeffs=tuple(float(v) for v in prim.lm.x[3:]),
        chi2_per_dof=float(chi2n),
        n_points=int(prim.lm.n),
        dof=int(dof),
        X_max=float(prim.X_max),
        L_min=float(prim.L_min),
        lm_err=lm_err,
        scatter=choice.scatter,
        bootstrap_err=ivs.bootstrap_err,
        n_bootstrap=int(ivs.n_ok),
        covariance=cov,
        windows=scan.windows,
        points=p,
        grid=chk.grid,
        warnings=tuple(warn),
        details=tuple(details),
        ci68=ci68,
        ci95=ci95,
        interval_method=method,
        profile_ci=prof,
        bootstrap_ci=ivs.bootstrap,
        n_bootstrap_total=int(ivs.n_total),
        n_bootstrap_failed=int(ivs.n_failed),
        n_bootstrap_at_bound=int(ivs.n_bound),
        at_bound=tuple(prim.lm.at_bound),
        settled=bool(prim.settled),
        fallback=choice.fallback,
        reliable=bool(reliable),
        reliability=why,
        start=start_info,
        points_excluded=inp.excluded,
        selection_rule=inp.rule,
        lmin_drift=chk.drift,
        correction=chk.correction,
        uncorrected=uncorrected,
        collapse_check=chk.collapse,
        bounds=tuple(inp.bounds),
        open_intervals=dict(open_ends),
        options=o,
    )


def fit_critical(source, options: FitOptions | None = None, **changes) -> FitResult:
    """Fit Sigma_c, nu and beta/nu to Y = <gamma_ms>^-1 as Appendix B does, with the paper's error and checks.

    Parameters
    ----------
    source : pandas.DataFrame, str or os.PathLike
        Points (columns L, sigma, y, y_err), runs (L, sigma, gamma_ms or delta_ms, censored; a sweep's table
        from ``grainshear.sweep.load_results(path)``), or a CSV of either; see :func:`~.points.load_points`.
    options : FitOptions, optional
        Every option (default ``FitOptions()``: the defaults of ``grainshear fit`` and the report).
    **changes
        Options by name, applied to ``options`` (e.g. ``fit_critical(runs, n_bootstrap=0, grid=False)``).

    Returns
    -------
    FitResult

    Raises
    ------
    ParameterError
        Bad input (see :func:`~.points.load_points`), bad options, or no window with enough points to fit.

    Notes
    -----
    Model (Eq. 7 in its single-branch form): ln Y = -(beta/nu) ln L + a0 + a1 u + a2 u^2 + a3 u^3 with
    u = (Sigma - Sigma_c) L^(1/nu). The residuals are (ln Y_i - model_i) / (e_Y,i / Y_i). Why ln Y and not Y:
    (i) the paper's step 1 fits the cubic to ln(Y L^(beta/nu)), so step 2 stays in the same space; (ii) for
    exponential ensembles the relative error e_Y/Y ~ 1/sqrt(n) hardly depends on the sample, whereas e_Y itself
    grows with the sample's own Y, so weighting Y by e_Y would pull the fit towards downward fluctuations;
    (iii) the cubic's coefficients enter linearly, which makes the grid search exact. To first order in e_Y/Y
    this chi^2 equals the paper's chi^2 = sum (Delta_i / e_i)^2.

    Steps (App. B and issues 5, 29): 0. the points whose mean is untrustworthy are left out; 1. start values
    (where the curves ln(Y L^(beta/nu)) of consecutive L cross, a collapse on coarse grids, the centre of the
    box), the best on the widest paper window first; 2. Levenberg-Marquardt over the seven parameters, chi^2/n
    with n = points - 7, covariance (J^T J)^-1 multiplied by chi^2/n when that exceeds 1; 3. the window
    re-selected at the fitted Sigma_c until it no longer changes; 4. the uncertainty as the paper states it,
    68 % and 95 % intervals (profile of chi^2 and bootstrap percentiles, their union); the grid search, the L_min
    drift, the correction to scaling Y = L^(-beta/nu) (1 + b L^(-omega)) g(u) kept when a likelihood-ratio test
    at 5 % asks for it (then its values and Wald intervals are reported; when it is not, the profile intervals
    count a correction of the expected size all the same: ``correction="marginal"``), and the Houdayer-Hartmann
    collapse;
    when the grid search finds a lower minimum than LM, every window fitted again from it first
    (:func:`restart_from_grid`).
    """
    o = options or FitOptions()
    if changes:
        o = o.replace(**changes)
    inp = fit_input(source, o)
    scan = scan_windows(inp, o)
    choice = choose_window(inp, scan, o)
    ivs = interval_estimates(inp, choice, o)
    chk = run_checks(inp, scan, choice, ivs, o)
    scan, choice, ivs, chk = restart_from_grid(inp, scan, choice, ivs, chk, o)
    return assemble(inp, scan, choice, ivs, chk, o)


def _signature():
    """fit_critical's signature with every :class:`FitOptions` field as a keyword (for help() and callers that
    ask which options it takes)."""
    import dataclasses
    import inspect

    P = inspect.Parameter
    params = [P("source", P.POSITIONAL_OR_KEYWORD), P("options", P.POSITIONAL_OR_KEYWORD, default=None)]
    params += [P(f.name, P.KEYWORD_ONLY, default=f.default) for f in dataclasses.fields(FitOptions)]
    return inspect.Signature(params, return_annotation=FitResult)


fit_critical.__signature__ = _signature()  # type: ignore[attr-defined]
