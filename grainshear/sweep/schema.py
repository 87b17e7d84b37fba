"""The tables of a sweep's store and the SQL of what readers ask of it; :class:`.store.Store` runs it.

Tables: ``tasks`` (every run a study named: its statepoint, its identity ``run_key`` and how often it was
submitted), ``results`` (one row per finished run), ``preps`` (one row per Sigma = 0 preparation),
``sessions`` (one row per ``sweep`` or ``merge`` invocation), ``studies`` (the TOML text of every study run
into the directory), ``increments`` (one row per Sigma step of an incremental path) and ``checkpoints`` (one
row per checkpoint event). The ``*_COLUMNS`` tuples are the columns the store writes; the ``*_SQL`` texts
the queries of the run table, the step table and the per-point and per-L counts.
"""

from __future__ import annotations

from ..status import CENSORED_STATUSES, STORED_STATUSES, RunStatus

SCHEMA_VERSION = 1

SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS studies (
    study_hash TEXT PRIMARY KEY, name TEXT, source TEXT, toml TEXT NOT NULL, n_tasks INTEGER NOT NULL,
    first_session INTEGER NOT NULL);
CREATE TABLE IF NOT EXISTS sessions (
    session INTEGER PRIMARY KEY AUTOINCREMENT, started_at REAL NOT NULL, ended_at REAL, pid INTEGER,
    host TEXT, version TEXT, scheduler TEXT, n_threads INTEGER, study_hash TEXT, n_tasks INTEGER,
    n_skipped INTEGER, n_submitted INTEGER, n_prep_submitted INTEGER, outcome TEXT);
CREATE TABLE IF NOT EXISTS tasks (
    task_id TEXT PRIMARY KEY, prep_id TEXT NOT NULL, geometry TEXT NOT NULL, dim INTEGER NOT NULL,
    L INTEGER NOT NULL, sigma REAL NOT NULL, seed INTEGER NOT NULL, params TEXT NOT NULL,
    attempts INTEGER NOT NULL DEFAULT 0, added_session INTEGER NOT NULL, run_key TEXT);
CREATE TABLE IF NOT EXISTS preps (
    prep_id TEXT PRIMARY KEY, geometry TEXT NOT NULL, dim INTEGER NOT NULL, L INTEGER NOT NULL,
    seed INTEGER NOT NULL, params TEXT NOT NULL, status TEXT NOT NULL, converged INTEGER, steps INTEGER,
    wall_seconds REAL, task_seconds REAL, phi REAL, measure TEXT, error TEXT, traceback TEXT,
    packing_file TEXT, worker TEXT, version TEXT, session INTEGER NOT NULL, finished_at REAL NOT NULL,
    cpu_seconds REAL);
CREATE TABLE IF NOT EXISTS results (
    task_id TEXT PRIMARY KEY REFERENCES tasks(task_id), status TEXT NOT NULL, observable TEXT,
    value REAL, censored INTEGER, converged INTEGER, steps INTEGER, wall_seconds REAL, task_seconds REAL,
    prepare_steps INTEGER, prepare_seconds REAL, phi_ms REAL, plate_initial TEXT, plate_final TEXT,
    measure TEXT, error TEXT, traceback TEXT, packing_file TEXT, worker TEXT, version TEXT,
    session INTEGER NOT NULL, attempts INTEGER, started_at REAL, finished_at REAL NOT NULL,
    cpu_seconds REAL, source TEXT, merged_at REAL);
CREATE INDEX IF NOT EXISTS tasks_prep ON tasks(prep_id);
CREATE TABLE IF NOT EXISTS increments (
    task_id TEXT NOT NULL REFERENCES tasks(task_id), k INTEGER NOT NULL, sigma REAL NOT NULL,
    status TEXT NOT NULL, observable TEXT, delta_value REAL, value REAL, steps INTEGER, wall_seconds REAL,
    task_seconds REAL, phi_ms REAL, plate_final TEXT, measure TEXT, packing_file TEXT, worker TEXT,
    version TEXT, session INTEGER NOT NULL, finished_at REAL NOT NULL, cpu_seconds REAL,
    PRIMARY KEY (task_id, k));
CREATE TABLE IF NOT EXISTS checkpoints (
    id TEXT NOT NULL, kind TEXT NOT NULL, event TEXT NOT NULL, stage TEXT, step INTEGER, worker TEXT,
    session INTEGER NOT NULL, at REAL NOT NULL);
