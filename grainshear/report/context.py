"""The one context both pages of the report are rendered from (index.html and report.md say the same things
in the same order): plain display data (strings, lists of dicts) built once from the analyses, the
figures and the comparison, so that the templates only lay it out.
"""

from __future__ import annotations

import math
import socket
import time

from .comparison import AGREES, DESIGN, DISAGREES, NO_ERRORS, NOT_MEASURED, UNINFORMATIVE, format_value

#: one line on what each scale is good for
SCALE_NOTES = {
    "smoke": (
        "Smoke scale: a check that the whole pipeline runs (minutes on 2 cores). The systems are tiny "
        "and the ensembles a few runs per point, so the fitted numbers below are dominated by noise and "
        "finite-size effects; they are shown to exercise the report, not as a measurement."
    ),
    "small": (
        "Small scale: the largest study that finishes in under an hour on 2 cores. The sizes are "
        "smaller and the ensembles much smaller than the paper's (200 runs per point), so expect larger "
        "uncertainties and finite-size bias; disagreements with the paper are reported as measured."
    ),
    "paper": "Paper scale: the paper's design (its L ranges, Sigma values and 200 runs per point).",
}

TITLES = {"shear3d": "3D simple shear", "shear2d": "2D simple shear", "riverbed": "2D riverbed"}


def _hours(seconds: float) -> str:
    return f"{seconds / 3600:.3g}"


def _dur(seconds: float) -> str:
    s = round(seconds)
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d} ({seconds:.0f} s)"


def _sigma_list(values) -> str:
    return ", ".join(f"{v:g}" for v in sorted(values))


def summary_facts(ctx) -> dict:
    """The numbers the report opens with (runs, censoring, cost), from a report context."""
    an = ctx["analyses"]
    named = sum(a.counts["named"] for a in an.values())
    finished = sum(a.counts["finished"] for a in an.values())
    censored = sum(a.counts["censored"] for a in an.values())
    valued = sum(a.counts["ms"] + a.counts["censored"] for a in an.values())
    core = sum(a.run_core_seconds + a.prep_core_seconds for a in an.values())
    return {
        "named": named,
        "finished": finished,
        "pending": named - finished,
        "failed": sum(a.counts["failed"] for a in an.values()),
        "prepare_cap": sum(a.counts["prepare_cap"] for a in an.values()),
        "censored": censored,
        "censored_fraction": censored / valued if valued else math.nan,
        "core_seconds": core,
        "sweep_wall": sum(a.sweep_wall_seconds for a in an.values()),
    }


def study_rows(ctx) -> list[dict]:
    """One dict per geometry for the studies table."""
    rows = []
    for g, a in ctx["analyses"].items():
        c = a.counts
        rows.append(
            {
                "geometry": TITLES.get(g, g),
                "study": f"studies/{g}.toml ({a.spec.name})",
                "L": ", ".join(map(str, sorted(a.spec.L))),
                "sigma": _sigma_list(a.spec.sigma),
                "runs per point": a.spec.runs,
                "runs": c["named"],
                "finished": c["finished"],
                "MS": c["ms"],
                "censored": f"{c['censored']} ({a.censored_fraction:.1%})"
                if c["ms"] + c["censored"]
                else "0",
                "max censored per point": (
                    f"{a.max_point_censored_fraction:.0%}"
                    if math.isfinite(a.max_point_censored_fraction)
                    else "—"
                ),
                "prep. not MS": c["prepare_cap"],
                "value < 0": c.get("negative", 0),
                "failed": c["failed"],
                "pending": c["pending"],
                "core-hours": _hours(a.run_core_seconds + a.prep_core_seconds),
                "sweep wall": _dur(a.sweep_wall_seconds),
            }
        )
    return rows


def _count(v) -> str:
    try:
        return str(int(v))
    except (TypeError, ValueError):
        return "—"


def session_rows(ctx) -> list[dict]:
    """One dict per sweep session of each geometry: when, how long, how many runs it ran, how it ended."""
    rows = []
    for g, a in ctx["analyses"].items():
        s = getattr(a, "sessions", None)
        if s is None:
            continue
        for r in s.itertuples(index=False):
            wall = r.wall_seconds
            rows.append(
                {
                    "geometry": TITLES.get(g, g),
                    "session": r.session,
                    "started": time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime(r.started_at)) + " UTC",
                    "wall": _dur(wall) if isinstance(wall, float) and math.isfinite(wall) else "killed",
                    "runs named": _count(r.n_tasks),
                    "already done": _count(r.n_skipped),
                    "submitted": _count(r.n_submitted),
                    "workers": _count(r.n_threads),
                    "version": r.version,
                    "outcome": r.outcome or "killed",
                }
            )
    return rows


