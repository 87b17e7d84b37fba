"""The paper's whole study at a chosen scale: the sweeps, the fits and measurements, and one report.

``reproduce(scale, out)`` runs the shipped study of each geometry (3D and 2D simple shear, the 2D riverbed)
at the scale ``smoke``, ``small`` or ``paper`` with :func:`grainshear.sweep.run_sweep` (resumable: a second
call runs only what is missing), analyses each with :func:`grainshear.study.analyse_study` (the critical fit
of :func:`grainshear.analysis.fit_critical` and the microstructure fits), and writes
``out/report/index.html`` and ``report.md`` with :func:`grainshear.report.build_report`: every figure of the
paper drawn from these data, and each published number of ``paper-values.toml`` beside the measured one.

This module is the orchestrator only; the shipped studies, their scales, the published numbers and the
report's input (:class:`~grainshear.study.StudyAnalysis`) live in :mod:`grainshear.study`, and their names
are re-exported here for the callers that import them from ``grainshear.reproduce``.

    out/studies/<geometry>.toml     the study files used (copies)
    out/sweeps/<geometry>/          each geometry's sweep results directory (SQLite store, packings)
    out/report/                     index.html, report.md, figures/ (PNG and PDF), tables/ (CSV, JSON)
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ._version import __version__
from .atomic import check_writable_dir, write_text
from .errors import ParameterError
from .report import build_report
from .study import (
    BOOTSTRAP,
    GEOMETRIES,
    analyse_study,
    check_geometries,
    check_scale,
    load_study,
    paper_values,
)
from .study.planner.lookahead import more_data_line
from .study.sweep_input import study_table
from .sweep import StoreError


def check_workers(workers) -> int | None:
    """``workers`` as an int >= 1 (or None), else ParameterError."""
    if workers is None:
        return None
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise ParameterError(f"workers must be an integer >= 1 (got {workers!r})")
    return int(workers)


@dataclass(frozen=True, eq=False)
class ReproduceResult:
    """What :func:`reproduce` did.

    Attributes
    ----------
    scale : str; out : str; report_dir : str; index_html, report_md : str, the report's paths.
    analyses : dict geometry -> StudyAnalysis.
    figures : list of FigureEntry (drawn or skipped, with the reason).
    comparison : DataFrame, the published numbers beside the measured ones.
    wall_seconds : float, this call's wall time; sweep_seconds : float, of which running the sweeps.
    complete : bool, every run of every study finished.
    failed : int, runs recorded as failed.
    """

    scale: str
    out: str
    report_dir: str
    index_html: str
    report_md: str
    analyses: dict = field(repr=False)
    figures: list = field(repr=False)
    comparison: pd.DataFrame = field(repr=False)
    wall_seconds: float = 0.0
    sweep_seconds: float = 0.0
    complete: bool = True
    failed: int = 0


def source_revision() -> str:
    """The git commit of the grainshear source that runs (with "+ uncommitted changes in: ..." when its
    tracked files differ from it), or "not a git checkout". Best effort: any failure says so."""
    import subprocess

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    try:
        head = subprocess.run(
            ["git", "-C", root, "rev-parse", "--short=12", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", root, "status", "--porcelain", "--untracked-files=no", "--", "grainshear"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout
    except (OSError, subprocess.SubprocessError):
        return "not a git checkout"
    files = [line[3:] for line in dirty.splitlines() if line.strip()]
    if files:
        shown = ", ".join(files[:6]) + (f" and {len(files) - 6} more" if len(files) > 6 else "")
        return f"{head} + uncommitted changes in: {shown}"
    return head


def sweep_dir(out, geometry: str) -> str:
    """The sweep results directory of ``geometry`` under a reproduce directory ``out``."""
    return os.path.join(os.fspath(out), "sweeps", geometry)


def check_out(out, name: str = "out") -> str:
    """``out`` as a str path, refusing an existing path that is not a directory (ParameterError)."""
    if out is None or (isinstance(out, str) and not out.strip()):
        raise ParameterError(f"{name} must name a directory (got an empty path)")
    return check_writable_dir(os.fspath(out), name)


def check_report_only(out, geometries) -> None:
    """A report without sweeps needs a reproduce directory: ParameterError, naming what ``out`` holds
    instead, when none of ``geometries`` has a sweep store under ``out/sweeps/``."""
    from .sweep.layout import db_path

    if any(os.path.isfile(db_path(sweep_dir(out, g))) for g in geometries):
        return
    if os.path.isfile(db_path(out)):
        raise ParameterError(
            f"--report-only: {out!r} is a sweep's results directory, not a reproduce directory (no "
            f"sweeps/<geometry>/ in it); fit it with `grainshear fit {out}`, or give the --out of a "
            "`grainshear reproduce`"
        )
    raise ParameterError(
        f"--report-only: {out!r} holds no reproduce study (none of "
        f"{', '.join(f'sweeps/{g}/' for g in geometries)}); give the --out of a `grainshear reproduce`, or "
        "drop --report-only to run the study"
    )


def more_data(spec, out) -> str:
    """The report's "What more data would buy" line of one study's sweep directory (the planner's next batch,
    :func:`grainshear.study.planner.lookahead.more_data_line`), on the runs the report's fit reads: the
    study's own (:func:`grainshear.study.sweep_input.study_table`), not every run the directory holds."""
    try:
        runs = study_table(spec, out)
    except StoreError as exc:
        return f"not computed ({exc})"
    runs = runs[runs["status"] != "pending"] if "status" in runs else runs
    if runs.empty:
        return "not computed (no run has finished yet)"
    return more_data_line(spec, runs.reset_index(drop=True))