"""

#: the columns a preparation's row and a run's row share after their values: the microstructure, the error,
#: the kept packing, who computed it and in which session
_OUTCOME = ("measure", "error", "traceback", "packing_file", "worker", "version", "session")
RESULT_COLUMNS = (
    "task_id",
    "status",
    "observable",
    "value",
    "censored",
    "converged",
    "steps",
    "wall_seconds",
    "task_seconds",
    "prepare_steps",
    "prepare_seconds",
    "phi_ms",
    "plate_initial",
    "plate_final",
    *_OUTCOME,
    "attempts",
    "started_at",
    "finished_at",
    "cpu_seconds",
    "source",
    "merged_at",
)
PREP_COLUMNS = (
    "prep_id",
    "geometry",
    "dim",
    "L",
    "seed",
    "params",
    "status",
    "converged",
    "steps",
    "wall_seconds",
    "task_seconds",
    "phi",
    *_OUTCOME,
    "finished_at",
    "cpu_seconds",
)
#: one row per (incremental path, Sigma step): added after schema version 1 was released, created by
#: ``CREATE TABLE IF NOT EXISTS`` when an older store is opened for writing (an additive change: older stores
#: open and resume unchanged, and readers of older stores find no such table)
INCREMENT_COLUMNS = (
    "task_id",
    "k",
    "sigma",
    "status",
    "observable",
    "delta_value",
    "value",
    "steps",
    "wall_seconds",
    "task_seconds",
    "phi_ms",
    "plate_final",
    "measure",
    "packing_file",
    "worker",
    "version",
    "session",
    "finished_at",
    "cpu_seconds",
)
#: one row per checkpoint event of a sweep with checkpoints: a task ``handed_back`` near its worker's deadline,
#: or a finished task ``resumed`` from a checkpoint (``step``: the step it was saved at / resumed from); ``kind``
#: is "prep" (``id`` a prep_id) or "run" (a task_id). With the batched backend, a preparation or run
#: ``read_back`` from the value its batched task kept as it finished (``step``: its last; :mod:`.kept`).
#: Additive, like ``increments``.
CHECKPOINT_COLUMNS = ("id", "kind", "event", "stage", "step", "worker", "session", "at")
#: columns added to existing tables after schema version 1 was released (additive: ``ALTER TABLE ... ADD
#: COLUMN`` when an older store is opened for writing; readers of older stores see them as missing).
#: ``cpu_seconds``: the CPU time (``time.process_time``) of the worker process over the task, beside
#: ``task_seconds``, its wall time (which on shared, oversubscribed cores is up to twice the CPU time).
#: ``tasks.run_key``: the run's identity (:func:`grainshear.sweep.identity.run_key`: its outcome parameters,
#: seed and model revision, without its caps), filled in for older stores when they are opened for writing.
#: ``results.source``: where a merged run came from (a name, not a path; NULL for runs computed in this
#: directory) and ``results.merged_at`` when (Unix seconds).
ADDED_COLUMNS = {
    "tasks": (("run_key", "TEXT"),),
    "results": (("cpu_seconds", "REAL"), ("source", "TEXT"), ("merged_at", "REAL")),
    "preps": (("cpu_seconds", "REAL"),),
    "increments": (("cpu_seconds", "REAL"),),
}
#: statuses of a finished run; FAILED is the only one ``--retry-failed`` runs again
RUN_STATUSES = STORED_STATUSES


def sql_in(statuses) -> str:
    """An SQL ``IN`` list of status values, e.g. ``('strain_cap', 'step_cap')`` (values are fixed enum strings)."""
    return "(" + ", ".join(f"'{RunStatus(s).value}'" for s in sorted(statuses)) + ")"


RUN_SQL = """
SELECT t.task_id, t.geometry, t.dim, t.L, t.sigma, t.seed, t.prep_id, t.params, t.attempts AS submissions,
       r.status, r.observable, r.value, r.censored, r.converged, r.steps, r.wall_seconds, r.task_seconds,
       r.prepare_steps, r.prepare_seconds, r.phi_ms, r.plate_initial, r.plate_final, r.measure, r.error,
       r.traceback, r.packing_file, r.worker, r.version, r.session, r.attempts, r.started_at, r.finished_at,
       {cpu}, {prep_cpu}, {run_key}, {source}, {merged_at},
       p.status AS prepare_status, p.phi AS init_phi, p.measure AS init_measure, p.packing_file AS init_file
FROM tasks t {join} results r ON r.task_id = t.task_id LEFT JOIN preps p ON p.prep_id = t.prep_id
ORDER BY t.geometry, t.dim, t.L, t.sigma, t.seed
"""
STEP_SQL = """
SELECT t.task_id, t.geometry, t.dim, t.L, t.seed, t.sigma AS sigma_path, t.prep_id, t.params,
       i.k, i.sigma, i.status, i.observable, i.delta_value, i.value, i.steps, i.wall_seconds, i.task_seconds,
       i.phi_ms, i.plate_final, i.measure, i.packing_file, i.worker, i.version, i.session, i.finished_at
FROM increments i JOIN tasks t ON t.task_id = i.task_id
ORDER BY t.geometry, t.dim, t.L, t.seed, t.task_id, i.k
"""
_FAILED, _PREPARE_CAP, _MS = RunStatus.FAILED.value, RunStatus.PREPARE_CAP.value, RunStatus.MS.value
POINT_SQL = f"""
SELECT t.geometry, t.dim, t.L, t.sigma, COUNT(*) AS runs,
       SUM(r.status IS NOT NULL AND r.status != '{_FAILED}') AS done,
       SUM(r.status IN {sql_in(CENSORED_STATUSES)}) AS censored,
       SUM(r.status = '{_PREPARE_CAP}') AS prepare_cap,
       SUM(r.status = '{_FAILED}') AS failed, SUM(r.status IS NULL) AS pending,
       SUM(COALESCE(r.steps, 0)) AS steps, SUM(COALESCE(r.task_seconds, 0.0)) AS task_seconds,
       SUM(COALESCE(r.cpu_seconds, 0.0)) AS cpu_seconds, SUM(r.cpu_seconds IS NOT NULL) AS cpu_runs
FROM tasks t LEFT JOIN ({{results}}) r ON r.task_id = t.task_id
GROUP BY t.geometry, t.dim, t.L, t.sigma ORDER BY t.geometry, t.dim, t.L, t.sigma
"""
PREP_SQL = f"""
SELECT geometry, dim, L, COUNT(*) AS preps, SUM(status = '{_MS}') AS done,
       SUM(status = '{_PREPARE_CAP}') AS prepare_cap, SUM(status = '{_FAILED}') AS failed,
       SUM(COALESCE(steps, 0)) AS steps, SUM(COALESCE(task_seconds, 0.0)) AS task_seconds,
       SUM(COALESCE(cpu_seconds, 0.0)) AS cpu_seconds, SUM(cpu_seconds IS NOT NULL) AS cpu_preps
FROM ({{preps}}) GROUP BY geometry, dim, L ORDER BY geometry, dim, L
"""
