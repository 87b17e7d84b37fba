"""``grainshear fit``: Sigma_c, nu and beta/nu from <gamma_ms>^-1 by the finite-size-scaling fit of App. B.

SOURCE is a CSV of runs (L, sigma, gamma_ms or delta_ms, censored) or of points (L, sigma, y, y_err), or a
sweep results directory. The input is checked, and the fit done, before anything is written.
"""

from __future__ import annotations

import json
import math
import os

from .. import atomic
from ..analysis import DEFAULT_X_MAX, FitResult, consistency, fit_critical
from ..analysis.consistency import PARAMETERS, check_values
from ..errors import ParameterError

#: files written into --out
OUTPUT_FILES = ("windows.csv", "points.csv", "fit.json")


def add_parser(subparsers) -> None:
    """Register the ``fit`` sub-command on an argparse ``subparsers`` object."""
    p = subparsers.add_parser(
        "fit",
        help="fit Sigma_c, nu, beta/nu to <gamma_ms>^-1 (App. B)",
        description="Fit Sigma_c, nu and beta/nu to <gamma_ms>^-1 = L^(-beta/nu) g((Sigma - Sigma_c) L^(1/nu)) "
        "as Appendix B of Clark et al. (2018) does, scanning the windows X_max and L_min.",
    )
    p.add_argument("source", metavar="SOURCE", help="CSV of runs or points, or a sweep results directory")
    p.add_argument(
        "--out", metavar="DIR", help="write windows.csv (the Fig. 8/9 scan), points.csv and fit.json"
    )
    p.add_argument("--json", action="store_true", help="print the result as JSON on stdout")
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
        help="critical values to test the data against, e.g. sigma_c=0.11,nu=1.84,beta_over_nu=0.57: chi2/n "
        "and p-value with them held fixed (only g refitted), and whether they lie in the joint 95%% region "
        "(when the data cannot be fitted, the test at fixed values alone, JSON keys fit_error and compare)",
    )
    p.add_argument(
        "--omega",
        default=None,
        metavar="OMEGA",
        help="also fit a correction to scaling Y = L^(-beta/nu) (1 + b L^(-omega)) g(u); a number, or 'fit'",
    )
    p.add_argument(
        "--keep-all-points",
        action="store_true",
        help="fit every point, also those whose runs reject the exponential form or whose mean is dominated "
        "by censored runs (left out by default)",
    )
    p.add_argument(
        "--strict",
        action="store_true",
        help="fail (exit 2, naming the data that would fix it) instead of falling back to a window outside "
        "0.1 <= X_max <= 0.2 or a fit at a bound",
    )
    p.add_argument("--seed", type=int, default=0, help="bootstrap seed")
    p.set_defaults(func=run)


def parse_compare(text: str) -> dict:
    """``"sigma_c=0.11,nu=1.84,beta_over_nu=0.57"`` as a dict of floats; a ParameterError names what is wrong."""
    out: dict = {}
    for item in str(text).split(","):
        item = item.strip()
        if not item:
            continue
        name, eq, val = item.partition("=")
        name = name.strip()
        if not eq:
            raise ParameterError(
                f"--compare: {item!r} is not NAME=VALUE (NAME one of {', '.join(PARAMETERS)})"
            )
        if name not in PARAMETERS:
            raise ParameterError(
                f"--compare: unknown parameter {name!r}; the names are {', '.join(PARAMETERS)}"
            )
        try:
            v = float(val)
        except ValueError as exc:
            raise ParameterError(f"--compare: {name} must be a number (got {val.strip()!r})") from exc
        if not math.isfinite(v):
            raise ParameterError(f"--compare: {name} must be finite (got {val.strip()!r})")
        if name in out:
            raise ParameterError(f"--compare: {name} given twice")
        out[name] = v
    missing = [p for p in PARAMETERS if p not in out]
    if missing:
        raise ParameterError(f"--compare: missing {', '.join(missing)} (give all of {', '.join(PARAMETERS)})")
    try:
        return check_values(out)
    except ParameterError as exc:
        raise ParameterError(f"--compare: {exc}") from None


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


def read_source(source: str):
    """The table to fit: a sweep results directory's run table (:func:`grainshear.sweep.load_results`), or the
    CSV path itself (read and checked by the analysis)."""
    if os.path.isdir(source):
        from ..sweep import load_results

        return load_results(source)
    return source


def result_dict(result: FitResult, compare=None) -> dict:
    """The JSON of a fit, with ``compare`` (the consistency verdict) when one was asked for."""
    out = result.to_dict()
    if compare is not None:
        out["compare"] = compare.to_dict()
    return out


