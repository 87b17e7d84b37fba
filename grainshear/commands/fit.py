"""``grainshear fit``: Sigma_c, nu and beta/nu from <gamma_ms>^-1 by the finite-size-scaling fit of App. B.

SOURCE is a CSV of runs (L, sigma, gamma_ms or delta_ms, censored) or of points (L, sigma, y, y_err), or a
sweep results directory. The input is checked, and the fit done, before anything is written.
"""

from __future__ import annotations

import json
import math
import os

from .. import atomic
from ..analysis import DEFAULT_X_MAX, FitResult, fit_critical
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
    p.add_argument("--seed", type=int, default=0, help="bootstrap seed")
    p.set_defaults(func=run)


def read_source(source: str):
    """The table to fit: a sweep results directory's run table (:func:`grainshear.sweep.load_results`), or the
    CSV path itself (read and checked by the analysis)."""
    if os.path.isdir(source):
        from ..sweep import load_results

        return load_results(source)
    return source


def write_outputs(result: FitResult, out: str) -> list[str]:
    """Write the window scan, the points and the whole result into directory ``out``; return the paths."""
    os.makedirs(out, exist_ok=True)
    paths = [os.path.join(out, name) for name in OUTPUT_FILES]
    atomic.write_text(paths[0], result.windows.to_csv(index=False))
    atomic.write_text(paths[1], result.points.to_csv(index=False))
    atomic.write_text(paths[2], json.dumps(result.to_dict(), indent=2) + "\n")
    return paths


def _fmt(v: float, e: float | None) -> str:
    if e is None or not math.isfinite(e):
        return f"{v:.4g}"
    return f"{v:.4g} +- {e:.2g}"


def _summary(r: FitResult) -> str:
    lines = [
        f"Sigma_c      = {_fmt(r.sigma_c, r.sigma_c_err)}",
        f"nu           = {_fmt(r.nu, r.nu_err)}",
        f"beta/nu      = {_fmt(r.beta_over_nu, r.beta_over_nu_err)}",
        f"beta         = {_fmt(r.beta, r.beta_err)}",
        f"chi2/n       = {r.chi2_per_dof:.3g} ({r.n_points} points, n = {r.dof}; window X_max = {r.X_max:g}, "
        f"L_min = {r.L_min:g})",
        "errors above: scatter over 0.1 <= X_max <= 0.2 plus one LM standard deviation (the paper's)",
        "LM alone    : " + ", ".join(f"{k} {v:.2g}" for k, v in r.lm_err.items()),
    ]
    if r.bootstrap_err is not None:
        lines.append(
            f"bootstrap   : {', '.join(f'{k} {v:.2g}' for k, v in r.bootstrap_err.items())} "
            f"({r.n_bootstrap} resamplings)"
        )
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
    result = fit_critical(
        read_source(args.source),
        X_max=args.x_max,
        L_min=args.l_min,
        primary=None if args.primary is None else tuple(args.primary),
        initial=None if args.initial is None else tuple(args.initial),
        n_bootstrap=args.bootstrap,
        grid=not args.no_grid,
        seed=args.seed,
        value=args.value,
    )
    if out is not None:
        write_outputs(result, out)
    if args.json:
        print(json.dumps(result.to_dict(), indent=2))
    else:
        print(_summary(result))
        if out is not None:
            print(f"wrote {', '.join(OUTPUT_FILES)} to {out}")
    return 0
