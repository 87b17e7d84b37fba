"""The SQLite store: WAL mode, idempotent task registration and result upserts, whole transactions only,
plain types and JSON (no pickles), read-only readers."""

import json
import sqlite3

import pytest

from grainshear.sweep import SweepSpec
from grainshear.sweep.lock import DirLock, SweepLockedError
from grainshear.sweep.store import Store, StoreError, from_json, to_json

from .conftest import study_text


def make_store(tmp_path, text=None):
    (tmp_path / "s.toml").write_text(text or study_text(L=(5,), sigma=(0.1, 0.2), runs=2))
    spec = SweepSpec.from_toml(tmp_path / "s.toml")
    store = Store.open(tmp_path / "sweep.sqlite")
    session = store.begin_session(pid=1)
    store.add_study(spec, session)
    return store, spec, session


def result_row(task_id, session, value=0.5, status="ms"):
    return {
        "task_id": task_id,
        "status": status,
        "observable": "gamma_ms",
        "value": value,
        "censored": 0,
        "converged": 1,
        "steps": 10,
        "measure": to_json({"z": 4.0, "sigma_zz": float("nan")}),
        "session": session,
        "finished_at": 1.0,
    }


def test_wal_and_idempotent_registration(tmp_path):
    store, spec, session = make_store(tmp_path)
    assert store.conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    assert store.count("tasks") == 4
    store.add_study(spec, session)  # the same study again: nothing duplicated
    assert store.count("tasks") == 4 and store.count("studies") == 1
    (tmp_path / "t.toml").write_text(study_text(L=(5,), sigma=(0.1, 0.2, 0.3), runs=2))
    store.add_study(SweepSpec.from_toml(tmp_path / "t.toml"), session)  # extended: only the new tasks added
    assert store.count("tasks") == 6 and store.count("studies") == 2
    store.close()


def test_upsert_and_readonly_reader(tmp_path):
    store, spec, session = make_store(tmp_path)
    tid = spec.statepoints()[0].task_id
    store.record(results=[result_row(tid, session, status="failed", value=None)])
    store.record(results=[result_row(tid, session, value=0.25)])  # a failed run run again replaces its row
    assert store.count("results") == 1 and store.finished() == {tid: "ms"}
    reader = Store.open_readonly(tmp_path / "sweep.sqlite")  # while the writer is open
    row = reader.query("SELECT value, measure FROM results")[0]
    assert row["value"] == 0.25 and from_json(row["measure"]) == {"z": 4.0, "sigma_zz": None}
    with pytest.raises(sqlite3.OperationalError):
        reader.conn.execute("DELETE FROM results")
    reader.close()
    store.close()


def test_transaction_is_all_or_nothing(tmp_path):
    store, spec, session = make_store(tmp_path)
    ids = [p.task_id for p in spec.statepoints()]
    bad = result_row(ids[1], session)
    bad["status"] = None  # NOT NULL: the second row of the batch fails
    with pytest.raises(sqlite3.IntegrityError):
        store.record(results=[result_row(ids[0], session), bad])
    assert store.count("results") == 0
    with pytest.raises(sqlite3.IntegrityError):  # a result for a task the store does not know
        store.record(results=[result_row("0" * 16, session)])
    store.close()


def test_nothing_is_pickled(tmp_path):
    store, spec, session = make_store(tmp_path)
    store.record(results=[result_row(spec.statepoints()[0].task_id, session)])
    store.close()
    conn = sqlite3.connect(tmp_path / "sweep.sqlite")
    for table in ("tasks", "results", "preps", "sessions", "studies", "meta"):
        for row in conn.execute(f"SELECT * FROM {table}"):
            assert not any(isinstance(v, bytes) for v in row)  # text, numbers and NULL only
    params = conn.execute("SELECT params FROM tasks").fetchone()[0]
    assert json.loads(params)["L"] == 5
    conn.close()


def test_to_json_writes_standard_json():
    text = to_json({"a": float("nan"), "b": [1.0, float("inf")], "c": 2})
    assert text == '{"a": null, "b": [1.0, null], "c": 2}'
    assert to_json(None) is None


def test_readonly_needs_a_store(tmp_path):
    with pytest.raises(StoreError, match="no sweep store"):
        Store.open_readonly(tmp_path / "sweep.sqlite")
    (tmp_path / "junk.sqlite").write_text("not a database at all, just some text to make it long enough")
    with pytest.raises(StoreError):
        Store.open_readonly(tmp_path / "junk.sqlite")


def test_dir_lock_excludes_a_second_holder(tmp_path):
    with (
        DirLock(tmp_path / "lock"),
        pytest.raises(SweepLockedError, match=r"another sweep \(pid \d+ on "),
    ):
        DirLock(tmp_path / "lock").acquire()
    with DirLock(tmp_path / "lock"):  # released on exit: a later sweep gets it
        pass
    assert (tmp_path / "lock").read_text() == ""
