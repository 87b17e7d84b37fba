"""What the report says around its numbers: the verdict in plain sentences, each geometry's fit notes (window,
intervals, points and runs left out, bootstrap, grid cross-check, microstructure fits that failed) and the fit
warnings grouped by kind (:mod:`grainshear.report.fit_warnings`). Plain display data (strings, lists of
dicts) for :mod:`grainshear.report.context`, which puts them in the one context both pages are rendered
from.
"""

from __future__ import annotations

from .comparison import AGREES, DESIGN, DISAGREES, NO_ERRORS, NOT_MEASURED, UNINFORMATIVE, format_value
from .fit_warnings import group_warnings
from .headline import format_interval

#: the geometries' titles in the report
TITLES = {"shear3d": "3D simple shear", "shear2d": "2D simple shear", "riverbed": "2D riverbed"}


def verdict_sentences(ctx) -> list[str]:
    """Plain sentences: how many numbers agree, and which disagree or could not be measured."""
    cmp = ctx["comparison"]
    n_cmp = int(cmp["verdict"].isin((AGREES, DISAGREES, UNINFORMATIVE)).sum())
    agree = cmp[cmp["verdict"] == AGREES]
    dis = cmp[cmp["verdict"] == DISAGREES]
    unin = cmp[cmp["verdict"] == UNINFORMATIVE]
    nm = cmp[cmp["verdict"] == NOT_MEASURED]
    noerr = cmp[cmp["verdict"] == NO_ERRORS]
    out = [
        (
            f"{len(agree)} of the {n_cmp} published numbers that could be compared agree with this study "
            "within twice the combined error (|Δ| ≤ 2 sqrt(σ_paper² + σ_ours²)) and with an uncertainty smaller "
            f"than the value; {len(unin)} lie within the errors only because this study's uncertainty is "
            f"larger than its value (uninformative); {len(dis)} disagree."
        )
    ]
    out += [
        f"Disagrees: {TITLES.get(r.geometry, r.geometry or 'all')}, {r.quantity}: paper "
        f"{format_value(r.paper, r.paper_err)}, this study {format_value(r.ours, r.ours_err)} "
        f"({r.n_sigma:.1f} combined standard deviations apart)."
        for r in dis.itertuples(index=False)
    ]
    out += [
        f"Not measured: {TITLES.get(r.geometry, r.geometry or 'all')}, {r.quantity}: {r.note}."
        for r in nm.itertuples(index=False)
    ]
    if len(noerr):
        out.append(f"{len(noerr)} number(s) have no uncertainty on either side and are not judged.")
    n_design = int((cmp["verdict"] == DESIGN).sum())
    if n_design:
        out.append(
            f"{n_design} row(s) are design choices of the study (sizes, runs per point, windows), "
            "listed for comparison with the paper's, not results."
        )
    return out


_SYMBOLS = {"sigma_c": "Σ_c", "nu": "ν", "beta_over_nu": "β/ν", "beta": "β"}


def _line(text: str, detail: str | None = None) -> dict:
    return {"text": text, "detail": detail}


