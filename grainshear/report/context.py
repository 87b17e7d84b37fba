"""The one context both pages of the report are rendered from (index.html and report.md say the same things
in the same order): plain display data (strings, lists of dicts) built once from the analyses, the
figures and the comparison, so that the templates only lay it out.

The order is the order a reader digs in: per geometry, does the study reproduce the paper (the headline,
:mod:`grainshear.report.headline`); every figure; the full comparison; the fit details and the warnings
grouped by kind (:mod:`grainshear.report.notes`); the studies and sessions; provenance last. Paths
are relative to the study directory (``DIR``, the report's parent); nothing names the machine's file system.
"""

from __future__ import annotations

import math
import os
import re
import shlex
import socket
import time

from .comparison import format_value
from .headline import headline
from .notes import TITLES, fit_notes, verdict_sentences, warning_groups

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
    "medium": (
        "Medium scale: designs the study planner (grainshear plan) chose for a few core-hours with the fast "
        "settings: a Sigma grid close around the paper's critical point and runs per point falling with L, "
        "so the sizes stay smaller than the paper's; each headline says what its fit can and cannot tell."
    ),
    "paper": "Paper scale: the paper's design (its L ranges, Sigma values and 200 runs per point).",
    "large": (
        "Large: a study grown in batches across sessions towards the paper's sizes (grainshear merge, "
        "grainshear plan --from), the medium study's runs included; a partial report counts the runs still "
        "to come, and each headline says what its fit can and cannot tell at the sizes reached so far."
    ),
}


def _hours(seconds: float) -> str:
    return f"{seconds / 3600:.3g}"


def _dur(seconds: float) -> str:
    s = round(seconds)
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d} ({seconds:.0f} s)"


def _wall(seconds: float) -> str:
    """A sweep's wall time, or why there is none (a directory whose runs were all merged in from tables)."""
    return _dur(seconds) if seconds > 0 else "not recorded (the runs were merged in, not swept here)"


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
                "sweep wall": _wall(a.sweep_wall_seconds),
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
    return [
        {
            "geometry": TITLES.get(r.geometry, r.geometry or "all"),
            "quantity": r.quantity,
            "key": f"{r.section}.{r.key}",
            "paper": format_value(r.paper, r.paper_err),
            "ours": format_value(r.ours, r.ours_err),
            "|Δ|/σ": f"{r.n_sigma:.1f}" if isinstance(r.n_sigma, float) and math.isfinite(r.n_sigma) else "—",
            "verdict": r.verdict,
            "note": r.note,
        }
        for r in ctx["comparison"].itertuples(index=False)
    ]


def overview(ctx) -> str:
    """One line: runs, failures, compute and wall time of the whole study."""
    f = ctx["facts"]
    text = f"{f['named']} runs, {f['finished']} finished"
    if f["failed"]:
        text += f", {f['failed']} failed"
    if math.isfinite(f["censored_fraction"]):
        text += f", {f['censored_fraction']:.0%} of those with a value censored"
    return text + (
        f"; {_hours(f['core_seconds'])} core-hours; sweep wall time {_wall(f['sweep_wall'])}"
        f"; {len(ctx['analyses'])} geometr{'y' if len(ctx['analyses']) == 1 else 'ies'}."
    )


def relative_command(command: str, study_dir) -> str:
    """``command`` with the study directory written as ``DIR`` (the value of ``--out``, and any argument
    inside it, relative to it), so that the report names nothing of the machine's file system.

    Examples
    --------
    >>> relative_command("grainshear reproduce --scale small --out /work/runs/small --report-only", None)
    'grainshear reproduce --scale small --out DIR --report-only'
    """
    try:
        words = shlex.split(command)
    except ValueError:
        return command
    root = os.path.abspath(os.fspath(study_dir)) if study_dir is not None else None
    out = []
    for i, w in enumerate(words):
        if i and words[i - 1] == "--out":
            out.append("DIR")
        elif w.startswith("--out="):
            out.append("--out=DIR")
        elif root and os.path.isabs(w) and (w == root or w.startswith(root + os.sep)):
            out.append(os.path.join("DIR", os.path.relpath(w, root)).rstrip("/."))
        else:
            out.append(w)
    return shlex.join(out)


