"""The batched backend keeps each finished preparation and run of a task as it ends
(:mod:`grainshear.sweep.kept`): a task started again reads them back and computes only the rest, so that a
worker SIGKILLed mid-task, or a SIGKILLed sweep re-run, loses only the runs that had not finished, and ends
with the rows of an unkilled sweep."""

import json
import math
import os
import signal
import sqlite3
import subprocess
import time

import pytest

from grainshear.params import params_from_dict
from grainshear.protocols import prepare_packing
from grainshear.status import RunStatus
from grainshear.sweep import SweepSpec, load_results, run_sweep
from grainshear.sweep import kept as kv
from grainshear.sweep.layout import KEPT_DIR, db_path, kept_dir

from .conftest import ROOT, count_rows, kill_group, popen_sweep, study_text, sweep_command, wait_for

pytest.importorskip("warp")

#: 2D L = 5, seeds 3 and 4: at Sigma = 0.1 both runs reach MS, in 8300 and 3500 steps (~1 s together on the
#: CPU); at Sigma = 0.5 both flow to the step cap, 40 000 steps (~3 s more): a task runs the fast batch, keeps
#: its two runs, then runs the slow one, during which the tests SIGKILL
FAST, SLOW = 0.1, 0.5
STUDY = {"L": (5,), "sigma": (FAST, SLOW), "runs": 2, "base_seed": 3, "params": {"max_steps_shear": 40000}}
FLAGS = ["--workers", "1", "--backend", "batched", "--device", "cpu"]


def _packing(seed=1):
    return prepare_packing(
        params_from_dict({"geometry": "shear", "dim": 2, "L": 5, "sigma": 0.0}), seed
    ).packing


def test_a_kept_value_reads_back_as_it_was_and_a_bad_one_is_not_used(tmp_path):
    folder = tmp_path / "kept"
    row = {"status": RunStatus.MS, "value": 0.25, "phi": float("nan"), "steps": 7, "measure": {"z": 4.0}}
    packing = _packing()
    assert not kv.keep_value(folder, "run", "a", row, packing)  # no folder (the worker does not see DIR)
    folder.mkdir()
    assert kv.keep_value(folder, "run", "a", row, packing, worker="tcp://w")
    back = kv.read_value(folder, "run", "a", want_packing=True)
    assert back["packing"].equals(packing) and back["row"]["status"] is RunStatus.MS
    assert math.isnan(back["row"]["phi"]) and {k: v for k, v in back["row"].items() if k != "phi"} == {
        k: v for k, v in row.items() if k != "phi"
    }
    assert back["meta"]["worker"] == "tcp://w" and back["meta"]["pid"] == os.getpid()
    assert kv.keep_value(folder, "prep", "b", {"status": "ms"})  # no packing
    assert kv.read_value(folder, "prep", "b")["packing"] is None
    assert (
        kv.read_value(folder, "prep", "b", want_packing=True) is None
    )  # a run kept without its final packing
    assert kv.read_value(folder, "run", "zz") is None
    os.replace(folder / "prep-b.json", folder / "prep-c.json")  # another value's file
    assert kv.read_value(folder, "prep", "c") is None
    (folder / "run-a.json").write_text('{"meta": {"format": 1')  # truncated
    assert kv.read_value(folder, "run", "a") is None
    with pytest.raises(Exception, match="kind must be one of 'prep', 'run'"):
        kv.read_value(folder, "step", "a")
    assert kv.remove_stored_values(folder, preps={"c"}, runs={"a"}) == 3  # prep-c.json, run-a.json, .npz
    assert os.listdir(folder) == [] and folder.is_dir()
    kv.remove_stored_values(folder, (), (), prune=True)
    assert not folder.exists()


