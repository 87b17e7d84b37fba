"""The results store of a sweep: one SQLite file in WAL mode, written by one process (the sweep's client).

Tables: ``tasks`` (every run a study named: its statepoint and how often it was submitted), ``results`` (one
row per finished run, ms / censored / failed), ``preps`` (one row per Sigma = 0 preparation), ``sessions``
(one row per ``sweep`` invocation), ``studies`` (the TOML text of every study run into the directory) and
``increments`` (one row per Sigma step of an incremental path, committed as each step ends).
A task is done when it has a row in ``results``. Every write is one transaction, so a killed sweep leaves
whole rows or none. Values are plain SQL types and JSON text: nothing is ever unpickled.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import sqlite3
import time
from pathlib import Path

from ..status import RunStatus
from . import identity
from .schema import (
    ADDED_COLUMNS,
    CHECKPOINT_COLUMNS,
    INCREMENT_COLUMNS,
    POINT_SQL,
    PREP_COLUMNS,
    PREP_SQL,
    RESULT_COLUMNS,
    RUN_SQL,
    RUN_STATUSES,
    SCHEMA,
    SCHEMA_VERSION,
    STEP_SQL,
    sql_in,
)

__all__ = [
    "Store",
    "StoreError",
    "from_json",
    "to_json",
    "ADDED_COLUMNS",
    "CHECKPOINT_COLUMNS",
    "INCREMENT_COLUMNS",
    "POINT_SQL",
    "PREP_COLUMNS",
    "PREP_SQL",
    "RESULT_COLUMNS",
    "RUN_SQL",
    "RUN_STATUSES",
    "SCHEMA",
    "SCHEMA_VERSION",
    "STEP_SQL",
    "sql_in",
]


class StoreError(RuntimeError):
    """The results directory holds no store, or one this version cannot read."""


def to_json(obj) -> str | None:
    """JSON text with non-finite floats as null (standard JSON); None stays None."""
    if obj is None:
        return None

    def clean(v):
        if isinstance(v, float) and not math.isfinite(v):
            return None
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [clean(x) for x in v]
        return v

    return json.dumps(clean(obj), allow_nan=False)


def from_json(text):
    """Inverse of :func:`to_json` (null floats stay None)."""
    return None if text is None else json.loads(text)


def _check_sqlite_file(path: str) -> None:
    """StoreError unless ``path`` starts with SQLite's header and, without a write-ahead log beside it, is as
    long as its header says (a file cut short, e.g. copied off a full disk, is refused before SQLite opens
    it: SQLite would add -wal and -shm files beside it before failing)."""
    with open(path, "rb") as fh:
        head = fh.read(100)
    if len(head) < 100 or not head.startswith(b"SQLite format 3\x00"):
        raise StoreError(f"{path}: not a sweep store (not an SQLite database file)")
    page = int.from_bytes(head[16:18], "big")
    page = 65536 if page == 1 else page
    pages = int.from_bytes(head[28:32], "big")
    valid_count = head[24:28] == head[92:96]  # the in-header size is trusted when these agree
    wal = path + "-wal"  # with a write-ahead log, SQLite completes the file from it (a torn checkpoint)
    in_wal = os.path.isfile(wal) and os.path.getsize(wal) > 0
    if valid_count and pages and not in_wal and os.path.getsize(path) < page * pages:
        raise StoreError(
            f"{path}: not a sweep store (cut short: {os.path.getsize(path)} bytes of {page * pages})"
        )


class Store:
    """A sweep's SQLite store. Open with :meth:`open` (read-write; creates it) or :meth:`open_readonly`.

    Parameters
    ----------
    conn : sqlite3.Connection (use the constructors).
    path : str.
    """

    def __init__(self, conn: sqlite3.Connection, path: str, readonly: bool):
        self.conn = conn
        self.path = path
        self.readonly = readonly

    # ----------------------------------------------------------------- opening
    @classmethod
    def open(cls, path) -> Store:
        """Open (creating if missing) for writing: WAL journal, synchronous=NORMAL (a committed transaction
        survives the death of the process), foreign keys on."""
        path = os.fspath(path)
        conn = sqlite3.connect(path, timeout=30.0, isolation_level=None)
        try:
            tables = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
            if tables:  # an existing file: check what it is before changing anything in it
                row = (
                    conn.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()
                    if "meta" in tables
                    else None
                )
                if row is None or row[0] != str(SCHEMA_VERSION):
                    raise StoreError(
                        f"{path}: not a sweep store of schema version {SCHEMA_VERSION} (found "
                        f"{'version ' + row[0] if row else 'other tables'}); use another --out"
                    )
        except sqlite3.DatabaseError as exc:
            conn.close()
            raise StoreError(f"{path}: not a sweep store ({exc}); use another --out") from exc
        except StoreError:
            conn.close()
            raise
        conn.execute("PRAGMA journal_mode=WAL")
        conn.execute("PRAGMA synchronous=NORMAL")
        conn.execute("PRAGMA foreign_keys=ON")
        store = cls(conn, path, readonly=False)
        with store.transaction():
            for statement in SCHEMA.split(";"):  # not executescript, which would commit on its own
                if statement.strip():
                    conn.execute(statement)
            for table, added in ADDED_COLUMNS.items():
                have = store.columns(table)
                for name, kind in added:
                    if name not in have:
                        conn.execute(f"ALTER TABLE {table} ADD COLUMN {name} {kind}")
            missing = conn.execute("SELECT task_id, params, seed FROM tasks WHERE run_key IS NULL").fetchall()
            if missing:  # a store made before run keys: fill them in from each task's parameters
                conn.executemany(
                    "UPDATE tasks SET run_key = ? WHERE task_id = ?",
                    [(identity.run_key(json.loads(p), seed), t) for t, p, seed in missing],
                )
            if not conn.execute("SELECT 1 FROM meta WHERE key = 'schema_version'").fetchone():
                conn.execute("INSERT INTO meta VALUES ('schema_version', ?)", (str(SCHEMA_VERSION),))
                conn.execute("INSERT INTO meta VALUES ('created_at', ?)", (repr(time.time()),))
        return store

    @classmethod
    def open_readonly(cls, path) -> Store:
        """Open an existing store for reading only (safe while a sweep writes it)."""
        path = os.fspath(path)
        if not os.path.isfile(path):
            raise StoreError(f"no sweep store at {path} (is this a sweep's --out directory?)")
        _check_sqlite_file(path)  # before SQLite opens it: a damaged file would gain -wal and -shm files
        uri = Path(path).resolve().as_uri() + "?mode=ro"
        conn = sqlite3.connect(uri, uri=True, timeout=30.0, isolation_level=None)
        try:
            row = conn.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()
        except sqlite3.DatabaseError as exc:
            conn.close()
            raise StoreError(f"{path}: not a sweep store ({exc})") from exc
        if row is None or int(row[0]) != SCHEMA_VERSION:
            conn.close()
            raise StoreError(f"{path}: unknown store schema version {row and row[0]!r}")
        return cls(conn, path, readonly=True)

    def close(self) -> None:
        if not self.readonly:
            with contextlib.suppress(sqlite3.OperationalError):  # a reader holds the WAL: checkpoint later
                self.conn.execute("PRAGMA wal_checkpoint(TRUNCATE)")
        self.conn.close()

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def transaction(self):
        """``with store.transaction():`` one BEGIN IMMEDIATE ... COMMIT (ROLLBACK on error)."""
        return _Transaction(self.conn)

    # ----------------------------------------------------------------- sessions and studies
    def begin_session(self, **info) -> int:
        info.setdefault("started_at", time.time())
        with self.transaction():
            return self.add_session(**info)

    def add_session(self, **info) -> int:
        """Insert a row of ``sessions`` (its columns ``info``) in the caller's transaction; its number."""
        cols = ", ".join(info)
        cur = self.conn.execute(
            f"INSERT INTO sessions ({cols}) VALUES ({', '.join('?' * len(info))})", tuple(info.values())
        )
        rowid = cur.lastrowid
        assert rowid is not None  # an INSERT sets it
        return int(rowid)

    def update_session(self, session: int, **info) -> None:
        sets = ", ".join(f"{k} = ?" for k in info)
        with self.transaction():
            self.conn.execute(f"UPDATE sessions SET {sets} WHERE session = ?", (*info.values(), session))

    def add_study(self, spec, session: int) -> None:
        """Record the study (its TOML text) and register every task it names (existing tasks are kept)."""
        points = spec.statepoints()
        with self.transaction():
            self.add_meta(
                identity.META_KEY, json.dumps(identity.study_identity(points[0].params), sort_keys=True)
            )
            self.conn.execute(
                "INSERT OR IGNORE INTO studies VALUES (?, ?, ?, ?, ?, ?)",
                (spec.study_hash, spec.name, spec.source, spec.text, len(points), session),
            )
            self.add_tasks(
                (p.task_id, p.prep_id, p.geometry, p.dim, p.L, p.sigma, p.seed, to_json(p.params), session,
                 identity.run_key(p.params, p.seed))
                for p in points
            )  # fmt: skip

    def add_meta(self, key: str, value: str) -> None:
        """Record ``key`` = ``value`` in ``meta`` unless it holds ``key`` already (the caller's transaction)."""
        self.conn.execute("INSERT OR IGNORE INTO meta VALUES (?, ?)", (key, value))

    def add_tasks(self, rows) -> None:
        """Register tasks, each (task_id, prep_id, geometry, dim, L, sigma, seed, params (JSON text),
        added_session, run_key), no submission yet; a registered task is kept (the caller's transaction)."""
        self.conn.executemany(
            "INSERT OR IGNORE INTO tasks (task_id, prep_id, geometry, dim, L, sigma, seed, params,"
            " attempts, added_session, run_key) VALUES (?, ?, ?, ?, ?, ?, ?, ?, 0, ?, ?)",
            list(rows),
        )

    # ----------------------------------------------------------------- queries
    def finished(self, include_failed: bool = True) -> dict:
        """{task_id: status} of the runs with a result (failed ones only when ``include_failed``)."""
        q = "SELECT task_id, status FROM results" + (
            "" if include_failed else f" WHERE status != '{RunStatus.FAILED.value}'"
        )
        return dict(self.conn.execute(q).fetchall())

    def preps(self) -> dict:
        """{prep_id: row dict} of every recorded preparation."""
        have = self.columns("preps")
        cols = ", ".join(c if c in have else f"NULL AS {c}" for c in PREP_COLUMNS)
        cur = self.conn.execute(f"SELECT {cols} FROM preps")
        return {r[0]: dict(zip(PREP_COLUMNS, r)) for r in cur.fetchall()}

    def count(self, table: str) -> int:
        if table not in ("tasks", "results", "preps", "sessions", "studies", "increments", "checkpoints"):
            raise ValueError(f"no table {table!r}")
        return int(self.conn.execute(f"SELECT COUNT(*) FROM {table}").fetchone()[0])

    def query(self, sql: str, params=()) -> list:
        """Rows of a read query, as dicts."""
        cur = self.conn.execute(sql, params)
        names = [d[0] for d in cur.description]
        return [dict(zip(names, r)) for r in cur.fetchall()]

    def task_identities(self) -> dict:
        """{task_id: {task_id, prep_id, params (JSON text), seed}} of every registered task."""
        return {r["task_id"]: r for r in self.query("SELECT task_id, prep_id, params, seed FROM tasks")}

    def result_rows(self) -> list:
        """Every column of every stored result, as dicts."""
        return self.query("SELECT * FROM results")

    def attempts(self) -> dict:
        """{task_id: submissions so far} of every registered task."""
        return dict(self.conn.execute("SELECT task_id, attempts FROM tasks").fetchall())

    # ----------------------------------------------------------------- the tables a reader sees
    def run_rows(self, include_pending: bool = False) -> list:
        """One dict per run with a result (and, with ``include_pending``, per registered run without one):
        its task's identity, its result's columns and its preparation's status, phi, measure and file, in
        the order (geometry, dim, L, sigma, seed); cpu_seconds and prepare_cpu_seconds None where an older
        store lacks them (:func:`.results.load_results` shapes them)."""
        sql = RUN_SQL.format(
            join="LEFT JOIN" if include_pending else "JOIN",
            cpu=self.column_or_null("results", "cpu_seconds", "r"),
            prep_cpu=self.column_or_null("preps", "cpu_seconds", "p", "prepare_cpu_seconds"),
            run_key=self.column_or_null("tasks", "run_key", "t"),
            source=self.column_or_null("results", "source", "r"),
            merged_at=self.column_or_null("results", "merged_at", "r"),
        )
        return self.query(sql)

    def step_rows(self) -> list:
        """One dict per stored step of an incremental path with its path's identity (none in a store made
        before the ``increments`` table existed)."""
        return self.query(STEP_SQL) if self.has_table("increments") else []

    def prep_rows(self) -> list:
        """Every column of every preparation, in the order (geometry, dim, L, seed)."""
        return self.query("SELECT * FROM preps ORDER BY geometry, dim, L, seed")

    def session_rows(self) -> list:
        """Every column of every session, in order."""
        return self.query("SELECT * FROM sessions ORDER BY session")

    def point_counts(self) -> list:
        """Per (geometry, dim, L, sigma): runs, done, censored, prepare_cap, failed, pending, steps,
        task_seconds, cpu_seconds and cpu_runs (see :func:`.results.point_summary`)."""
        results = "SELECT * FROM results"
        if "cpu_seconds" not in self.columns("results"):
            results = "SELECT *, NULL AS cpu_seconds FROM results"
        return self.query(POINT_SQL.format(results=results))

    def prep_counts(self) -> list:
        """Per (geometry, dim, L): preps, done, prepare_cap, failed, steps, task_seconds, cpu_seconds and
        cpu_preps (see :func:`.results.prep_summary`)."""
        preps = "SELECT * FROM preps"
        if "cpu_seconds" not in self.columns("preps"):
            preps = "SELECT *, NULL AS cpu_seconds FROM preps"
        return self.query(PREP_SQL.format(preps=preps))

    # ----------------------------------------------------------------- writes
    def mark_submitted(self, task_ids) -> None:
        """Count one more attempt for each task (committed before the work is handed out)."""
        with self.transaction():
            self.conn.executemany(
                "UPDATE tasks SET attempts = attempts + 1 WHERE task_id = ?", [(t,) for t in task_ids]
            )

    def has_table(self, name: str) -> bool:
        """True when the store holds table ``name`` (``increments`` is absent from older read-only stores)."""
        q = "SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = ?"
        return self.conn.execute(q, (name,)).fetchone() is not None

    def columns(self, table: str) -> set:
        """The column names of ``table`` (empty when the store has no such table)."""
        return {r[1] for r in self.conn.execute(f"PRAGMA table_info({table})").fetchall()}

    def column_or_null(self, table: str, column: str, alias: str, name: str = "") -> str:
        """``alias.column AS name`` for a SELECT list, or ``NULL AS name`` where an older store lacks the
        column (``name`` defaults to ``column``)."""
        name = name or column
        return f"{alias}.{column} AS {name}" if column in self.columns(table) else f"NULL AS {name}"

    def increments(self, task_ids=None) -> dict:
        """{task_id: [row dict, ...] in step order} of the stored steps of incremental paths."""
        if not self.has_table("increments"):
            return {}
        have = self.columns("increments")
        cols = ", ".join(c if c in have else f"NULL AS {c}" for c in INCREMENT_COLUMNS)
        rows = self.query(f"SELECT {cols} FROM increments ORDER BY task_id, k")
        out: dict[str, list[dict]] = {}
        wanted = None if task_ids is None else set(task_ids)
        for r in rows:
            if wanted is None or r["task_id"] in wanted:
                out.setdefault(r["task_id"], []).append(r)
        return out

    def record(self, preps=(), results=(), increments=(), events=()) -> None:
        """Write preparation, step and result rows in one transaction (an upsert: a row replaces an older one
        of the same id, which happens only when a failed run is run again), and checkpoint events."""
        with self.transaction():
            if events:
                self.conn.executemany(
                    f"INSERT INTO checkpoints ({', '.join(CHECKPOINT_COLUMNS)}) VALUES "
                    f"({', '.join('?' * len(CHECKPOINT_COLUMNS))})",
                    [tuple(e.get(c) for c in CHECKPOINT_COLUMNS) for e in events],
                )
            if preps:
                self._upsert("preps", PREP_COLUMNS, "prep_id", preps)
            if increments:
                self._upsert("increments", INCREMENT_COLUMNS, "task_id, k", increments)
            if results:
                self._upsert("results", RESULT_COLUMNS, "task_id", results)

    def upsert_rows(self, table: str, rows) -> None:
        """Upsert rows (dicts; missing columns NULL) into ``preps`` or ``results`` inside the caller's
        transaction (:meth:`transaction`): the merge's writes, which must all commit together."""
        columns, key = {"preps": (PREP_COLUMNS, "prep_id"), "results": (RESULT_COLUMNS, "task_id")}[table]
        if rows:
            self._upsert(table, columns, key, rows)

    def stored_identity(self) -> dict | None:
        """The study identity this store records, else the one inferred from its tasks (None when empty);
        see :func:`grainshear.sweep.identity.stored_identity`."""
        row = self.query("SELECT value FROM meta WHERE key = ?", (identity.META_KEY,))
        if row:
            return json.loads(row[0]["value"])
        return identity.identity_of_tasks(r["params"] for r in self.query("SELECT params FROM tasks"))

    def _upsert(self, table, columns, key, rows) -> None:
        keys = {k.strip() for k in key.split(",")}
        sets = ", ".join(f"{c} = excluded.{c}" for c in columns if c not in keys)
        sql = (
            f"INSERT INTO {table} ({', '.join(columns)}) VALUES ({', '.join('?' * len(columns))}) "
            f"ON CONFLICT({key}) DO UPDATE SET {sets}"
        )
        self.conn.executemany(sql, [tuple(r.get(c) for c in columns) for r in rows])


class _Transaction:
    def __init__(self, conn):
        self.conn = conn

    def __enter__(self):
        self.conn.execute("BEGIN IMMEDIATE")
        return self.conn

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            self.conn.execute("COMMIT")
        else:
            self.conn.execute("ROLLBACK")
        return False
