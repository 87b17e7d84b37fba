"""The report of a reproduction: every figure of the paper drawn from the user's data, and the published
numbers beside the measured ones, as ``index.html`` and ``report.md`` in one self-contained directory.

:func:`build_report` takes the per-geometry analyses (:class:`grainshear.study.StudyAnalysis`) and writes

    report/index.html, report/report.md
    report/figures/<name>.png, .pdf        every figure (paper numbering; extras named extra_<geometry>_*)
    report/tables/comparison.csv           the published numbers beside ours
    report/tables/points_<geometry>.csv    <gamma_ms>, Y = <gamma_ms>^-1 and errors per (Sigma, L)
    report/tables/windows_<geometry>.csv   the window scan of the critical fit (Figs. 8, 9)
    report/tables/fit_<geometry>.json      the whole FitResult

The directory is built beside the old one and swapped in whole at the end (:func:`grainshear.atomic.atomic_path`),
so a reader never sees half a report. Both pages are rendered from one context
(:func:`grainshear.report.context.build_context`) by the jinja2 templates of ``report/templates/``.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass, field

import pandas as pd

from ..atomic import atomic_path
from .comparison import ComparisonRow, comparison_rows, comparison_table, format_value
from .context import build_context
from .figures import FigureEntry, draw_figures
from .render import render_html, render_markdown


@dataclass(frozen=True, eq=False)
class Report:
    """A written report: its directory, the two pages, the figures and the comparison table."""

    report_dir: str
    index_html: str
    report_md: str
    figures: list = field(repr=False)
    comparison: pd.DataFrame = field(repr=False)
    tables: tuple = ()


def _write_tables(analyses: dict, comparison: pd.DataFrame, table_dir: str) -> list[str]:
    os.makedirs(table_dir, exist_ok=True)
    names = []

    def put(name, text):
        with open(os.path.join(table_dir, name), "w", newline="") as fh:
            fh.write(text)
        names.append(f"tables/{name}")

    put("comparison.csv", comparison.to_csv(index=False))
    for g, a in analyses.items():
        if a.points is not None:
            put(f"points_{g}.csv", a.points.to_csv(index=False))
        if a.fit is not None:
            put(f"windows_{g}.csv", a.fit.windows.to_csv(index=False))
            put(f"fit_{g}.json", json.dumps(a.fit.to_dict(), indent=2, default=str) + "\n")
    return names


def build_report(
    analyses: dict,
    report_dir,
    *,
    scale: str,
    command: str,
    version: str,
    paper: dict,
    started: float | None = None,
    sweep_seconds: float = 0.0,
    workers: int | None = None,
    scheduler: str | None = None,
    revision: str | None = None,
    study_dir=None,
    plan: dict | None = None,
) -> Report:
    """Write the report of ``analyses`` into ``report_dir`` (replacing an old one only once complete).

    Parameters
    ----------
    analyses : dict geometry -> StudyAnalysis.
    report_dir : the directory to (re)write.
    scale : "smoke", "small" or "paper"; command : the command line that made it; version : grainshear's.
    paper : the parsed paper-values.toml.
    started : ``time.perf_counter()`` when the command began (for its wall time; default now).
    sweep_seconds : wall time the command spent in the sweeps.
    workers, scheduler : where the sweeps ran (for the provenance).
    revision : the source revision when the command began (:func:`grainshear.reproduce.source_revision`).
    study_dir : the study directory (the report's parent by default): the report names it ``DIR`` and
        writes every path relative to it.
    plan : dict geometry -> one line of what a planner predicts more data would buy, or None ("not
        computed" in the report).

    Returns
    -------
    Report.
    """
    report_dir = os.fspath(report_dir)
    os.makedirs(os.path.dirname(os.path.abspath(report_dir)), exist_ok=True)
    with atomic_path(report_dir) as tmp:
        os.makedirs(tmp)
        comparison = comparison_table(paper, analyses)
        figures = draw_figures(analyses, os.path.join(tmp, "figures"), paper)
        tables = _write_tables(analyses, comparison, os.path.join(tmp, "tables"))
        t_start = time.perf_counter() if started is None else started
        ctx = build_context(
            {
                "analyses": analyses,
                "scale": scale,
                "command": command,
                "version": version,
                "revision": revision,
                "comparison": comparison,
                "figures": figures,
                "tables": tables,
                "workers": workers,
                "scheduler": scheduler,
                "sweep_seconds": sweep_seconds,
                "written_at": time.time(),
                "wall_seconds": time.perf_counter() - t_start,
                "study_dir": study_dir
                if study_dir is not None
                else os.path.dirname(os.path.abspath(report_dir)),
                "plan": plan,
            }
        )
        for name, text in (("report.md", render_markdown(ctx)), ("index.html", render_html(ctx))):
            with open(os.path.join(tmp, name), "w", encoding="utf-8") as fh:
                fh.write(text)
    return Report(
        report_dir=report_dir,
        index_html=os.path.join(report_dir, "index.html"),
        report_md=os.path.join(report_dir, "report.md"),
        figures=figures,
        comparison=comparison,
        tables=tuple(tables),
    )


__all__ = [
    "ComparisonRow",
    "FigureEntry",
    "Report",
    "build_context",
    "build_report",
    "comparison_rows",
    "comparison_table",
    "draw_figures",
    "format_value",
]
