"""``grainshear fit``: Sigma_c, nu and beta/nu from <gamma_ms>^-1 by the finite-size-scaling fit of App. B.

SOURCE is a CSV of runs (L, sigma, gamma_ms or delta_ms, censored) or of points (L, sigma, y, y_err), a
sweep results directory, or a ``grainshear reproduce`` output directory (``sweeps/<geometry>/``, or a
committed results directory's ``runs/<geometry>.csv.gz``: each geometry is fitted in turn, with the report's
defaults, so the numbers are the report's). The input is checked, and the fit done, before anything is written.
"""

from __future__ import annotations

import json
import math
import os

from .. import atomic
from ..analysis import DEFAULT_X_MAX, FitOptions, FitResult
from ..analysis.consistency import PARAMETERS
from ..analysis.options import CORRECTION_MODES
from ..analysis.selection import DEFAULT_MIN_RUNS
from ..errors import ParameterError
from ..study.source_fit import TableFit, fit_source, parse_published
from .args import add_json_flag, add_seed

#: files written into --out
OUTPUT_FILES = ("windows.csv", "points.csv", "fit.json")


#: the line of ``grainshear --help`` that names ``grainshear fit``
SUMMARY = "fit Sigma_c, nu, beta/nu to <gamma_ms>^-1 (App. B)"

#: what ``grainshear fit --help`` says above the options
DESCRIPTION = (
    "Fit Sigma_c, nu and beta/nu to <gamma_ms>^-1 = L^(-beta/nu) g((Sigma - Sigma_c) L^(1/nu)) "
    "as Appendix B of Clark et al. (2018) does, scanning the windows X_max and L_min."
)


def add_arguments(p) -> None:
    p.add_argument("source", metavar="SOURCE", help="CSV of runs or points, or a sweep results directory")
    p.add_argument(
        "--out", metavar="DIR", help="write windows.csv (the Fig. 8/9 scan), points.csv and fit.json"
    )
    add_json_flag(p, "print the result as JSON on stdout")
    p.add_argument(
        "--x-max",
        type=float,
        nargs="+",
        default=list(DEFAULT_X_MAX),
        metavar="X",
        help="window half-widths in X = |Sigma - Sigma_c|/Sigma_c (default: 0.1 0.15 0.2 0.3)",
    )
    p.add_argument(
        "--l-min",
        type=float,
        nargs="+",
        default=None,
        metavar="L",
        help="smallest sizes to scan (default: every L that leaves enough points)",
    )
    p.add_argument(
        "--u-max",
        type=float,
        default=None,
        metavar="U",
        help="also bound every window in u = (Sigma - Sigma_c) L^(1/nu): keep |u| < U (default: none, the "
        "paper's windows in X alone)",
    )
    p.add_argument(
        "--primary",
        type=float,
        nargs=2,
        default=None,
        metavar=("X_MAX", "L_MIN"),
        help="the window whose fit gives the best values",
    )
    p.add_argument(
        "--initial",
        type=float,
        nargs=3,
        default=None,
        metavar=("SIGMA_C", "NU", "BETA_OVER_NU"),
        help="starting values (default: found from the data)",
    )
    p.add_argument("--value", default=None, help="observable column of a run table (gamma_ms, delta_ms)")
    p.add_argument(
        "--bootstrap",
        type=int,
        default=None,
        metavar="N",
        help="bootstrap resamplings of the runs (default: 200 for a run table, 0 for points)",
    )
    p.add_argument("--no-grid", action="store_true", help="skip the brute-force grid-search cross-check")
    p.add_argument(
        "--compare",
        metavar="VALUES",
        default=None,
        help="published values to compare with, e.g. sigma_c=0.11+-0.01,nu=1.84+-0.3,beta_over_nu=0.57+-0.06 "
        "(an error may be left out: 0), or 'paper' (the paper's values of the geometry: shear3d, shear2d or "
        "riverbed, from the run table or 'paper:shear2d'): the one consistency rule, both uncertainties "
        "counted, one p-value (JSON key agreement); beside it the goodness of fit at those values held fixed "
        "(key compare; when the data cannot be fitted, that test alone, keys fit_error and compare)",
    )
    p.add_argument(
        "--omega",
        default="1",
        metavar="OMEGA",
        help="exponent of the correction to scaling Y = L^(-beta/nu) (1 + b L^(-omega)) g(u) that is fitted "
        "beside the plain fit (default 1; 'fit' fits it too)",
    )
    p.add_argument(
        "--correction",
        choices=CORRECTION_MODES,
        default="marginal",
        help="keep the correction when a likelihood-ratio test at 5%% asks for it, with intervals that count a "
        "correction of the expected size, b ~ N(0, 2^2), when it is not kept (marginal, the default); the test "
        "alone (test); always; never fit it; or always with that prior on its amplitude (prior)",
    )
    p.add_argument(
        "--verbose",
        action="store_true",
        help="also print the fit's details (its bookkeeping of every window)",
    )
    p.add_argument(
        "--keep-all-points",
        action="store_true",
        help="fit every point, also those of fewer than --min-runs runs, those whose runs reject the "
        "exponential form and those whose mean is dominated by censored runs (left out by default)",
    )
    p.add_argument(
        "--min-runs",
        type=int,
        default=DEFAULT_MIN_RUNS,
        metavar="N",
        help=f"fewest runs a point needs to enter the fit and count as a size (default {DEFAULT_MIN_RUNS}, "
        "the fewest at which the fit's coverage was measured; an integer >= 1)",
    )
    p.add_argument(
        "--strict",
        action="store_true",
        help="fail (exit 2, naming the data that would fix it) instead of falling back to a window outside "
        "0.1 <= X_max <= 0.2 or a fit at a bound",
    )
    add_seed(p, "bootstrap seed")