def _where(scheduler) -> str | None:
    """The provenance's "where" of a scheduler argument: its address (None for the embedded cluster)."""
    if scheduler is None or isinstance(scheduler, str):
        return scheduler
    address = getattr(getattr(scheduler, "scheduler", None), "address", None)  # a distributed.Client
    return f"Dask cluster at {address}" if address else "a Dask cluster given as a Client"


def reproduce(
    scale: str,
    out,
    *,
    workers: int | None = None,
    scheduler=None,
    geometries=GEOMETRIES,
    run: bool = True,
    progress=None,
    log=None,
    command: str | None = None,
    retries: int = 2,
    retry_failed: bool = False,
    fast: bool = False,
    checkpoint_every: float | None = None,
    handback_margin: float = 30.0,
    bundle_seconds: float | None = None,
    friction: float = 0.0,
    backend: str = "serial",
    batch_size: int | None = None,
    device: str | None = None,
) -> ReproduceResult:
    """Run the paper's study at ``scale`` into ``out`` and write the report (resumable).

    Parameters
    ----------
    scale : "smoke" (minutes on 2 cores; the pipeline's check), "small" (about an hour on 2 cores) or
        "paper" (the paper's design: cluster work).
    out : path of the directory to write (created; re-running continues the sweeps there).
    workers : int >= 1 or None, worker processes of the embedded Dask cluster (default one per core).
    scheduler : None, the address of a running Dask scheduler, or a ``distributed.Client``.
    geometries : which of "shear3d", "shear2d", "riverbed" to run (default all three).
    run : False skips the sweeps and reports on what ``out`` holds (a partial report when runs are missing),
        on the study files in ``out/studies`` where they exist (the studies as run), else the shipped ones.
    progress : callable(SweepProgress) or None, given each sweep's progress.
    log : callable(str) or None, told each stage ("sweep shear2d: 288 runs", "fit shear2d", ...).
    command : str or None, the command line to state in the report (default: this Python call).
    retries : int >= 0, resubmissions of a task whose worker died (see :func:`~grainshear.sweep.run_sweep`).
    retry_failed : bool, run again the runs recorded as failed (by default a failed run counts as finished).
    fast : bool, run with :func:`~grainshear.params.fast_settings` (the FIRE finish, a denser random start
        in 2D shear): gamma_ms unchanged run by run, about half the steps. Other runs than the plain study's,
        so give it an ``out`` of its own.
    checkpoint_every, handback_margin, bundle_seconds : checkpoints every so many seconds, the hand-back
        before a worker's deadline, bundles of short runs: as :func:`~grainshear.sweep.run_sweep` takes them
        (for a cluster whose jobs have walltimes, e.g. a Client of :func:`~grainshear.sweep.slurm_cluster`).
    friction : float >= 0, the Coulomb coefficient mu given to every study (frictional grains; simple shear
        only, so with ``geometries`` ("shear2d", "shear3d"); not with ``fast``). Units: D = m = p = 1.
    backend, batch_size, device : "serial" or "batched", as :func:`~grainshear.sweep.run_sweep` takes them;
        the batched backend runs simple shear only, so ask for the geometries shear2d and shear3d with it.

    Returns
    -------
    ReproduceResult.

    Raises
    ------
    ParameterError, SweepSpecError
        Bad input, before anything is written.
    SweepLockedError
        Another sweep holds one of the sweep directories.
    """
    t0 = time.perf_counter()
    check_scale(scale)
    geometries = check_geometries(geometries)
    workers = check_workers(workers)
    if workers is not None and scheduler is not None:
        raise ParameterError("give workers (an embedded cluster) or scheduler (a running one), not both")
    out = check_out(out)
    if not run:
        check_report_only(out, geometries)
    # checked before anything is written
    specs = {g: load_study(scale, g, fast, friction) for g in geometries}
    as_run = {}
    if not run:
        # a report on what ``out`` holds is a report on the study as it was run: its own study file, which a
        # later change of the shipped study (or of the fast settings) must not replace
        from .sweep import SweepSpec

        for g in geometries:
            path = os.path.join(out, "studies", f"{g}.toml")
            if os.path.isfile(path):
                specs[g] = as_run[g] = SweepSpec.from_toml(path)
    if backend != "serial":
        from .sweep.runner import check_backend

        for g, spec in specs.items():
            try:
                check_backend(backend, batch_size, spec.statepoints(), checkpoint_every, bundle_seconds)
            except ParameterError as exc:
                raise ParameterError(f"geometry {g}: {exc}") from None
    say = log or (lambda msg: None)
    revision = source_revision()
    if command is None:
        command = f"grainshear.reproduce.reproduce({scale!r}, {out!r})"

    os.makedirs(os.path.join(out, "studies"), exist_ok=True)
    for g in geometries:
        if g in as_run:
            say(f"report on {g} as run: {os.path.join(out, 'studies', f'{g}.toml')}")
        else:
            write_text(os.path.join(out, "studies", f"{g}.toml"), specs[g].text)

    sweep_seconds = 0.0
    if run:
        from .compiled import compile_notice
        from .sweep import run_sweep

        notice = compile_notice() if scheduler is None else None
        if notice:
            say(notice)
        from .sweep.cluster import connected

        ts = time.perf_counter()
        with connected(workers, scheduler) as client:
            for g in geometries:
                spec = specs[g]
                say(f"sweep {g}: {spec.n_runs} runs ({spec.source})")
                s = run_sweep(
                    spec,
                    sweep_dir(out, g),
                    scheduler=client,
                    progress=progress,
                    retries=retries,
                    retry_failed=retry_failed,
                    checkpoint_every=checkpoint_every,
                    handback_margin=handback_margin,
                    bundle_seconds=bundle_seconds,
                    backend=backend,
                    batch_size=batch_size,
                    device=device,
                )
                say(
                    f"sweep {g}: {s.done} done ({s.censored} censored), {s.failed} failed, "
                    f"{s.executed} run now{f' in {s.bundles} bundles' if s.bundles else ''}, "
                    f"{s.wall_seconds:.0f} s"
                )
        sweep_seconds = time.perf_counter() - ts

    analyses = {}
    for g in geometries:
        say(f"analyse {g}")
        analyses[g] = analyse_study(specs[g], sweep_dir(out, g), g, n_bootstrap=BOOTSTRAP[scale])
    say("what more data would buy")
    plan = {g: more_data(specs[g], sweep_dir(out, g)) for g in geometries}
    say("figures and report")
    rep = build_report(
        analyses,
        os.path.join(out, "report"),
        scale=scale,
        command=command,
        version=__version__,
        revision=revision,
        paper=paper_values(),
        started=t0,
        sweep_seconds=sweep_seconds,
        workers=workers,
        scheduler=_where(scheduler),
        study_dir=out,
        plan=plan,
    )
    return ReproduceResult(
        scale=scale,
        out=out,
        report_dir=rep.report_dir,
        index_html=rep.index_html,
        report_md=rep.report_md,
        analyses=analyses,
        figures=rep.figures,
        comparison=rep.comparison,
        wall_seconds=time.perf_counter() - t0,
        sweep_seconds=sweep_seconds,
        complete=all(a.complete for a in analyses.values()),
        failed=sum(a.counts["failed"] for a in analyses.values()),
    )


__all__ = [
    "ReproduceResult",
    "check_out",
    "check_report_only",
    "check_workers",
    "more_data",
    "reproduce",
    "source_revision",
    "sweep_dir",
]
