"""Checkpoints in a sweep: a worker killed with SIGKILL mid-run (or mid-step of an incremental path), and
workers whose Dask lifetime ends mid-run, lose no run and redo no run; each continues from its checkpoint and
ends bit for bit as an uninterrupted run."""

import functools
import os
import signal
import sqlite3
import time

import pytest

from grainshear.params import fast_settings, params_from_dict
from grainshear.protocols import prepare_packing, run_once
from grainshear.protocols.checkpoint import read_meta
from grainshear.protocols.incremental import incremental_to_ms
from grainshear.sweep import SweepSpec, load_increments, load_results, run_sweep
from grainshear.sweep.layout import CHECKPOINT_DIR, db_path

from .conftest import kill_group, popen_sweep, wait_for

#: real worker processes killed or retired mid-run: the slow tier
pytestmark = pytest.mark.slow

#: studies whose runs flow to their cap after ~1-2 s of steps, by geometry
CASES = {
    "2d": ({"geometry": "shear", "dim": 2}, 8, 0.3, {"strain_cap": 10.0}),
    "3d": ({"geometry": "shear", "dim": 3}, 4, 0.5, {"strain_cap": 30.0, **fast_settings("shear", 3)}),
    "riverbed": ({"geometry": "riverbed"}, 20, 0.8, {"delta_cap": 200.0}),
}


def _events(out) -> list:
    conn = sqlite3.connect(db_path(out))
    try:
        return conn.execute("SELECT id, kind, event, stage, step FROM checkpoints").fetchall()
    finally:
        conn.close()


#: a run that flows: ~15 s of steps on a quiet core (more under load), longer than the 12 s a worker has for it
#: in the lifetime test at the most: it must be handed back
LONG = ({"geometry": "shear", "dim": 2}, 8, 0.5, {"strain_cap": 200.0})


@functools.cache
def _uninterrupted(case: str, seed: int):
    """The run of ``case`` (a key of CASES, or "LONG") and ``seed`` done in one go, once per test process: the
    two lifetime tests compare with the same run."""
    head, L, sigma, params = LONG if case == "LONG" else CASES[case]
    return run_once(params_from_dict({**head, "L": L, "sigma": sigma, **params}), seed)


def _check_against_uninterrupted(out, case: str) -> None:
    df = load_results(out)
    assert df.task_id.is_unique and len(df) == len(set(df.seed))
    for _, row in df.iterrows():
        ref = _uninterrupted(case, int(row.seed))
        assert row.status == str(ref.status) and row[ref.observable] == ref.value and row.steps == ref.steps
        assert row.prepare_steps == ref.prepare_steps
    # every row stored: no checkpoint left behind
    assert os.listdir(os.path.join(out, CHECKPOINT_DIR)) == []


def _sweep_killing_a_worker_at_a_checkpoint(study, out, kind: str) -> tuple:
    """Sweep ``study`` into ``out`` on one worker with checkpoints every 0.05 s; SIGKILL the worker process
    (its nanny starts another) once a ``kind`` ("run", "step") checkpoint past step 0 is written; the sweep must
    end with exit 0. Returns (the checkpoint's name less its kind, its meta)."""
    proc = popen_sweep(study, "--out", out, "--workers", "1", "--checkpoint-every", "0.05", "--quiet")
    ckdir = out / CHECKPOINT_DIR

    def saved():
        for name in os.listdir(ckdir) if ckdir.is_dir() else []:
            meta = read_meta(ckdir / name) if name.startswith(f"{kind}-") else None
            if meta is not None and meta["step"] > 0:
                return name[len(kind) + 1 : -4], meta
        return None

    try:
        ident, meta = wait_for(saved, timeout=180, interval=0.005, what=f"a {kind}'s checkpoint")
        os.kill(meta["pid"], signal.SIGKILL)
        _stdout, stderr = proc.communicate(timeout=300)
        assert proc.returncode == 0, stderr
    finally:
        kill_group(proc)
    return ident, meta


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_worker_killed_mid_run_resumes_from_its_checkpoint(case, tmp_path, write_study):
    head, L, sigma, params = CASES[case]
    study = write_study(L=(L,), sigma=(sigma,), runs=2, params=params, **head)
    out = tmp_path / "out"
    task_id, meta = _sweep_killing_a_worker_at_a_checkpoint(study, out, "run")
    _check_against_uninterrupted(out, case)
    resumed = [e for e in _events(out) if e[0] == task_id and e[2] == "resumed"]
    # the killed run continued from a checkpoint at or after the one seen before the kill
    assert len(resumed) == 1 and resumed[0][4] >= meta["step"] > 0