def parse_compare(text: str) -> dict:
    """``"sigma_c=0.11,nu=1.84,beta_over_nu=0.57"`` as a dict of floats; a ParameterError names what is wrong.
    Each value may carry its error, ``0.11+-0.01`` (see :func:`parse_published`)."""
    return {k: v for k, (v, _) in parse_published(text).items()}


def _omega(text):
    if text is None or text == "fit":
        return text
    try:
        v = float(text)
    except ValueError as exc:
        raise ParameterError(f"--omega must be a number > 0 or 'fit' (got {text!r})") from exc
    if not (math.isfinite(v) and v > 0):
        raise ParameterError(f"--omega must be a number > 0 or 'fit' (got {text!r})")
    return v


def write_outputs(fit: TableFit, out: str) -> list[str]:
    """Write the window scan, the points and the whole result (``fit.to_dict()``) into directory ``out``;
    return the paths."""
    os.makedirs(out, exist_ok=True)
    paths = [os.path.join(out, name) for name in OUTPUT_FILES]
    atomic.write_text(paths[0], fit.fit.windows.to_csv(index=False))
    atomic.write_text(paths[1], fit.fit.points.to_csv(index=False))
    atomic.write_text(paths[2], json.dumps(fit.to_dict(), indent=2) + "\n")
    return paths


def _fmt(v: float, e: float | None) -> str:
    if e is None or not math.isfinite(e):
        return f"{v:.4g}"
    return f"{v:.4g} +- {e:.2g}"


def _ci(iv, opened=(False, False)) -> str:
    """``[low, high]``; an end at the search box (open: the data do not bound it there) marked "(box)"."""
    if iv is None:
        return "none"

    def f(v, o):
        return "open" if v is None else f"{v:.4g}" + (" (box)" if o else "")

    return f"[{f(iv[0], opened[0])}, {f(iv[1], opened[1])}]"


def _summary(r: FitResult, compare=None, agree=None, verbose: bool = False) -> str:
    lines = [
        f"Sigma_c      = {_fmt(r.sigma_c, r.sigma_c_err)}",
        f"nu           = {_fmt(r.nu, r.nu_err)}",
        f"beta/nu      = {_fmt(r.beta_over_nu, r.beta_over_nu_err)}",
        f"beta         = {_fmt(r.beta, r.beta_err)}",
        (
            f"chi2/n       = {r.chi2_per_dof:.3g} ({r.n_points} points, n = {r.dof}; window X_max = {r.X_max:g}, "
            f"L_min = {r.L_min:g})"
        ),
        "errors above: scatter over 0.1 <= X_max <= 0.2 plus one LM standard deviation (the paper's)",
        "LM alone    : " + ", ".join(f"{k} {v:.2g}" for k, v in r.lm_err.items()),
    ]
    if r.bootstrap_err is not None:
        lines.append(
            f"bootstrap   : {', '.join(f'{k} {v:.2g}' for k, v in r.bootstrap_err.items())} "
            f"({r.n_bootstrap} resamplings)"
        )
    lines.append(
        "95% intervals: "
        + ", ".join(f"{k} {_ci(r.ci95[k], r.open_intervals.get(k, (False, False)))}" for k in PARAMETERS)
        + f" ({r.interval_method})"
    )
    if r.points_excluded:
        lines.append(
            f"left out   : {len(r.points_excluded)} point(s): "
            + ", ".join(f"(sigma={p['sigma']:g}, L={p['L']}: {p['reason']})" for p in r.points_excluded[:6])
            + (" ..." if len(r.points_excluded) > 6 else "")
        )
    if r.collapse_check is not None:
        c = r.collapse_check
        lines.append(
            f"collapse HH : Sigma_c {c['sigma_c']:.4g}, nu {c['nu']:.4g}, beta/nu {c['beta_over_nu']:.4g} "
            f"(S = {c['S_min']:.3g})"
            if c.get("S_min") is not None
            else "collapse HH : no collapse"
        )
    if r.correction is not None and "error" not in r.correction:
        c = r.correction
        dec = c.get("decision", {})
        kept = "kept" if dec.get("kept") else "not kept"
        lines.append(
            f"corrected   : Sigma_c {c['sigma_c']:.4g}, nu {c['nu']:.4g}, beta/nu {c['beta_over_nu']:.4g}, "
            f"b {c['b']:.3g}, omega {c['omega']:.3g} (chi2/n {c['chi2_per_dof']:.3g}); {kept} "
            f"({dec.get('criterion', '')}: Delta chi2 = {_num(dec.get('delta_chi2'))} against "
            f"{_num(dec.get('threshold'))})"
        )
    if r.uncorrected is not None:
        u = r.uncorrected
        lines.append(
            f"uncorrected : Sigma_c {_fmt(u['sigma_c'], u['sigma_c_err'])}, nu {_fmt(u['nu'], u['nu_err'])}, "
            f"beta/nu {_fmt(u['beta_over_nu'], u['beta_over_nu_err'])} (chi2/n {u['chi2_per_dof']:.3g})"
        )
    if agree is not None:
        lines.append(f"verdict     : {agree.sentence}")
        lines.append(
            "  per value : "
            + "; ".join(
                f"{k} {p['verdict']}" + (f" (z = {p['z']:.2g})" if p["z"] is not None else "")
                for k, p in agree.parameters.items()
            )
        )
    if compare is not None:
        lines.append(
            f"at fixed   : {', '.join(f'{k}={v:g}' for k, v in compare.values.items())} held fixed: chi2/n "
            f"{compare.chi2_per_dof:.3g} (n = {compare.dof}), p = {compare.p_value:.3g} (goodness of fit, no verdict)"
        )
    lines.append(f"reliable    : {'yes' if r.reliable else 'no'}: {r.reliability}")
    if r.grid is not None:
        g = r.grid
        lines.append(
            f"grid search : Sigma_c {g.sigma_c:.4g}, nu {g.nu:.4g}, beta/nu {g.beta_over_nu:.4g}, "
            f"chi2/n {g.chi2_per_dof:.3g}"
        )
    lines += [f"warning: {w}" for w in r.warnings]
    if verbose:
        lines += [f"detail : {w}" for w in r.details]
    elif r.details:
        lines.append(
            f"({len(r.details)} detail(s) of the fit's bookkeeping: --verbose, or the JSON's details)"
        )
    return "\n".join(lines)