def test_a_batched_task_reads_back_what_it_kept_and_computes_only_the_rest(tmp_path):
    from grainshear.sweep.batched_tasks import batched_task

    spec = SweepSpec.from_toml(_write(tmp_path, L=(5,), sigma=(0.1, 0.12), runs=1, base_seed=1))
    (p1, p2) = spec.statepoints()
    groups = [
        {
            "prep_id": p1.prep_id,
            "prep_params": p1.prep_params,
            "seed": p1.seed,
            "stored": None,
            "runs": [(p.params, p.seed, p.task_id) for p in (p1, p2)],
        }
    ]
    folder = tmp_path / KEPT_DIR
    folder.mkdir(parents=True)
    first = batched_task(groups, True, device="cpu", kept=str(folder))
    names = sorted(os.listdir(folder))
    assert names == sorted(
        f"{kind}-{ident}.{ext}"
        for kind, ident in (("prep", p1.prep_id), ("run", p1.task_id), ("run", p2.task_id))
        for ext in ("json", "npz")
    )
    # a task started again: the first run's value is read back as kept (marked here, to tell it from a
    # computed one), the second's file is gone and it is computed again, the preparation is read back
    path = folder / f"run-{p1.task_id}.json"
    data = json.loads(path.read_text())
    data["row"]["worker"] = "the kept one"
    path.write_text(json.dumps(data))
    kv.remove_value(folder, "run", p2.task_id)
    t_again = time.time()
    again = batched_task(groups, True, device="cpu", kept=str(folder))
    (prep,) = again["preps"]
    assert prep["row"]["read_back"]["written_by"] is None  # kept outside Dask
    assert prep["packing"].equals(first["preps"][0]["packing"])
    kept_run, new_run = again["runs"]
    assert kept_run["row"]["worker"] == "the kept one" and kept_run["row"]["started_at"] < t_again
    assert kept_run["final"].equals(first["runs"][0]["final"])
    assert "read_back" not in new_run["row"] and new_run["row"]["started_at"] >= t_again
    for a, b in zip(first["runs"], again["runs"], strict=True):
        for k in ("status", "value", "steps", "phi_ms", "plate_final", "prepare_steps"):
            assert a["row"][k] == b["row"][k], k
    assert kv.read_value(folder, "run", p2.task_id) is not None  # kept again as it ended


def _write(tmp_path, **kw) -> str:
    path = tmp_path / "study.toml"
    path.write_text(study_text(**kw))
    return str(path)


# ------------------------------------------------------------------ SIGKILL, real processes: the slow tier
def _events(out) -> list:
    conn = sqlite3.connect(db_path(out))
    try:
        return conn.execute(
            "SELECT id, kind, event, stage, step, worker, session FROM checkpoints"
        ).fetchall()
    finally:
        conn.close()


@pytest.fixture(scope="module")
def unkilled(tmp_path_factory):
    """The rows of the study swept whole on the batched backend (one worker, the CPU)."""
    d = tmp_path_factory.mktemp("unkilled")
    summary = run_sweep(_write(d, **STUDY), d / "out", workers=1, backend="batched", device="cpu")
    assert summary.done == 4 and summary.read_back == 0
    return load_results(d / "out").set_index("task_id").sort_index()


def _kill_when_the_fast_runs_are_kept(proc, out, study) -> tuple:
    """Wait until the task has kept both Sigma = FAST runs (and not a SLOW one), then return (their ids, the
    slow ids, the meta of a kept fast run)."""
    points = SweepSpec.from_toml(study).statepoints()
    fast = {p.task_id for p in points if p.params["sigma"] == FAST}
    slow = {p.task_id for p in points if p.params["sigma"] == SLOW}
    folder = kept_dir(out)

    def kept():
        if proc.poll() is not None:
            pytest.fail(f"the sweep ended before the kill: {proc.communicate()}")
        values = [kv.read_value(folder, "run", t) for t in fast]
        return values if all(values) else None

    values = wait_for(kept, timeout=240, interval=0.005, what="the fast runs' kept values")
    assert not any(os.path.exists(os.path.join(folder, f"run-{t}.json")) for t in slow)
    return fast, slow, values[0]["meta"]


def _check(study, out, unkilled, fast, slow, t_kill, session) -> None:
    rows = load_results(out).set_index("task_id").sort_index()
    assert list(rows.index) == list(unkilled.index)  # every run ends with a row, once
    for k in ("status", "steps", "gamma_ms", "phi_ms", "prepare_steps"):
        assert (rows[k] == unkilled[k]).all(), k  # the same numbers as the unkilled sweep's, exactly
    assert set(rows.status) == {"ms", "step_cap"} and (rows.loc[sorted(slow)].status == "step_cap").all()
    assert (rows.loc[sorted(fast)].finished_at < t_kill).all()  # read back, not computed again ...
    assert (rows.loc[sorted(slow)].started_at > t_kill).all()  # ... and only the rest run again
    back = {(e[0], e[1]) for e in _events(out) if e[2] == "read_back" and e[6] == session}
    preps = {p.prep_id for p in SweepSpec.from_toml(study).statepoints()}
    assert back == {(t, "run") for t in fast} | {(p, "prep") for p in preps}  # the kept ones, all of them
    assert not (out / KEPT_DIR).exists()  # every row stored: nothing kept any more