def _hide_paths(text: str, study_dir) -> str:
    """``text`` with the study directory's absolute path written as DIR."""
    if study_dir is None:
        return text
    root = os.path.abspath(os.fspath(study_dir))
    return re.sub(re.escape(root) + r"(?=/|\b|$)", "DIR", text)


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
        ("Command", relative_command(ctx["command"], ctx.get("study_dir"))),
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
        ("Wall time of every sweep session", _wall(f["sweep_wall"])),
        (
            "Compute",
            (f"{_hours(f['core_seconds'])} core-hours (task time of the runs and their Σ = 0 preparations)"),
        ),
    ]


def _ext(path: str) -> str:
    return path.rsplit(".", 1)[-1].upper()


def _first_sentence(text: str) -> str:
    """The caption's first sentence (up to the first ". " outside parentheses)."""
    depth = 0
    for i, ch in enumerate(text):
        depth += ch == "("
        depth -= ch == ")"
        if depth == 0 and ch == "." and text[i + 1 : i + 2] in (" ", ""):
            return text[: i + 1]
    return text


def figure_rows(ctx) -> list[dict]:
    """One dict per figure: name, title, ref ("paper Fig. 2(d)" or "not shown in the paper"), paper_ref,
    caption, skipped (None or why), files (list of dicts: path, ext), image (the PNG, or None)."""
    return [
        {
            "name": e.name,
            "geometry": e.geometry,
            "title": e.title,
            "paper_ref": e.paper_ref,
            "ref": f"paper {e.paper_ref}" if e.paper_ref else "not shown in the paper",
            "caption": e.caption,
            "caption_head": _first_sentence(e.caption),
            "caption_rest": e.caption[len(_first_sentence(e.caption)) :].strip(),
            "skipped": e.skipped,
            "files": [{"path": f, "ext": _ext(f)} for f in e.files],
            "image": e.files[0] if e.files and not e.skipped else None,
        }
        for e in ctx["figures"]
    ]


def failed_runs(ctx) -> list[tuple[str, str]]:
    """(geometry title, message) of the failed runs' distinct errors."""
    return [
        (TITLES.get(g, g), _hide_paths(m, ctx.get("study_dir")))
        for g, a in ctx["analyses"].items()
        for m in a.errors
    ]


def build_context(ctx) -> dict:
    """The template context: ``ctx`` (analyses, scale, command, version, revision, comparison, figures,
    tables, workers, scheduler, sweep_seconds, written_at, wall_seconds; optionally study_dir, the study
    directory, and plan, geometry -> a planner's one line) with every display part added."""
    ctx = dict(ctx)
    ctx.setdefault("study_dir", None)
    ctx.setdefault("plan", None)
    ctx["facts"] = summary_facts(ctx)
    figs = figure_rows(ctx)
    ctx.update(
        title=f"Clark et al. (2018) reproduced by grainshear: {ctx['scale']} scale",
        overview=overview(ctx),
        scale_note=SCALE_NOTES[ctx["scale"]],
        provenance=provenance(ctx),
        studies=study_rows(ctx),
        sessions=session_rows(ctx),
        verdicts=verdict_sentences(ctx),
        verdict_summary=verdict_sentences(ctx)[0],
        comparison_rows=comparison_display(ctx),
        fit_notes=fit_notes(ctx),
        warning_groups=warning_groups(ctx),
        geometry_titles=[TITLES.get(g, g) for g in ctx["analyses"]],
        figure_rows=figs,
        headlines=[
            headline(a, ctx["comparison"], figs, TITLES, ctx["plan"]) for a in ctx["analyses"].values()
        ],
        failed_runs=failed_runs(ctx),
    )
    return ctx


__all__ = [
    "SCALE_NOTES",
    "build_context",
    "comparison_display",
    "failed_runs",
    "figure_rows",
    "overview",
    "provenance",
    "relative_command",
    "session_rows",
    "study_rows",
    "summary_facts",
]