def _num(v) -> str:
    return "—" if v is None else f"{v:.3g}"


def options_from(args, value=None) -> FitOptions:
    """The fit's options from the command line (the report's defaults where nothing is given)."""
    return FitOptions(
        X_max=tuple(args.x_max),
        L_min=None if args.l_min is None else tuple(args.l_min),
        u_max=args.u_max,
        primary=None if args.primary is None else tuple(args.primary),
        initial=None if args.initial is None else tuple(args.initial),
        n_bootstrap=args.bootstrap,
        grid=not args.no_grid,
        seed=args.seed,
        value=value,
        select=not args.keep_all_points,
        min_runs=args.min_runs,
        omega=_omega(args.omega),
        correction=args.correction,
        strict=args.strict,
    )


def run(args) -> int:
    """Run ``grainshear fit``; return the exit status (a ParameterError goes to the dispatcher: exit 2)."""
    out = args.out
    if out is not None and os.path.exists(out) and not os.path.isdir(out):
        raise ParameterError(f"--out {out!r} exists and is not a directory")
    if out is not None:
        atomic.check_writable_dir(out, "--out")  # before the fit, not after it
    if not os.path.exists(args.source):
        raise ParameterError(
            f"SOURCE {args.source!r} is neither a file nor a directory (give a CSV of runs or points, or a results directory)"
        )
    if args.bootstrap is not None and args.bootstrap < 0:
        raise ParameterError(f"--bootstrap must be >= 0 (got {args.bootstrap})")
    options = options_from(args, args.value)  # every option checked before anything is read
    fits = fit_source(args.source, options, args.compare)
    dests = [
        out if out is None or not fits.per_geometry else os.path.join(out, t.geometry) for t in fits.tables
    ]
    for t, dest in zip(fits.tables, dests, strict=True):
        if t.fit is not None and dest is not None:
            write_outputs(t, dest)
    if args.json:
        print(json.dumps(fits.to_dict(), indent=2))
        return 0
    for t, dest in zip(fits.tables, dests, strict=True):
        if fits.per_geometry:
            print(f"== {t.geometry} ({os.path.relpath(t.source, args.source)}) ==")
        _print(t, dest, args.verbose)
    return 0


def _print(t: TableFit, out, verbose: bool) -> None:
    """The text summary of one table's fit (and what was written)."""
    if t.fit is not None:
        print(_summary(t.fit, t.compare, t.agreement, verbose=verbose))
        if out is not None:
            print(f"wrote {', '.join(OUTPUT_FILES)} to {out}")
        return
    print(f"no fit: {t.fit_error}")
    if t.compare is None:
        return
    c = t.compare
    print(
        f"at fixed   : {', '.join(f'{k}={v:g}' for k, v in c.values.items())}: chi2/n "
        f"{c.chi2_per_dof:.3g} (n = {c.dof}, X_max = {c.X_max:g}, L_min = {c.L_min:g}), "
        f"p = {c.p_value:.3g}; no verdict without a fit"
    )
    if out is not None:
        print("nothing written (no fit)")
