"""Reading a sweep's results directory: the run table, the preparations, and per-point counts and cost.

Everything here opens the store read-only, so it is safe while a sweep is writing it.
"""

from __future__ import annotations

import os
import socket

import numpy as np
import pandas as pd

from ..status import RunStatus
from . import identity, layout
from .store import Store, from_json

#: the order parameter of each geometry (the column its values go to)
OBSERVABLES = {"shear": "gamma_ms", "riverbed": "delta_ms"}
_FIRST = ("task_id", "geometry", "dim", "L", "sigma", "seed")
_AFTER = (
    "censored",
    "converged",
    "status",
    "steps",
    "wall_seconds",
    "prepare_steps",
    "prepare_seconds",
    "phi_ms",
    "error",
    "version",
)


def _open(out) -> Store:
    return Store.open_readonly(layout.db_path(out))


def load_results(
    out, include_pending: bool = False, params: bool = True, each_run_once: bool = True
) -> pd.DataFrame:
    """The run table of a sweep: one row per finished run (ms, censored or failed).

    Parameters
    ----------
    out : str or path-like, a sweep's results directory.
    include_pending : bool, also give a row (status "pending", values missing) for every run the studies
        name that has no result yet.
    params : bool, add a ``param_<name>`` column for every model parameter.
    each_run_once : bool, show each run (``run_key``) once: of the same run under different caps, the most
        informative row (:func:`one_per_run`). False gives every stored row (what a committed chunk holds).

    Returns
    -------
    pandas.DataFrame with columns task_id, geometry, dim, L, sigma, seed, then ``gamma_ms`` (simple shear,
    dimensionless) and/or ``delta_ms`` (riverbed, in D), censored, converged, status (the values of
    :class:`~grainshear.status.RunStatus`: "ms", "strain_cap", "step_cap", "prepare_cap", "failed",
    "pending"), steps, wall_seconds (of the driven stage), prepare_steps,
    prepare_seconds (of the shared Sigma = 0 preparation), phi_ms, error, version (of grainshear that computed
    the run), then observable, prep_id, traceback, packing_file (relative to ``out``; None unless kept),
    init_file, worker, session, attempts, submissions, started_at, finished_at (Unix seconds), task_seconds
    (the run's wall time on its worker, s), cpu_seconds (its CPU time, s: missing in runs made before it was
    recorded), prepare_cpu_seconds (the same of its preparation),
    plate_initial_* / plate_final_* (the plate's reference point), the microstructure of the final packing
    (``grainshear.measure.measure_packing`` columns, where it was available), the same of the Sigma = 0
    packing prefixed ``init_``, and the parameters. ``censored`` follows the status (``RunStatus.censored``:
    True for strain_cap and step_cap, False for ms and prepare_cap) and is missing (<NA>) for failed and
    pending runs.

    An incremental path (``param_protocol == "incremental"``) is one row at its largest Sigma: its status and
    value are those of its last step (the cumulative strain; censored when the path flowed); its steps are
    the rows of :func:`load_increments`.

    Examples
    --------
    >>> df = load_results("runs/tiny-2d")                               # doctest: +SKIP
    >>> df[~df.censored.astype(bool)].groupby(["L", "sigma"]).gamma_ms.mean()  # doctest: +SKIP
    """
    with _open(out) as store:
        rows = store.run_rows(include_pending)
    records = []
    for r in rows:
        rec = {k: r[k] for k in _FIRST}
        observable = r["observable"] or OBSERVABLES.get(r["geometry"], "value")
        rec[observable] = np.nan if r["value"] is None else float(r["value"])
        status = RunStatus(r["status"] or RunStatus.PENDING)
        rec["status"] = status.value
        rec["converged"] = None if r["converged"] is None else bool(r["converged"])
        rec["censored"] = status.censored if status.has_value or status is RunStatus.PREPARE_CAP else None
        for k in _AFTER:
            if k not in rec:
                rec[k] = r[k]
        rec["observable"] = observable
        for k in (
            "prep_id",
            "traceback",
            "packing_file",
            "init_file",
            "worker",
            "session",
            "attempts",
            "submissions",
            "started_at",
            "finished_at",
            "task_seconds",
            "cpu_seconds",
            "prepare_cpu_seconds",
            "prepare_status",
            "run_key",
            "source",
            "merged_at",
        ):
            rec[k] = r[k]
        run_params = from_json(r["params"])
        if rec["run_key"] is None:  # a task registered before run keys (a read-only older store)
            rec["run_key"] = identity.run_key(run_params, r["seed"])
        rec["cap"] = identity.cap_of(run_params)
        for name in ("plate_initial", "plate_final"):
            for axis, v in zip("xyz", from_json(r[name]) or []):
                rec[f"{name}_{axis}"] = v
        for k, v in (from_json(r["measure"]) or {}).items():
            rec.setdefault(k, v)
        rec["init_phi"] = r["init_phi"]
        for k, v in (from_json(r["init_measure"]) or {}).items():
            rec.setdefault(f"init_{k}", v)
        if params:
            for k, v in from_json(r["params"]).items():
                if k not in ("geometry", "dim", "L", "sigma"):
                    rec[f"param_{k}"] = v
        records.append(rec)
    df = pd.DataFrame.from_records(records)
    if df.empty:
        df = pd.DataFrame(columns=[*_FIRST, *_AFTER])
    return _typed(one_per_run(df) if each_run_once else df)


