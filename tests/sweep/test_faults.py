"""Faults with real processes and real signals: the sweep process SIGKILLed mid-run and re-run, a worker
process SIGKILLed mid-task, a second sweep on a directory in use, SIGTERM."""

import os
import signal
import sqlite3
import subprocess
import sys

import pandas as pd
import pytest

from grainshear.model.state import Packing
from grainshear.sweep import load_preps, load_results, load_sessions, running_sweep
from grainshear.sweep.layout import db_path

from .conftest import ROOT, count_rows, kill_group, popen_sweep, sweep_command, wait_for

#: real sweeps killed and resumed as processes (a minute or more): the slow tier
pytestmark = pytest.mark.slow


def n_results(out):
    return count_rows(out, "results")


def test_sigkill_then_rerun_runs_only_the_missing(tmp_path, write_study):
    study = write_study(L=(7,), sigma=(0.05, 0.1, 0.15), runs=4, keep_packings=True)
    out = tmp_path / "out"
    proc = popen_sweep(study, "--out", out, "--workers", "2", "--quiet")
    try:
        wait_for(lambda: n_results(out) >= 3 or proc.poll() is not None, timeout=180, what="3 committed runs")
        os.kill(proc.pid, signal.SIGKILL)
        assert proc.wait(timeout=30) == -signal.SIGKILL
    finally:
        kill_group(proc)
    before = load_results(out).set_index("task_id")
    assert 3 <= len(before) < 12, f"the sweep was not killed mid-run ({len(before)} of 12 runs committed)"
    preps_before = set(load_preps(out).prep_id)
    everything = load_results(out, include_pending=True)
    assert len(everything) == 12 and (everything.status == "pending").sum() == 12 - len(before)
    rerun = subprocess.run(
        sweep_command(study, "--out", out, "--workers", "2"),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert rerun.returncode == 0, rerun.stderr
    after = load_results(out).set_index("task_id")
    # every run once, none twice; the runs committed before the kill are untouched
    assert len(after) == 12 and after.index.is_unique and set(after.status) == {"ms"}
    kept = after.loc[before.index]
    assert kept.finished_at.equals(before.finished_at) and (kept.session == 1).all()
    assert kept.gamma_ms.equals(before.gamma_ms)
    # only the missing runs executed, and only the missing preparations
    new = after[after.session == 2]
    assert len(new) == 12 - len(before) and set(new.index).isdisjoint(before.index)
    sessions = load_sessions(out).set_index("session")
    assert sessions.loc[2, "n_submitted"] == 12 - len(before) and sessions.loc[2, "outcome"] == "complete"
    assert pd.isna(sessions.loc[1, "outcome"])  # the killed sweep never closed its session
    preps = load_preps(out)
    assert len(preps) == 4 and preps.prep_id.is_unique
    assert sessions.loc[2, "n_prep_submitted"] == 4 - len(preps_before)
    # no half-written packing file: exactly one whole file per committed row
    finals = sorted(os.listdir(out / "packings" / "final"))
    assert finals == sorted(f"{t}.npz" for t in after.index)
    assert sorted(os.listdir(out / "packings" / "prep")) == sorted(f"{p}.npz" for p in preps.prep_id)
    for _t, row in after.iterrows():
        assert Packing.from_npz(out / row.packing_file).plate_pos[0] == row.plate_final_x
    conn = sqlite3.connect(db_path(out))
    assert conn.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    conn.close()


def test_worker_killed_mid_task_is_retried_elsewhere(tmp_path, write_study):
    from distributed import Client, LocalCluster

    study = write_study(L=(10,), sigma=(0.1, 0.15), runs=2)
    out = tmp_path / "out"
    cluster = LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    )
    client = Client(cluster)
    proc = None
    try:
        pids = client.run(os.getpid)
        proc = popen_sweep(study, "--out", out, "--scheduler", cluster.scheduler_address, "--quiet")

        def executing(dask_worker):
            return [str(ts.key) for ts in dask_worker.state.executing]

        def busy():
            for addr, keys in client.run(executing).items():
                work = [
                    k for k in keys if k.startswith(("prep-", "run-")) and not k.startswith("prep-stored-")
                ]
                if work:
                    return addr, work[0]
            return None

        addr, key = wait_for(busy, timeout=120, interval=0.05, what="a task executing on a worker")
        os.kill(pids[addr], signal.SIGKILL)
        _stdout, stderr = proc.communicate(timeout=300)
        assert proc.returncode == 0, stderr
    finally:
        if proc is not None and proc.poll() is None:
            proc.kill()
        client.close()
        cluster.close()
    with pytest.raises(ProcessLookupError):
        os.kill(pids[addr], 0)
    df = load_results(out)
    assert len(df) == 4 and set(df.status) == {"ms"}  # the killed task was run again, on another worker
    killed = key.split("-")[1]  # keys are "run-<task_id>-..." or "prep-<prep_id>-..."
    assert killed in set(df.task_id) | set(df.prep_id)


def test_second_sweep_on_the_same_dir_refuses(tmp_path, write_study):
    # long enough that the first sweep still runs while two more processes start and read, on a machine
    # running other tests beside it: 8 runs at L = 20 on one worker, a minute or more (it is stopped below)
    study = write_study(L=(20,), sigma=(0.1, 0.15), runs=4)
    out = tmp_path / "out"
    first = popen_sweep(study, "--out", out, "--workers", "1", "--quiet")
    try:
        holder = wait_for(lambda: running_sweep(out), timeout=120, what="the first sweep to take the lock")
        assert holder.startswith(f"pid {first.pid} ")
        second = subprocess.run(
            sweep_command(study, "--out", out, "--workers", "1"),
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert first.poll() is None, "the first sweep ended before the second was tried"
        assert second.returncode == 1
        assert "another sweep" in second.stderr and f"pid {first.pid}" in second.stderr
        assert len(load_sessions(out)) == 1  # the second wrote nothing
        status = subprocess.run(
            [sys.executable, "-m", "grainshear.cli", "status", str(out)],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=120,
        )  # reading while it writes
        assert status.returncode == 0 and f"a sweep is running (pid {first.pid} " in status.stdout
        # SIGTERM stops the first cleanly: its session is closed as interrupted, committed runs stay
        first.send_signal(signal.SIGTERM)
        _, stderr = first.communicate(timeout=120)
        assert first.returncode == 130, stderr
    finally:
        if first.poll() is None:
            first.kill()
        kill_group(first)
    assert load_sessions(out).outcome.tolist() == ["interrupted"]
    assert running_sweep(out) is None
