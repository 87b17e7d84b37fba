"""The report's two pages, index.html and report.md, from the analyses, the figures and the comparison.

Both say the same things in the same order: what was run and at what cost, whether it is complete, the
published numbers beside the measured ones (and plainly which disagree), the fit warnings, every figure with
its caption, and the failures. Paths to figures and tables are relative, so the report directory can be
moved or committed as it is.
"""

from __future__ import annotations

import html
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

_TITLES = {"shear3d": "3D simple shear", "shear2d": "2D simple shear", "riverbed": "2D riverbed"}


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
                "geometry": _TITLES.get(g, g),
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
                    "geometry": _TITLES.get(g, g),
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
                "geometry": _TITLES.get(r.geometry, r.geometry or "all"),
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
            f"Disagrees: {_TITLES.get(r.geometry, r.geometry or 'all')}, {r.quantity}: paper "
            f"{format_value(r.paper, r.paper_err)}, this study {format_value(r.ours, r.ours_err)} "
            f"({r.n_sigma:.1f} combined standard deviations apart)."
        )
    for r in nm.itertuples(index=False):
        out.append(f"Not measured: {_TITLES.get(r.geometry, r.geometry or 'all')}, {r.quantity}: {r.note}.")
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
            out.append((_TITLES.get(g, g), [f"No critical fit: {a.fit_error}"]))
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
            out.append((_TITLES.get(g, g), lines))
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


# ----------------------------------------------------------------------------------------------------------
# Markdown


def _ext(path: str) -> str:
    return path.rsplit(".", 1)[-1].upper()


def _md_cell(s) -> str:
    return str(s).replace("|", "\\|").replace("\n", " ")