def one_per_run(df: pd.DataFrame) -> pd.DataFrame:
    """The run table with each run once: of the rows of one ``run_key`` (the same run under different caps,
    :mod:`.identity`), the most informative: a run that reached MS before one that was stopped; of two that
    ended, the larger cap; of two stopped, the one that got farther (the larger |value|); then the smaller
    task_id. Rows without a value (failed, pending) come last. The same rule as the merge's
    (:func:`grainshear.study.merge.merge`)."""
    if df.empty or "run_key" not in df or not df.run_key.duplicated().any():
        return df
    ended = (df.status == RunStatus.MS.value).astype(int)
    has = df.status.isin([s.value for s in RunStatus if s.has_value or s is RunStatus.PREPARE_CAP]).astype(
        int
    )
    vals = df[[c for c in OBSERVABLES.values() if c in df]].abs().max(axis=1).fillna(-1.0)
    reach = df.cap.where(ended == 1, vals) if "cap" in df else vals
    order = pd.DataFrame({"k": df.run_key, "e": -ended, "h": -has, "r": -reach, "t": df.task_id})
    keep = order.sort_values(["k", "e", "h", "r", "t"]).drop_duplicates("k").index
    return df.loc[sorted(keep)]


def _typed(df: pd.DataFrame) -> pd.DataFrame:
    for k in ("censored", "converged"):
        if k in df:
            df[k] = df[k].astype("boolean")
    for k in ("dim", "L", "seed", "steps", "prepare_steps", "session", "attempts", "submissions"):
        if k in df:
            df[k] = df[k].astype("Int64")
    for k in df.columns:  # JSON null -> NaN in float columns (measurements write NaN for absent components)
        if df[k].dtype == object and k not in ("error", "traceback", "status", "version", "observable"):
            vals = df[k].dropna()
            if len(vals) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
                df[k] = df[k].astype(float)
    return df.reset_index(drop=True)


def load_increments(out, params: bool = False) -> pd.DataFrame:
    """The step table of a sweep's incremental paths: one row per (path, Sigma step) run.

    Parameters
    ----------
    out : str or path-like, a sweep's results directory (one without incremental paths, or a store made
        before the ``increments`` table existed, gives an empty table).
    params : bool, add a ``param_<name>`` column for every model parameter of the path.

    Returns
    -------
    pandas.DataFrame with columns task_id (the path's run id), geometry, dim, L, seed, k (step index, from 1),
    sigma (the step's Sigma, dimensionless), sigma_path (the path's largest Sigma), sigma_step, then
    ``delta_gamma_ms`` (the step's strain increment, dimensionless; riverbed ``delta_delta_ms``, in D) and
    ``gamma_ms`` (the cumulative strain from the Sigma = 0 packing; riverbed ``delta_ms``), status (ms,
    strain_cap, step_cap or failed: a path ends at its first censored or failed step), censored, steps,
    wall_seconds, task_seconds, phi_ms, plate_final_*, the step end state's microstructure, packing_file
    (with ``keep_packings``), prep_id, worker, version, session, finished_at.
    """
    with _open(out) as store:
        rows = store.step_rows()
    records = []
    for r in rows:
        observable = r["observable"] or OBSERVABLES.get(r["geometry"], "value")
        pr = from_json(r["params"])
        status = RunStatus(r["status"])
        rec = {k: r[k] for k in ("task_id", "geometry", "dim", "L", "seed", "k", "sigma", "sigma_path")}
        rec["sigma_step"] = pr.get("sigma_step")
        rec[f"delta_{observable}"] = np.nan if r["delta_value"] is None else float(r["delta_value"])
        rec[observable] = np.nan if r["value"] is None else float(r["value"])
        rec["status"] = status.value
        rec["censored"] = status.censored if status.has_value else None
        for k in ("steps", "wall_seconds", "task_seconds", "phi_ms", "observable"):
            rec[k] = r[k]
        for axis, v in zip("xyz", from_json(r["plate_final"]) or []):
            rec[f"plate_final_{axis}"] = v
        for k, v in (from_json(r["measure"]) or {}).items():
            rec.setdefault(k, v)
        for k in ("packing_file", "prep_id", "worker", "version", "session", "finished_at"):
            rec[k] = r[k]
        if params:
            for k, v in pr.items():
                if k not in ("geometry", "dim", "L", "sigma"):
                    rec[f"param_{k}"] = v
        records.append(rec)
    df = pd.DataFrame.from_records(records)
    if df.empty:
        df = pd.DataFrame(columns=["task_id", "geometry", "dim", "L", "seed", "k", "sigma", "status"])
    df = _typed(df)
    if "k" in df:
        df["k"] = df["k"].astype("Int64")
    return df