def comparison_display(ctx) -> list[dict]:
    """The comparison table as display strings."""
    out = []
    for r in ctx["comparison"].itertuples(index=False):
        out.append(
            {
                "geometry": TITLES.get(r.geometry, r.geometry or "all"),
                "quantity": r.quantity,
                "key": f"{r.section}.{r.key}",
                "paper": format_value(r.paper, r.paper_err),
                "ours": format_value(r.ours, r.ours_err),
                "|Δ|/σ": f"{r.n_sigma:.1f}"
                if isinstance(r.n_sigma, float) and math.isfinite(r.n_sigma)
                else "—",
                "verdict": r.verdict,
                "note": r.note,
            }
        )
    return out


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
            "within the combined errors (|Δ| ≤ sqrt(σ_paper² + σ_ours²)) and with an uncertainty smaller "
            f"than the value; {len(unin)} lie within the errors only because this study's uncertainty is "
            f"larger than its value (uninformative); {len(dis)} disagree."
        )
    ]
    for r in dis.itertuples(index=False):
        out.append(
            f"Disagrees: {TITLES.get(r.geometry, r.geometry or 'all')}, {r.quantity}: paper "
            f"{format_value(r.paper, r.paper_err)}, this study {format_value(r.ours, r.ours_err)} "
            f"({r.n_sigma:.1f} combined standard deviations apart)."
        )
    for r in nm.itertuples(index=False):
        out.append(f"Not measured: {TITLES.get(r.geometry, r.geometry or 'all')}, {r.quantity}: {r.note}.")
    if len(noerr):
        out.append(f"{len(noerr)} number(s) have no uncertainty on either side and are not judged.")
    n_design = int((cmp["verdict"] == DESIGN).sum())
    if n_design:
        out.append(
            f"{n_design} row(s) are design choices of the study (sizes, runs per point, windows), "
            "listed for comparison with the paper's, not results."
        )
    return out


def fit_notes(ctx) -> list[tuple[str, list[str]]]:
    """Per geometry: the fit's failure or its warnings (the FitResult's, verbatim)."""
    out = []
    for g, a in ctx["analyses"].items():
        if a.fit is None:
            out.append((TITLES.get(g, g), [f"No critical fit: {a.fit_error}"]))
        else:
            f = a.fit
            lines = [
                (
                    f"Reported window X_max = {f.X_max:g}, L_min = {f.L_min:g}: {f.n_points} points, "
                    f"χ²/n = {f.chi2_per_dof:.3g} (n = {f.dof})."
                )
            ]
            if a.fit_note:
                lines.insert(0, f"Outside the paper's method: {a.fit_note}.")
            if f.bootstrap_err is not None:
                lines.append(
                    "Bootstrap over runs ("
                    + str(f.n_bootstrap)
                    + " resamplings): "
                    + ", ".join(f"{k} ± {v:.2g}" for k, v in f.bootstrap_err.items())
                    + "."
                )
            if f.grid is not None:
                lines.append(
                    f"Grid-search cross-check: Σ_c = {f.grid.sigma_c:.4g}, ν = {f.grid.nu:.3g}, "
                    f"β/ν = {f.grid.beta_over_nu:.3g}, χ²/n = {f.grid.chi2_per_dof:.3g}."
                )
            lines += [f"Warning: {w}" for w in f.warnings]
            out.append((TITLES.get(g, g), lines))
        neg = a.negative
        if neg is not None and len(neg):
            obs = "δ_ms" if g == "riverbed" else "γ_ms"
            where = "; ".join(
                f"L = {r.L}, Σ = {r.sigma:g}, seed {r.seed}: {getattr(r, a.value):.3g}"
                for r in neg.head(8).itertuples(index=False)
            )
            out[-1][1].append(
                f"{len(neg)} run(s) ended with {obs} < 0 (the plate finished behind its start, "
                f"against the applied shear); the exponential statistics need {obs} ≥ 0, so they "
                f"are left out of ⟨{obs}⟩ and the fits: {where}" + (" ..." if len(neg) > 8 else "")
            )
        for name in ("stress_slope", "stress_slope_boundary", "fabric_slope", "jamming"):
            m = a.micro.get(name)
            if isinstance(m, str):
                out[-1][1].append(f"Microstructure fit {name.replace('_', ' ')} not possible: {m}")
    return out