def _md_table(rows: list[dict]) -> str:
    if not rows:
        return "(none)\n"
    cols = list(rows[0])
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    lines += ["| " + " | ".join(_md_cell(r[c]) for c in cols) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def render_markdown(ctx) -> str:
    """report.md."""
    out = [
        f"# Clark et al. (2018) reproduced by grainshear: {ctx['scale']} scale\n",
        (
            "Critical scaling near the yielding transition in granular media, Phys. Rev. E 97, 062901 "
            "(2018): every figure drawn from this study's data, and the published numbers beside ours.\n"
        ),
        f"> {SCALE_NOTES[ctx['scale']]}\n",
    ]
    if ctx["facts"]["pending"]:
        out.append(
            f"> **This report is partial**: {ctx['facts']['pending']} of {ctx['facts']['named']} runs "
            "have not been run; re-run the command to continue the sweeps and rewrite the report.\n"
        )
    out.append("## Provenance\n")
    out += [f"- **{k}**: `{v}`" if k == "Command" else f"- **{k}**: {v}" for k, v in provenance(ctx)]
    out.append("\n## Studies\n")
    out.append(_md_table(study_rows(ctx)))
    sessions = session_rows(ctx)
    if sessions:
        out.append("Every sweep session (a re-run resumes: it runs only what the directory lacks):\n")
        out.append(_md_table(sessions))
    out.append("## Published numbers beside this study's\n")
    out += [f"- {s}" for s in verdict_sentences(ctx)]
    out.append("")
    out.append(_md_table(comparison_display(ctx)))
    out.append(
        "Uncertainties: the paper's as printed (scatter across fit windows plus one standard deviation); "
        "ours the same construction from `fit_critical` for Σ_c, ν, β/ν, and the fits' standard errors "
        "otherwise. `|Δ|/σ` is the difference over the combined error; *agrees* means ≤ 1.\n"
    )
    out.append("## Fits\n")
    for title, lines in fit_notes(ctx):
        out.append(f"**{title}**\n")
        out += [f"- {line}" for line in lines]
        out.append("")
    out.append("## Figures\n")
    for e in ctx["figures"]:
        ref = f" — paper {e.paper_ref}" if e.paper_ref else " — not shown in the paper"
        out.append(f"### {e.name}: {e.title}{ref}\n")
        if e.skipped:
            out.append(f"**Not drawn**: {e.skipped}\n")
            out.append(f"{e.caption}\n")
            continue
        out.append(f"![{e.name}]({e.files[0]})\n")
        links = ", ".join(f"[{_ext(f)}]({f})" for f in e.files)
        out.append(f"{e.caption} ({links})\n")
    out.append("## Tables\n")
    out += [f"- [{t}]({t})" for t in ctx["tables"]]
    errs = [(g, a.errors) for g, a in ctx["analyses"].items() if a.errors]
    if errs:
        out.append("\n## Failed runs\n")
        for g, msgs in errs:
            out += [f"- {_TITLES.get(g, g)}: {m}" for m in msgs]
    return "\n".join(out) + "\n"


# ----------------------------------------------------------------------------------------------------------
# HTML

_CSS = """
body { font-family: Georgia, 'Times New Roman', serif; max-width: 72rem; margin: 2rem auto; padding: 0 1rem;
       color: #222; line-height: 1.45; }
h1 { font-size: 1.6rem; } h2 { border-bottom: 1px solid #ccc; margin-top: 2.2rem; }
table { border-collapse: collapse; font-size: 0.85rem; margin: 0.8rem 0; }
th, td { border: 1px solid #ccc; padding: 0.25rem 0.45rem; vertical-align: top; text-align: left; }
th { background: #f3f3f3; }
.note { background: #fff8e1; border-left: 4px solid #f0b400; padding: 0.5rem 0.8rem; }
.partial { background: #fdecea; border-left: 4px solid #d93025; padding: 0.5rem 0.8rem; }
.agrees { background: #e6f4ea; } .disagrees { background: #fce8e6; } .notmeasured { background: #f1f3f4; }
.uninformative { background: #fef7e0; }
figure { margin: 1.5rem 0; } figure img { max-width: 100%; border: 1px solid #eee; }
figcaption { font-size: 0.9rem; } code { font-size: 0.85rem; }
.skipped { color: #a50e0e; }
"""


def _esc(s) -> str:
    return html.escape(str(s))


def _html_table(rows: list[dict], row_class=None) -> str:
    if not rows:
        return "<p>(none)</p>"
    cols = list(rows[0])
    head = "<tr>" + "".join(f"<th>{_esc(c)}</th>" for c in cols) + "</tr>"
    body = []
    for r in rows:
        cls = f' class="{row_class(r)}"' if row_class else ""
        body.append(f"<tr{cls}>" + "".join(f"<td>{_esc(r[c])}</td>" for c in cols) + "</tr>")
    return "<table>\n" + head + "\n" + "\n".join(body) + "\n</table>"


def render_html(ctx) -> str:
    """index.html."""
    p = []
    title = f"Clark et al. (2018) reproduced by grainshear: {ctx['scale']} scale"
    p.append(
        f'<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n<title>{_esc(title)}</title>'
        f"\n<style>{_CSS}</style>\n</head>\n<body>"
    )
    p.append(f"<h1>{_esc(title)}</h1>")
    p.append(
        "<p><em>Critical scaling near the yielding transition in granular media</em>, Phys. Rev. E 97, "
        "062901 (2018): every figure drawn from this study's data, and the published numbers beside ours."
        "</p>"
    )
    p.append(f'<p class="note">{_esc(SCALE_NOTES[ctx["scale"]])}</p>')
    if ctx["facts"]["pending"]:
        p.append(
            f'<p class="partial"><strong>This report is partial</strong>: {ctx["facts"]["pending"]} of '
            f"{ctx['facts']['named']} runs have not been run; re-run the command to continue the sweeps "
            "and rewrite the report.</p>"
        )
    p.append("<h2>Provenance</h2>\n<ul>")
    for k, v in provenance(ctx):
        val = f"<code>{_esc(v)}</code>" if k == "Command" else _esc(v)
        p.append(f"<li><strong>{_esc(k)}</strong>: {val}</li>")
    p.append("</ul>")
    p.append("<h2>Studies</h2>")
    p.append(_html_table(study_rows(ctx)))
    sessions = session_rows(ctx)
    if sessions:
        p.append("<p>Every sweep session (a re-run resumes: it runs only what the directory lacks):</p>")
        p.append(_html_table(sessions))
    p.append("<h2>Published numbers beside this study's</h2>\n<ul>")
    p += [f"<li>{_esc(s)}</li>" for s in verdict_sentences(ctx)]
    p.append("</ul>")
    p.append(_html_table(comparison_display(ctx), row_class=lambda r: r["verdict"].replace(" ", "")))
    p.append(
        "<p>Uncertainties: the paper's as printed (scatter across fit windows plus one standard deviation); "
        "ours the same construction from <code>fit_critical</code> for Σ_c, ν, β/ν, and the fits' standard "
        "errors otherwise. |Δ|/σ is the difference over the combined error; <em>agrees</em> means ≤ 1.</p>"
    )
    p.append("<h2>Fits</h2>")
    for t, lines in fit_notes(ctx):
        p.append(f"<h3>{_esc(t)}</h3>\n<ul>" + "".join(f"<li>{_esc(x)}</li>" for x in lines) + "</ul>")
    p.append("<h2>Figures</h2>")
    for e in ctx["figures"]:
        ref = f"paper {e.paper_ref}" if e.paper_ref else "not shown in the paper"
        head = f'<h3 id="{_esc(e.name)}">{_esc(e.name)}: {_esc(e.title)} <small>({_esc(ref)})</small></h3>'
        if e.skipped:
            p.append(
                f'{head}\n<p class="skipped"><strong>Not drawn</strong>: {_esc(e.skipped)}</p>'
                f"<p>{_esc(e.caption)}</p>"
            )
            continue
        links = " ".join(f'<a href="{_esc(f)}">{_esc(_ext(f))}</a>' for f in e.files)
        p.append(
            f'{head}\n<figure><img src="{_esc(e.files[0])}" alt="{_esc(e.title)}">'
            f"<figcaption>{_esc(e.caption)} [{links}]</figcaption></figure>"
        )
    p.append(
        "<h2>Tables</h2>\n<ul>"
        + "".join(f'<li><a href="{_esc(t)}">{_esc(t)}</a></li>' for t in ctx["tables"])
        + "</ul>"
    )
    errs = [(g, a.errors) for g, a in ctx["analyses"].items() if a.errors]
    if errs:
        p.append("<h2>Failed runs</h2>\n<ul>")
        for g, msgs in errs:
            p += [f"<li>{_esc(_TITLES.get(g, g))}: {_esc(m)}</li>" for m in msgs]
        p.append("</ul>")
    p.append("</body>\n</html>\n")
    return "\n".join(p)


__all__ = [
    "SCALE_NOTES",
    "comparison_display",
    "session_rows",
    "fit_notes",
    "provenance",
    "render_html",
    "render_markdown",
    "study_rows",
    "summary_facts",
    "verdict_sentences",
]