def write_outputs(result: FitResult, out: str, compare=None) -> list[str]:
    """Write the window scan, the points and the whole result into directory ``out``; return the paths."""
    os.makedirs(out, exist_ok=True)
    paths = [os.path.join(out, name) for name in OUTPUT_FILES]
    atomic.write_text(paths[0], result.windows.to_csv(index=False))
    atomic.write_text(paths[1], result.points.to_csv(index=False))
    atomic.write_text(paths[2], json.dumps(result_dict(result, compare), indent=2) + "\n")
    return paths


def _fmt(v: float, e: float | None) -> str:
    if e is None or not math.isfinite(e):
        return f"{v:.4g}"
    return f"{v:.4g} +- {e:.2g}"


def _ci(iv) -> str:
    if iv is None:
        return "none"

    def f(v):
        return "open" if v is None else f"{v:.4g}"

    return f"[{f(iv[0])}, {f(iv[1])}]"


def _summary(r: FitResult, compare=None) -> str:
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
        "95% intervals: " + ", ".join(f"{k} {_ci(r.ci95[k])}" for k in PARAMETERS) + f" ({r.interval_method})"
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
        lines.append(
            f"corrected   : Sigma_c {c['sigma_c']:.4g}, nu {c['nu']:.4g}, beta/nu {c['beta_over_nu']:.4g}, "
            f"b {c['b']:.3g}, omega {c['omega']:.3g} (chi2/n {c['chi2_per_dof']:.3g})"
        )
    if compare is not None:
        lines.append(
            f"compare     : {', '.join(f'{k}={v:g}' for k, v in compare.values.items())}: chi2/n "
            f"{compare.chi2_per_dof:.3g} (n = {compare.dof}), p = {compare.p_value:.3g}; "
            f"{'inside' if compare.inside_joint_95 else 'outside'} the joint 95% region"
        )
    lines.append(f"reliable    : {'yes' if r.reliable else 'no (see the warnings)'}")
    if r.grid is not None:
        g = r.grid
        lines.append(
            f"grid search : Sigma_c {g.sigma_c:.4g}, nu {g.nu:.4g}, beta/nu {g.beta_over_nu:.4g}, "
            f"chi2/n {g.chi2_per_dof:.3g}"
        )
    lines += [f"warning: {w}" for w in r.warnings]
    return "\n".join(lines)


def run(args) -> int:
    """Run ``grainshear fit``; return the exit status (a ParameterError goes to the dispatcher: exit 2)."""
    out = args.out
    if out is not None and os.path.exists(out) and not os.path.isdir(out):
        raise ParameterError(f"--out {out!r} exists and is not a directory")
    if args.bootstrap is not None and args.bootstrap < 0:
        raise ParameterError(f"--bootstrap must be >= 0 (got {args.bootstrap})")
    values = None if args.compare is None else parse_compare(args.compare)
    omega = _omega(args.omega)
    table = read_source(args.source)
    try:
        result = fit_critical(
            table,
            X_max=args.x_max,
            L_min=args.l_min,
            primary=None if args.primary is None else tuple(args.primary),
            initial=None if args.initial is None else tuple(args.initial),
            n_bootstrap=args.bootstrap,
            grid=not args.no_grid,
            seed=args.seed,
            value=args.value,
            select=not args.keep_all_points,
            omega=omega,
            strict=args.strict,
        )
    except ParameterError as exc:
        if values is None or "no window has enough points" not in str(exc):
            raise
        # the data cannot be fitted, but the values can still be tested against them (no joint region)
        verdict = consistency(
            table,
            values,
            L_min=None if args.l_min is None else min(args.l_min),
            value=args.value,
            select=not args.keep_all_points,
        )
        if args.json:
            print(json.dumps({"fit_error": str(exc), "compare": verdict.to_dict()}, indent=2))
        else:
            print(f"no fit: {exc}")
            c = verdict
            print(
                f"compare     : {', '.join(f'{k}={v:g}' for k, v in c.values.items())}: chi2/n "
                f"{c.chi2_per_dof:.3g} (n = {c.dof}, X_max = {c.X_max:g}, L_min = {c.L_min:g}), "
                f"p = {c.p_value:.3g}; no joint region without a fit"
            )
            if out is not None:
                print("nothing written (no fit)")
        return 0
    verdict = None if values is None else consistency(result, values)
    if out is not None:
        write_outputs(result, out, verdict)
    if args.json:
        print(json.dumps(result_dict(result, verdict), indent=2))
    else:
        print(_summary(result, verdict))
        if out is not None:
            print(f"wrote {', '.join(OUTPUT_FILES)} to {out}")
    return 0
