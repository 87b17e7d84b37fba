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
from ..analysis import DEFAULT_X_MAX, FitOptions, FitResult, consistency, fit_critical
from ..analysis.agreement import agreement
from ..analysis.consistency import PARAMETERS, check_values, split_assignments
from ..errors import ParameterError
from ..study.paper import PAPER_SECTIONS, paper_values
from .args import add_json_flag, add_seed

#: the geometries a reproduce directory may hold, in the report's order
GEOMETRIES = ("shear3d", "shear2d", "riverbed")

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
        choices=("test", "always", "never"),
        default="test",
        help="keep the correction when a likelihood-ratio test at 5%% asks for it (test, the default), always, "
        "or never fit it",
    )
    p.add_argument(
        "--verbose",
        action="store_true",
        help="also print the fit's details (its bookkeeping of every window)",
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
    add_seed(p, "bootstrap seed")


def parse_compare(text: str) -> dict:
    """``"sigma_c=0.11,nu=1.84,beta_over_nu=0.57"`` as a dict of floats; a ParameterError names what is wrong.
    Each value may carry its error, ``0.11+-0.01`` (see :func:`parse_published`)."""
    return {k: v for k, (v, _) in parse_published(text).items()}


def parse_published(text: str, geometry: str | None = None) -> dict:
    """``"sigma_c=0.11+-0.01,..."`` (errors optional) or ``"paper"`` / ``"paper:GEOMETRY"`` (the paper's values
    of the one paper-values table) as ``{name: (value, err)}``; a ParameterError names what is wrong."""
    text = str(text).strip()
    if text == "paper" or text.startswith("paper:"):
        g = text.partition(":")[2] or geometry
        if g not in PAPER_SECTIONS:
            raise ParameterError(
                f"--compare {text}: name the geometry, one of {', '.join(PAPER_SECTIONS)} (e.g. paper:shear2d)"
            )
        sec = paper_values()[PAPER_SECTIONS[g]]
        return {n: (float(sec[n]["value"]), float(sec[n]["err"])) for n in PARAMETERS}
    out: dict = {}
    errs: dict = {}
    for item, name, val in split_assignments(text):
        if val is None:
            raise ParameterError(
                f"--compare: {item!r} is not NAME=VALUE (NAME one of {', '.join(PARAMETERS)})"
            )
        if name not in PARAMETERS:
            raise ParameterError(
                f"--compare: unknown parameter {name!r}; the names are {', '.join(PARAMETERS)}"
            )
        val, _, err = val.partition("+-")
        try:
            v = float(val)
            e = float(err) if err.strip() else 0.0
        except ValueError as exc:
            raise ParameterError(f"--compare: {name} must be a number (got {val.strip()!r})") from exc
        if not math.isfinite(v):
            raise ParameterError(f"--compare: {name} must be finite (got {val.strip()!r})")
        if not (math.isfinite(e) and e >= 0):
            raise ParameterError(f"--compare: the error of {name} must be >= 0 (got {err.strip()!r})")
        if name in out:
            raise ParameterError(f"--compare: {name} given twice")
        out[name] = v
        errs[name] = e
    missing = [p for p in PARAMETERS if p not in out]
    if missing:
        raise ParameterError(f"--compare: missing {', '.join(missing)} (give all of {', '.join(PARAMETERS)})")
    try:
        vals = check_values(out)
    except ParameterError as exc:
        raise ParameterError(f"--compare: {exc}") from None
    return {n: (vals[n], errs[n]) for n in PARAMETERS}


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


def geometry_sources(source: str) -> dict:
    """``{geometry: source}`` of a ``grainshear reproduce`` output directory (``sweeps/<geometry>/``) or a
    committed results directory (``runs/<geometry>.csv.gz`` or ``.csv``); empty for anything else."""
    if not os.path.isdir(source):
        return {}
    out = {}
    for g in GEOMETRIES:
        sweep = os.path.join(source, "sweeps", g)
        tables = [os.path.join(source, "runs", f"{g}.csv{ext}") for ext in (".gz", "")]
        if os.path.isdir(sweep):
            out[g] = sweep
        else:
            found = [t for t in tables if os.path.isfile(t)]
            if found:
                out[g] = found[0]
    return out


def _value_of(table, geometry: str | None, value: str | None) -> str | None:
    """The observable the report fits: delta_ms for the riverbed, gamma_ms for simple shear."""
    if value is not None:
        return value
    g = geometry
    if g is None and hasattr(table, "columns") and "geometry" in table.columns and len(table):
        g = "riverbed" if str(table["geometry"].iloc[0]) == "riverbed" else None
    return "delta_ms" if g == "riverbed" else None


def result_dict(result: FitResult, compare=None, agree=None) -> dict:
    """The JSON of a fit, with ``agreement`` (the one consistency rule) and ``compare`` (the goodness of fit at
    the values held fixed) when a comparison was asked for."""
    out = result.to_dict()
    if agree is not None:
        out["agreement"] = agree.to_dict()
    if compare is not None:
        out["compare"] = compare.to_dict()
    return out


def write_outputs(result: FitResult, out: str, compare=None, agree=None) -> list[str]:
    """Write the window scan, the points and the whole result into directory ``out``; return the paths."""
    os.makedirs(out, exist_ok=True)
    paths = [os.path.join(out, name) for name in OUTPUT_FILES]
    atomic.write_text(paths[0], result.windows.to_csv(index=False))
    atomic.write_text(paths[1], result.points.to_csv(index=False))
    atomic.write_text(paths[2], json.dumps(result_dict(result, compare, agree), indent=2) + "\n")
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
        primary=None if args.primary is None else tuple(args.primary),
        initial=None if args.initial is None else tuple(args.initial),
        n_bootstrap=args.bootstrap,
        grid=not args.no_grid,
        seed=args.seed,
        value=value,
        select=not args.keep_all_points,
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
    options_from(args)  # every option checked before anything is read
    many = geometry_sources(args.source)
    if not many:
        return _fit_one(args, args.source, None, out)
    if args.json:
        results = {}
        for g, src in many.items():
            results[g] = _fit_one(args, src, g, None if out is None else os.path.join(out, g), collect=True)
        print(json.dumps(results, indent=2))
        return 0
    for g, src in many.items():
        print(f"== {g} ({os.path.relpath(src, args.source)}) ==")
        _fit_one(args, src, g, None if out is None else os.path.join(out, g))
    return 0


def _fit_one(args, source: str, geometry: str | None, out, collect: bool = False):
    """Fit one table; print (or, with ``collect``, return) its result. A geometry of a reproduce directory that
    cannot be fitted says why and the others go on."""
    table = read_source(source)
    value = _value_of(table, geometry, args.value)
    o = options_from(args, value)
    published = None
    if args.compare is not None:
        g = geometry
        if g is None and hasattr(table, "columns") and "geometry" in table.columns and len(table):
            first = table.iloc[0]
            g = "riverbed" if first["geometry"] == "riverbed" else f"shear{int(first.get('dim', 2))}d"
        published = parse_published(args.compare, g)
    values = None if published is None else {k: v for k, (v, _) in published.items()}
    try:
        result = fit_critical(table, o)
    except ParameterError as exc:
        if geometry is not None and "no window has enough points" in str(exc) and values is None:
            if collect:
                return {"fit_error": str(exc)}
            print(f"no fit: {exc}")
            return 0
        if values is None or "no window has enough points" not in str(exc):
            raise
        # the data cannot be fitted, but the values can still be tested against them (no joint region)
        verdict = consistency(
            table,
            values,
            L_min=None if args.l_min is None else min(args.l_min),
            value=value,
            select=not args.keep_all_points,
        )
        if collect:
            return {"fit_error": str(exc), "compare": verdict.to_dict()}
        if args.json:
            print(json.dumps({"fit_error": str(exc), "compare": verdict.to_dict()}, indent=2))
        else:
            print(f"no fit: {exc}")
            c = verdict
            print(
                f"at fixed   : {', '.join(f'{k}={v:g}' for k, v in c.values.items())}: chi2/n "
                f"{c.chi2_per_dof:.3g} (n = {c.dof}, X_max = {c.X_max:g}, L_min = {c.L_min:g}), "
                f"p = {c.p_value:.3g}; no verdict without a fit"
            )
            if out is not None:
                print("nothing written (no fit)")
        return 0
    verdict = None if values is None else consistency(result, values)
    agree = None if published is None else agreement(result, published)
    if out is not None:
        write_outputs(result, out, verdict, agree)
    if collect:
        return result_dict(result, verdict, agree)
    if args.json:
        print(json.dumps(result_dict(result, verdict, agree), indent=2))
    else:
        print(_summary(result, verdict, agree, verbose=args.verbose))
        if out is not None:
            print(f"wrote {', '.join(OUTPUT_FILES)} to {out}")
    return 0