def test_a_worker_killed_mid_step_of_a_path_resumes_from_its_checkpoint(tmp_path, write_study):
    # 2D L = 8 paths of two steps: Sigma = 0.15 (to MS, quickly), then 0.3 (flows to its cap, ~1-2 s)
    params = {"protocol": "incremental", "sigma_step": 0.15, "strain_cap": 10.0}
    study = write_study(L=(8,), sigma=(0.15, 0.3), runs=2, params=params)
    out = tmp_path / "out"
    ident, meta = _sweep_killing_a_worker_at_a_checkpoint(study, out, "step")
    ckdir = out / CHECKPOINT_DIR
    steps, runs = load_increments(out), load_results(out)
    assert len(runs) == 2 and runs.task_id.is_unique and not steps.duplicated(["task_id", "k"]).any()
    for seed, g in steps.groupby("seed"):
        p = params_from_dict({"geometry": "shear", "dim": 2, "L": 8, "sigma": 0.3, **params})
        direct = incremental_to_ms(prepare_packing(p, int(seed)).packing, p, seed=int(seed))
        assert list(g.k) == [s.k for s in direct.increments]
        assert list(g.delta_gamma_ms) == [s.delta_value for s in direct.increments]  # bit for bit
        assert list(g.steps) == [s.steps for s in direct.increments]
        assert runs[runs.seed == seed].iloc[0].gamma_ms == direct.value
    assert os.listdir(ckdir) == []  # every step's row stored: no checkpoint left behind
    resumed = [e for e in _events(out) if e[0] == ident and e[2] == "resumed"]
    assert len(resumed) == 1 and resumed[0][1] == "step" and resumed[0][4] >= meta["step"] > 0


@pytest.mark.parametrize("protocol", ["single", "incremental"])
def test_workers_whose_lifetime_ends_hand_their_runs_back(tmp_path, write_study, protocol):
    from distributed import Client, LocalCluster

    head, L, sigma, params = LONG
    if protocol == "incremental":  # a path of one step, the same run: its step is handed back
        params = {**params, "protocol": "incremental", "sigma_step": sigma}
    spec = SweepSpec.from_toml(write_study(L=(L,), sigma=(sigma,), runs=1, params=params, **head))
    out = tmp_path / "out"
    # workers live 14-16 s (then a new one starts), as on a batch system where jobs start at different times;
    # less their start-up and the 2 s margin, shorter than the run's steps, and long enough beside the start-up
    # for progress on a loaded machine
    cluster = LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
        lifetime="15s",
        lifetime_stagger="1s",
        lifetime_restart=True,
    )
    client = Client(cluster)
    t0 = time.monotonic()
    try:
        summary = run_sweep(spec, out, scheduler=client, checkpoint_every=0.5, handback_margin=2.0)
    finally:
        client.close()
        cluster.close()
    assert summary.done == 1 and summary.failed == 0
    _check_against_uninterrupted(out, "LONG")  # a path of one step ends as the run does, bit for bit
    if protocol == "incremental":
        (step,) = load_increments(out).itertuples()
        run = load_results(out).iloc[0]
        assert (step.k, step.gamma_ms, step.steps) == (1, run.gamma_ms, run.steps)
    events = _events(out)
    handed = [e for e in events if e[2] == "handed_back"]
    assert handed, f"no task was handed back in {time.monotonic() - t0:.0f} s: {events}"
    for ident, kind, _, _stage, step in handed:
        later = [e for e in events if e[0] == ident and e[2] == "resumed"]
        # continued from where it was handed back (or later, after another hand-back), never from the start
        assert later and later[-1][4] >= step, (ident, kind, events)
