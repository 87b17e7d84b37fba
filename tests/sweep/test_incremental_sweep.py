"""Incremental paths in a sweep (issue 16): one run per (L, seed), one stored row per Sigma step, equal bit for
bit to a direct path; the single-step ids unchanged; an older store (no increments table) opens and resumes
unchanged; a SIGKILLed sweep loses no finished step and its re-run continues each path where it stopped."""

import os
import signal
import sqlite3
import subprocess

import pytest

from grainshear.errors import SweepSpecError
from grainshear.params import params_from_dict
from grainshear.protocols import prepare_packing
from grainshear.protocols.incremental import incremental_to_ms, sigma_steps
from grainshear.sweep import SweepSpec, load_increments, load_results, load_sessions, run_sweep
from grainshear.sweep.layout import db_path

from .conftest import ROOT, count_rows, kill_group, popen_sweep, sweep_command, wait_for

INCR = {"protocol": "incremental", "sigma_step": 0.04}


def direct_path(L, S, step, seed, **extra):
    p = params_from_dict({"geometry": "shear", "dim": 2, "L": L, "sigma": S, "protocol": "incremental",
                          "sigma_step": step, **extra})  # fmt: skip
    return incremental_to_ms(prepare_packing(p, seed).packing, p, seed=seed)


def test_statepoints_one_path_per_L_and_seed():
    base = {"L": [5, 7], "sigma": [0.04, 0.08, 0.12], "runs": 3}
    spec = SweepSpec.from_dict({**base, "params": INCR})
    pts = spec.statepoints()
    assert len(pts) == spec.n_runs == 6 and {p.sigma for p in pts} == {0.12}
    assert all(p.params["protocol"] == "incremental" for p in pts)
    single = SweepSpec.from_dict(base).statepoints()
    # the path shares the single-step runs' preparation of its (L, seed) ...
    assert {(p.L, p.seed): p.prep_id for p in pts} == {(p.L, p.seed): p.prep_id for p in single}
    # ... and the single-step ids do not change when protocol = "single" is written out
    explicit = SweepSpec.from_dict({**base, "params": {"protocol": "single"}}).statepoints()
    assert [p.task_id for p in explicit] == [p.task_id for p in single]
    assert {p.task_id for p in pts}.isdisjoint(p.task_id for p in single)


def test_study_sigma_off_the_step_grid_is_refused():
    with pytest.raises(SweepSpecError, match=r"sigma: .*0\.05"):
        SweepSpec.from_dict({"L": [5], "sigma": [0.04, 0.05], "runs": 1, "params": INCR})
    with pytest.raises(SweepSpecError, match="sigma_step"):
        SweepSpec.from_dict({"L": [5], "sigma": [0.04], "runs": 1, "params": {"protocol": "incremental"}})


def test_sweep_paths_equal_direct_paths_bit_for_bit(tmp_path, write_study, cluster):
    out = tmp_path / "out"
    study = write_study(L=(5,), sigma=(0.04, 0.08, 0.12), runs=2, keep_packings=True, params=INCR)
    s = run_sweep(study, out, scheduler=cluster.scheduler_address)
    assert (s.total, s.executed, s.failed) == (2, 2, 0)
    steps = load_increments(out)
    runs = load_results(out)
    assert len(runs) == 2 and set(runs.sigma) == {0.12}
    for seed, g in steps.groupby("seed"):
        direct = direct_path(5, 0.12, 0.04, int(seed))
        assert list(g.k) == [s.k for s in direct.increments]
        assert list(g.sigma) == [s.sigma for s in direct.increments]
        assert list(g.delta_gamma_ms) == [s.delta_value for s in direct.increments]  # exact
        assert list(g.gamma_ms) == [s.value for s in direct.increments]
        assert list(g.steps) == [s.steps for s in direct.increments]
        run = runs[runs.seed == seed].iloc[0]
        assert run.gamma_ms == direct.value and run.status == direct.status and run.steps == direct.steps
        # keep_packings: every step's end state is kept, named in its row
        assert all(os.path.isfile(out / f) for f in g.packing_file)
    assert {"z", "phi_ms"} <= set(steps.columns)  # microstructure along the load path
    again = run_sweep(study, out, scheduler=cluster.scheduler_address)
    assert again.executed == 0 and len(load_increments(out)) == len(steps)


def test_an_older_store_opens_and_resumes_unchanged(tmp_path, write_study, cluster):
    out = tmp_path / "out"
    study = write_study(L=(5,), sigma=(0.1,), runs=2)
    run_sweep(study, out, scheduler=cluster.scheduler_address)
    conn = sqlite3.connect(db_path(out))
    conn.execute("DROP TABLE increments")  # as a store written before the table existed
    conn.commit()
    conn.close()
    before = load_results(out)
    assert load_increments(out).empty  # a reader of the older store finds no steps, and no error
    again = run_sweep(study, out, scheduler=cluster.scheduler_address)
    assert again.executed == 0 and again.skipped == 2
    after = load_results(out)
    assert after.task_id.tolist() == before.task_id.tolist() and after.gamma_ms.equals(before.gamma_ms)
    conn = sqlite3.connect(db_path(out))
    assert conn.execute("SELECT COUNT(*) FROM increments").fetchone()[0] == 0  # created, additively
    conn.close()