def provenance(ctx) -> list[tuple[str, str]]:
    """(label, value) pairs: command, version, when, where, workers, wall time, cost."""
    f = ctx["facts"]
    where = ctx.get("scheduler") or (
        f"embedded Dask cluster, {ctx['workers']} worker(s)"
        if ctx.get("workers")
        else "embedded Dask cluster, one worker per core"
    )
    status = (
        "complete: every run finished"
        if f["pending"] == 0
        else f"PARTIAL: {f['finished']} of {f['named']} runs finished, {f['pending']} not run yet"
    )
    return [
        ("Command", ctx["command"]),
        ("grainshear version", ctx["version"]),
        ("Source revision", ctx.get("revision") or "not recorded"),
        ("Scale", ctx["scale"]),
        ("Status", status),
        ("Written", time.strftime("%Y-%m-%d %H:%M:%S %Z", time.localtime(ctx["written_at"]))),
        ("Host", socket.gethostname()),
        ("Workers", where),
        (
            "Runs",
            (
                f"{f['named']} named, {f['finished']} finished, {f['failed']} failed, "
                f"{f['prepare_cap']} with a Σ = 0 preparation that never reached MS"
            ),
        ),
        (
            "Censored runs",
            f"{f['censored']} ({f['censored_fraction']:.1%} of the runs with a value); the "
            "analysis keeps them (exponential maximum-likelihood mean)"
            if math.isfinite(f["censored_fraction"])
            else "none finished",
        ),
        (
            "Wall time of this command",
            _dur(ctx["wall_seconds"]) + f", of which sweeps {_dur(ctx['sweep_seconds'])}",
        ),
        ("Wall time of every sweep session", _dur(f["sweep_wall"])),
        (
            "Compute",
            (f"{_hours(f['core_seconds'])} core-hours (task time of the runs and their Σ = 0 preparations)"),
        ),
    ]


def _ext(path: str) -> str:
    return path.rsplit(".", 1)[-1].upper()


def figure_rows(ctx) -> list[dict]:
    """One dict per figure: name, title, ref ("paper Fig. 2(d)" or "not shown in the paper"), paper_ref,
    caption, skipped (None or why), files (list of dicts: path, ext), image (the PNG, or None)."""
    out = []
    for e in ctx["figures"]:
        out.append(
            {
                "name": e.name,
                "geometry": e.geometry,
                "title": e.title,
                "paper_ref": e.paper_ref,
                "ref": f"paper {e.paper_ref}" if e.paper_ref else "not shown in the paper",
                "caption": e.caption,
                "skipped": e.skipped,
                "files": [{"path": f, "ext": _ext(f)} for f in e.files],
                "image": e.files[0] if e.files and not e.skipped else None,
            }
        )
    return out


def failed_runs(ctx) -> list[tuple[str, str]]:
    """(geometry title, message) of the failed runs' distinct errors."""
    return [(TITLES.get(g, g), m) for g, a in ctx["analyses"].items() for m in a.errors]


def build_context(ctx) -> dict:
    """The template context: ``ctx`` (analyses, scale, command, version, revision, comparison, figures,
    tables, workers, scheduler, sweep_seconds, written_at, wall_seconds) with every display part added."""
    ctx = dict(ctx)
    ctx["facts"] = summary_facts(ctx)
    ctx.update(
        title=f"Clark et al. (2018) reproduced by grainshear: {ctx['scale']} scale",
        scale_note=SCALE_NOTES[ctx["scale"]],
        provenance=provenance(ctx),
        studies=study_rows(ctx),
        sessions=session_rows(ctx),
        verdicts=verdict_sentences(ctx),
        comparison_rows=comparison_display(ctx),
        fit_notes=fit_notes(ctx),
        figure_rows=figure_rows(ctx),
        failed_runs=failed_runs(ctx),
    )
    return ctx


__all__ = [
    "SCALE_NOTES",
    "TITLES",
    "build_context",
    "comparison_display",
    "failed_runs",
    "figure_rows",
    "fit_notes",
    "provenance",
    "session_rows",
    "study_rows",
    "summary_facts",
    "verdict_sentences",
]
