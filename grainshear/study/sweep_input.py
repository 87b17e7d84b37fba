"""A study's run table, sessions and costs read from its sweep directory, and its analysis from there.

The analysis itself is pure over the table (:func:`grainshear.study.analysis_input.analyse_table`); this
module is the one that opens the sweep's SQLite store (through :mod:`grainshear.sweep`).
"""

from __future__ import annotations

import dataclasses
import os

import pandas as pd

from .analysis_input import StudyAnalysis, analyse_table


def study_table(spec, sweep_dir) -> pd.DataFrame:
    """The rows of ``spec``'s runs in the run table of ``sweep_dir`` (a directory may hold other studies)."""
    from ..sweep import load_results

    ids = {p.task_id for p in spec.statepoints()}
    if not os.path.exists(os.path.join(os.fspath(sweep_dir), "sweep.sqlite")):
        return pd.DataFrame(columns=["task_id", "L", "sigma", "status"])
    df = load_results(sweep_dir, include_pending=True, params=False)
    return df[df["task_id"].isin(ids)].reset_index(drop=True)


def own_runs(spec, runs: pd.DataFrame) -> tuple[pd.DataFrame, int]:
    """The rows of ``runs`` (a run table of :func:`grainshear.sweep.load_results`) that are ``spec``'s own runs,
    and how many other rows were left out; the whole table when none of its runs is the study's (a pilot of
    another study). So ``grainshear plan STUDY --from DIR`` reads the runs the report's fit of STUDY reads."""
    if "task_id" not in runs.columns:
        return runs, 0
    ids = {p.task_id for p in spec.statepoints()}
    mine = runs["task_id"].isin(ids)
    if not mine.any():
        return runs, 0
    return runs[mine].reset_index(drop=True), int((~mine).sum())


def sweep_sessions(sweep_dir) -> pd.DataFrame:
    """One row per sweep session on ``sweep_dir`` (every invocation, resumed ones included): session,
    started_at, ended_at (Unix seconds), wall_seconds, n_tasks, n_skipped, n_submitted, n_threads, version,
    outcome. Empty when nothing has run there."""
    from ..sweep import load_sessions

    cols = [
        "session",
        "started_at",
        "ended_at",
        "wall_seconds",
        "n_tasks",
        "n_skipped",
        "n_submitted",
        "n_threads",
        "version",
        "outcome",
    ]
    if not os.path.exists(os.path.join(os.fspath(sweep_dir), "sweep.sqlite")):
        return pd.DataFrame(columns=cols)
    s = load_sessions(sweep_dir)
    if s.empty:
        return pd.DataFrame(columns=cols)
    start = pd.to_numeric(s["started_at"], errors="coerce")
    end = pd.to_numeric(s["ended_at"], errors="coerce")
    s = s.assign(wall_seconds=(end - start).where(end.notna()))
    return s[[c for c in cols if c in s.columns]].reset_index(drop=True)


def _costs(spec, sweep_dir) -> tuple[float, float]:
    """(core-seconds of the study's Sigma = 0 preparations, wall seconds of the sweep sessions)."""
    from ..sweep import load_preps

    prep_s = wall = 0.0
    if os.path.exists(os.path.join(os.fspath(sweep_dir), "sweep.sqlite")):
        preps = load_preps(sweep_dir)
        ids = {p.prep_id for p in spec.statepoints()}
        if len(preps):
            mine = preps[preps["prep_id"].isin(ids)]
            prep_s = float(pd.to_numeric(mine["task_seconds"], errors="coerce").fillna(0.0).sum())
        sessions = sweep_sessions(sweep_dir)
        if len(sessions):
            wall = float(sessions["wall_seconds"].fillna(0.0).clip(lower=0.0).sum())
    return prep_s, wall


def analyse_study(spec, sweep_dir, geometry: str, *, n_bootstrap: int = 200, seed: int = 0) -> StudyAnalysis:
    """Analyse one geometry's study from its sweep directory (what is there; pending runs are counted).

    Parameters
    ----------
    spec : SweepSpec, the study.
    sweep_dir : its sweep results directory (need not exist yet: then nothing is finished).
    geometry : "shear3d", "shear2d" or "riverbed".
    n_bootstrap : int >= 0, bootstrap resamplings of the critical fit.
    seed : int, seed of the bootstrap.

    Returns
    -------
    StudyAnalysis. A fit that cannot be made (too few points, every run censored, ...) leaves ``fit`` None
    and says why in ``fit_error``; nothing is raised for it.
    """
    table = study_table(spec, sweep_dir)
    prep_s, wall = _costs(spec, sweep_dir)
    a = analyse_table(
        spec,
        table,
        geometry,
        n_bootstrap=n_bootstrap,
        seed=seed,
        prep_core_seconds=prep_s,
        sweep_wall_seconds=wall,
    )
    increments = None
    if spec.incremental:  # the incremental protocol: one row per (path, Sigma step)
        from ..sweep import load_increments

        increments = load_increments(sweep_dir)
    return dataclasses.replace(a, sessions=sweep_sessions(sweep_dir), increments=increments)


__all__ = ["analyse_study", "study_table", "sweep_sessions"]