@pytest.mark.slow
def test_sigkill_mid_path_loses_no_finished_step(tmp_path, write_study):
    params = {"protocol": "incremental", "sigma_step": 0.02, "strain_cap": 1.0}
    sigma = tuple(round(0.02 * k, 2) for k in range(1, 11))
    study = write_study(L=(7,), sigma=sigma, runs=2, params=params)
    out = tmp_path / "out"
    proc = popen_sweep(study, "--out", out, "--workers", "1", "--quiet")
    try:
        wait_for(
            lambda: count_rows(out, "increments") >= 4 or proc.poll() is not None,
            timeout=300,
            what="4 committed steps",
        )
        os.kill(proc.pid, signal.SIGKILL)
        assert proc.wait(timeout=30) == -signal.SIGKILL
    finally:
        kill_group(proc)
    before = load_increments(out).set_index(["task_id", "k"])
    n_paths_done = len(load_results(out))
    assert n_paths_done < 2, "the sweep was not killed mid-path"
    rerun = subprocess.run(
        sweep_command(study, "--out", out, "--workers", "1"),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert rerun.returncode == 0, rerun.stderr
    after = load_increments(out).set_index(["task_id", "k"])
    # every step committed before the kill is there, untouched (same row, same session and time)
    kept = after.loc[before.index]
    assert kept.finished_at.equals(before.finished_at) and (kept.session == 1).all()
    assert kept.gamma_ms.equals(before.gamma_ms)
    # the re-run continued each path after its last stored step: no step ran twice
    new = after[after.session == 2]
    assert set(new.index).isdisjoint(before.index)
    for tid in {t for t, _ in before.index}:
        assert new.loc[tid].index.min() == before.loc[tid].index.max() + 1 if tid in new.index else True
    # and the resumed paths are the uninterrupted ones, bit for bit
    runs = load_results(out)
    assert len(runs) == 2 and load_sessions(out).outcome.iloc[-1] == "complete"
    for seed, g in after.reset_index().groupby("seed"):
        direct = direct_path(7, 0.2, 0.02, int(seed), strain_cap=1.0)
        assert list(g.gamma_ms) == [s.value for s in direct.increments]
        assert list(g.sigma) == sigma_steps(0.2, 0.02)[: len(g)]
    assert not any((out / "packings" / "steps").iterdir())  # the resume files of finished paths are gone


def test_the_shipped_example_study_reads():
    spec = SweepSpec.from_toml(os.path.join(ROOT, "examples", "incremental-2d.toml"))
    assert spec.incremental and spec.n_runs == 8 and {p.sigma for p in spec.statepoints()} == {0.3}


def test_riverbed_paths_in_a_sweep(tmp_path, write_study, cluster):
    text = 'geometry = "riverbed"\nL = [5]\nsigma = [0.1, 0.2]\nruns = 1\n[params]\nprotocol = "incremental"\nsigma_step = 0.1\n'
    out = tmp_path / "out"
    run_sweep(write_study(text=text), out, scheduler=cluster.scheduler_address)
    steps = load_increments(out)
    p = params_from_dict(
        {"geometry": "riverbed", "L": 5, "sigma": 0.2, "protocol": "incremental", "sigma_step": 0.1}
    )
    direct = incremental_to_ms(prepare_packing(p, 0).packing, p, seed=0)
    assert list(steps.delta_delta_ms) == [s.delta_value for s in direct.increments]
    assert list(steps.delta_ms) == [s.value for s in direct.increments]
    assert load_results(out).delta_ms.iloc[0] == direct.value


def test_report_draws_the_incremental_figure(tmp_path, write_study, cluster):
    from grainshear.report.figures import figure_plan
    from grainshear.study import analyse_study, paper_values

    out = tmp_path / "out"
    study = write_study(L=(5,), sigma=(0.04, 0.08, 0.12), runs=3, params=INCR)
    run_sweep(study, out, scheduler=cluster.scheduler_address)
    spec = SweepSpec.from_toml(study)
    a = analyse_study(spec, out, "shear2d", n_bootstrap=0)
    assert a.increments is not None and len(a.increments) >= 3
    plan = {name: draw for name, _ref, _title, _cap, draw in figure_plan(a, paper_values())}
    fig = plan["extra_shear2d_incremental"]()
    assert len(fig.axes) == 2 and all(ax.lines or ax.collections for ax in fig.axes)