def fit_notes(ctx) -> list[tuple[str, list[dict]]]:
    """Per geometry: the fit's failure, or its window, intervals, points left out, bootstrap and grid
    cross-check, then the runs left out and the microstructure fits that failed. Each line is a dict with
    text and detail (None, or the long form to fold away); the fit's warnings are grouped by
    :func:`warning_groups`."""
    from ..study.analysis_input import EXTENDED_X_MAX

    out = []
    for g, a in ctx["analyses"].items():
        lines = []
        if a.fit is None:
            lines.append(_line(f"No critical fit: {a.fit_error}"))
        else:
            f = a.fit
            if a.fit_note:
                lines.append(
                    _line(
                        "Outside the paper's method: none of the paper's windows could be fitted; these values "
                        f"come from the wider scan X_max up to {EXTENDED_X_MAX[-1]:g}.",
                        f"{a.fit_note}.",
                    )
                )
            elif getattr(f, "fallback", None):
                lines.append(_line("Outside the paper's method: a fallback window.", f"{f.fallback}."))
            lines.append(
                _line(
                    f"Reported window X_max = {f.X_max:g}, L_min = {f.L_min:g}: {f.n_points} points, "
                    f"χ²/n = {f.chi2_per_dof:.3g} (n = {f.dof})."
                )
            )
            why = getattr(f, "reliability", "")
            if why:
                lines.append(
                    _line(f"{'Reliable' if getattr(f, 'reliable', True) else 'Not reliable'}: {why}.")
                )
            corr = getattr(f, "correction", None)
            if isinstance(corr, dict) and "decision" in corr and "error" not in corr:
                dec = corr["decision"]
                kept = "kept: the values above are the corrected fit's" if dec.get("kept") else "not kept"
                u = getattr(f, "uncorrected", None)
                plain = (
                    f" Without it: Σ_c = {u['sigma_c']:.4g}, ν = {u['nu']:.3g}, β/ν = {u['beta_over_nu']:.3g}."
                    if u
                    else ""
                )
                lines.append(
                    _line(
                        f"Correction to scaling Y = L^(−β/ν)(1 + b L^(−ω)) g(u), ω = {corr['omega']:.3g}: "
                        f"b = {corr['b']:.3g}, Σ_c = {corr['sigma_c']:.4g}, ν = {corr['nu']:.3g}, "
                        f"β/ν = {corr['beta_over_nu']:.3g}, χ²/n = {corr['chi2_per_dof']:.3g}; {kept} "
                        f"({dec['criterion']}: Δχ² = {dec['delta_chi2']:.3g} against {dec['threshold']:.3g}).{plain}"
                    )
                )
            details = getattr(f, "details", ())
            if details:
                lines.append(
                    _line(
                        f"{len(details)} detail(s) of the fit's bookkeeping (windows, bootstrap).",
                        "; ".join(details) + ".",
                    )
                )
            cis = {n: getattr(f, f"{n}_ci95", None) for n in ("sigma_c", "nu", "beta_over_nu")}
            lines.append(
                _line(
                    "95 % intervals: "
                    + (
                        ", ".join(f"{_SYMBOLS[n]} {format_interval(c)}" for n, c in cis.items())
                        if any(c is not None for c in cis.values())
                        else "not computed by this analysis"
                    )
                    + "."
                )
            )
            excluded = getattr(f, "points_excluded", None)
            if excluded is None:
                lines.append(_line("Points left out by the fit's rules: not computed by this analysis."))
            elif len(excluded):
                detail = "; ".join(
                    f"Σ = {_g(p, 'sigma')}, L = {_g(p, 'L')}: {_g(p, 'reason')}" for p in list(excluded)
                )
                lines.append(_line(f"{len(excluded)} point(s) left out by the fit's rules.", detail + "."))
            else:
                lines.append(_line("No point left out by the fit's rules."))
            if f.bootstrap_err is not None:
                lines.append(
                    _line(
                        f"Bootstrap over runs ({f.n_bootstrap} resamplings): "
                        + ", ".join(f"{_SYMBOLS.get(k, k)} ± {v:.2g}" for k, v in f.bootstrap_err.items())
                        + "."
                    )
                )
            if f.grid is not None:
                lines.append(
                    _line(
                        f"Grid-search cross-check: Σ_c = {f.grid.sigma_c:.4g}, ν = {f.grid.nu:.3g}, "
                        f"β/ν = {f.grid.beta_over_nu:.3g}, χ²/n = {f.grid.chi2_per_dof:.3g}."
                    )
                )
            if f.warnings:
                lines.append(
                    _line(f"{len(f.warnings)} warning(s) of the fit, grouped by kind under Fit warnings.")
                )
        neg = a.negative
        if neg is not None and len(neg):
            obs = "δ_ms" if g == "riverbed" else "γ_ms"
            where = "; ".join(
                f"L = {r.L}, Σ = {r.sigma:g}, seed {r.seed}: {getattr(r, a.value):.3g}"
                for r in neg.itertuples(index=False)
            )
            lines.append(
                _line(
                    f"{len(neg)} run(s) ended with {obs} < 0 (the plate finished behind its start: the "
                    f"packing compacted under p and carried it back against the applied shear); {obs} is a "
                    f"signed displacement, so they count in ⟨{obs}⟩ and the fits, as in grainshear fit.",
                    where + ".",
                )
            )
        for name in ("stress_slope", "stress_slope_boundary", "fabric_slope", "jamming"):
            m = a.micro.get(name)
            if isinstance(m, str):
                lines.append(_line(f"Microstructure fit {name.replace('_', ' ')} not possible: {m}"))
        out.append((TITLES.get(g, g), lines))
    return out


def _g(p, name):
    return p.get(name, "?") if isinstance(p, dict) else getattr(p, name, "?")


def warning_groups(ctx) -> list[dict]:
    """The fit warnings of every geometry grouped by kind: one dict per kind with text (plain words),
    counts (one per geometry of the report, "" where none), total and details (title, warning verbatim)."""
    by_geometry = {
        TITLES.get(g, g): list(a.fit.warnings) for g, a in ctx["analyses"].items() if a.fit is not None
    }
    titles = [TITLES.get(g, g) for g in ctx["analyses"]]
    return [
        {
            "key": k.key,
            "text": k.text,
            "counts": [k.counts.get(t, "") for t in titles],
            "total": k.total,
            "details": k.details,
        }
        for k in group_warnings(by_geometry)
    ]


__all__ = ["TITLES", "fit_notes", "verdict_sentences", "warning_groups"]