def load_preps(out) -> pd.DataFrame:
    """One row per Sigma = 0 preparation: prep_id, geometry, dim, L, seed, status ("ms", "prepare_cap" or
    "failed", values of :class:`~grainshear.status.RunStatus`), converged, steps, wall_seconds, task_seconds, phi, error, packing_file, worker, version,
    session, finished_at, and the preparation's microstructure prefixed ``init_``."""
    with _open(out) as store:
        rows = store.prep_rows()
    records = []
    for r in rows:
        measure = from_json(r.pop("measure")) or {}
        r.pop("params")
        r.update({f"init_{k}": v for k, v in measure.items()})
        records.append(r)
    return _typed(pd.DataFrame.from_records(records))


def load_sessions(out) -> pd.DataFrame:
    """One row per ``sweep`` invocation on ``out``: when, where, how many runs it skipped and submitted, and
    how it ended ("complete", "interrupted", "error: ...", or missing when it was killed)."""
    with _open(out) as store:
        return pd.DataFrame.from_records(store.session_rows())


def point_summary(out) -> pd.DataFrame:
    """Per (geometry, dim, L, sigma): runs named, done, censored, prepare_cap, failed, pending, and cost.

    ``done`` counts every finished run but the failed ones; of those, ``censored`` the ones cut off at a cap
    of the driven stage and ``prepare_cap`` the ones whose preparation never reached MS (not censored: no
    observation; :mod:`grainshear.status`).

    Returns
    -------
    DataFrame with columns geometry, dim, L, sigma, runs, done, censored, prepare_cap, failed, pending, steps (driven
    stage, summed), task_seconds (wall time of the runs' tasks, summed), cpu_seconds (their CPU time, summed,
    over the runs that recorded it), cpu_runs (how many did: runs made before CPU time was recorded have
    none); preparations are counted per L by :func:`prep_summary`.
    """
    with _open(out) as store:
        return pd.DataFrame.from_records(store.point_counts())


def prep_summary(out) -> pd.DataFrame:
    """Per (geometry, dim, L): preparations done, not converged (prepare_cap), failed, steps, task_seconds
    (wall time, summed), cpu_seconds (CPU time, summed where recorded) and cpu_preps (how many recorded it)."""
    with _open(out) as store:
        return pd.DataFrame.from_records(store.prep_counts())


def running_sweep(out) -> str | None:
    """A description of the sweep holding ``out``'s lock ("pid N on HOST"), or None.

    Reads the lock file's text (it is emptied on release) and, on this host, checks that the process lives;
    it takes no lock itself.
    """
    try:
        with open(layout.lock_path(out)) as fh:
            text = fh.read().strip()
    except OSError:
        return None
    parts = text.split()
    if len(parts) != 4 or parts[0] != "pid":
        return None
    if parts[3] == socket.gethostname():
        try:
            os.kill(int(parts[1]), 0)
        except (ProcessLookupError, ValueError):
            return None
        except PermissionError:
            pass
    return text