@pytest.mark.slow
def test_a_worker_sigkilled_mid_batch_loses_only_its_unfinished_runs(tmp_path, unkilled):
    study = _write(tmp_path, **STUDY)
    out = tmp_path / "out"
    proc = popen_sweep(study, "--out", out, *FLAGS, "--quiet")
    try:
        fast, slow, meta = _kill_when_the_fast_runs_are_kept(proc, out, study)
        os.kill(meta["pid"], signal.SIGKILL)  # the worker process (its nanny starts another)
        t_kill = time.time()
        _stdout, stderr = proc.communicate(timeout=240)
        assert proc.returncode == 0, stderr
    finally:
        kill_group(proc)
    _check(study, out, unkilled, fast, slow, t_kill, session=1)
    rows = load_results(out).set_index("task_id")
    assert (rows.loc[sorted(fast)].worker == meta["worker"]).all()  # as the killed worker computed them


@pytest.mark.slow
def test_a_sweep_sigkilled_mid_batch_and_run_again_runs_only_the_unfinished_runs(tmp_path, unkilled):
    study = _write(tmp_path, **STUDY)
    out = tmp_path / "out"
    proc = popen_sweep(study, "--out", out, *FLAGS, "--quiet")
    try:
        fast, slow, _meta = _kill_when_the_fast_runs_are_kept(proc, out, study)
        os.killpg(proc.pid, signal.SIGKILL)  # the sweep, its cluster and its worker at once
        t_kill = time.time()
        assert proc.wait(timeout=30) == -signal.SIGKILL
    finally:
        kill_group(proc)
    assert count_rows(out) == 0  # one task: nothing was stored before the kill
    rerun = subprocess.run(
        sweep_command(study, "--out", out, *FLAGS), cwd=ROOT, capture_output=True, text=True, timeout=240
    )
    assert rerun.returncode == 0, rerun.stderr
    _check(study, out, unkilled, fast, slow, t_kill, session=2)
    assert (load_results(out).session == 2).all()
    # both preparations (seeds 3 and 4, shared by the two Sigma) were kept before the kill and read back:
    # the rerun computed none
    back = [e for e in _events(out) if e[2] == "read_back" and e[1] == "prep" and e[6] == 2]
    assert len(back) == 2
    assert "0 preparations computed" in rerun.stdout + rerun.stderr, rerun.stdout + rerun.stderr


@pytest.mark.slow
def test_a_batched_task_dask_gives_up_on_stores_what_it_kept_and_fails_only_the_rest(tmp_path, unkilled):
    """Dask gives up on the task at its worker's first death (``allowed-failures`` 0) and the sweep has no
    retries: the runs the task had kept are stored (read back by the client), only the others fail, and
    ``--retry-failed`` then runs those alone."""
    import threading

    import dask

    study = _write(tmp_path, **STUDY)
    out = tmp_path / "out"
    points = SweepSpec.from_toml(study).statepoints()
    fast = sorted(p.task_id for p in points if p.params["sigma"] == FAST)
    slow = sorted(p.task_id for p in points if p.params["sigma"] == SLOW)
    killed = {}

    def kill_when_kept():
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and "at" not in killed:
            values = [kv.read_value(kept_dir(out), "run", t) for t in fast]
            if all(values):
                os.kill(values[0]["meta"]["pid"], signal.SIGKILL)
                killed["at"] = time.time()
            time.sleep(0.005)

    watcher = threading.Thread(target=kill_when_kept, daemon=True)
    watcher.start()
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        summary = run_sweep(study, out, workers=1, retries=0, backend="batched", device="cpu")
    watcher.join(timeout=5)
    assert "at" in killed, "the task ended before its fast runs were kept"
    assert summary.failed == 2 and summary.done == 2 and summary.read_back == 4  # 2 runs, 2 preparations
    rows = load_results(out).set_index("task_id").sort_index()
    assert (rows.loc[slow].status == "failed").all() and rows.loc[slow].error.str.contains(
        "KilledWorker"
    ).all()
    for k in ("status", "steps", "gamma_ms", "phi_ms", "prepare_steps"):
        assert (rows.loc[fast, k] == unkilled.loc[fast, k]).all(), k
    assert (rows.loc[fast].finished_at < killed["at"]).all()
    back = [e for e in _events(out) if e[2] == "read_back"]
    assert len(back) == 4 and all(e[5] is None for e in back)  # read back by the client
    again = run_sweep(study, out, workers=1, retry_failed=True, backend="batched", device="cpu")
    assert again.executed == 2 and again.read_back == 0  # the slow runs alone, from the stored preparations
    rows = load_results(out).set_index("task_id").sort_index()
    for k in ("status", "steps", "gamma_ms", "phi_ms", "prepare_steps"):
        assert (rows[k] == unkilled[k]).all(), k
    assert not (out / KEPT_DIR).exists()
