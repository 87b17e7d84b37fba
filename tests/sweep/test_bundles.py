"""Bundled sweeps: many short runs in few tasks, every run stored once (as rows of its own), the same numbers
as an unbundled sweep, and a bundled sweep SIGKILLed mid-way resumes like an unbundled one."""

import os
import signal
import subprocess

import pytest

from grainshear.sweep import SweepSpec, load_results, load_sessions, run_sweep
from grainshear.sweep.bundles import Group, make_bundles

from .conftest import ROOT, count_rows, kill_group, popen_sweep, sweep_command, wait_for


def test_groups_are_packed_whole_up_to_the_target():
    groups = [Group(str(k), (f"t{k}",), s) for k, s in enumerate([3.0, 3.0, 3.0, 9.5, 10.0, 0.5, 12.0])]
    bundles, alone = make_bundles(groups, 10.0)
    assert [[g.prep_id for g in b] for b in bundles] == [["0", "1", "2"], ["3", "5"]]
    assert [g.prep_id for g in alone] == ["4", "6"]  # at or above the target: tasks of their own
    for b in bundles:
        assert sum(g.seconds for g in b) <= 10.0
    with pytest.raises(ValueError, match="bundle target"):
        make_bundles(groups, 0.0)


def _numbers(out):
    df = load_results(out).set_index("task_id").sort_index()
    return df[["status", "gamma_ms", "steps", "prepare_steps", "phi_ms"]]


def test_a_bundled_sweep_stores_the_same_rows_as_an_unbundled_one(tmp_path, write_study, cluster):
    from distributed import Client

    study = write_study(L=(5, 7), sigma=(0.05, 0.1, 0.15), runs=4)
    spec = SweepSpec.from_toml(study)
    with Client(cluster) as client:
        plain = run_sweep(spec, tmp_path / "plain", scheduler=client)
        bundled = run_sweep(spec, tmp_path / "bundled", scheduler=client, bundle_seconds=8.0)
    assert plain.bundles == 0 and plain.done == bundled.done == 24
    # 8 preparations of ~3.6 predicted core-seconds each with their 3 runs: 2 to a bundle of 8 s
    assert bundled.bundles == 4 and bundled.preps_run == 8
    a, b = _numbers(tmp_path / "plain"), _numbers(tmp_path / "bundled")
    assert a.equals(b)
    rows = load_results(tmp_path / "bundled")
    assert rows.task_id.is_unique and (rows.attempts == 1).all()


@pytest.mark.slow
def test_a_bundled_sweep_killed_with_sigkill_resumes_like_an_unbundled_one(tmp_path, write_study):
    study = write_study(L=(7,), sigma=(0.05, 0.1, 0.15), runs=12, keep_packings=True)
    out = tmp_path / "out"
    # two preparations (each predicted 4.6 core-seconds with its 3 runs) a bundle: 6 bundles
    flags = ["--workers", "2", "--bundle-seconds", "10"]
    proc = popen_sweep(study, "--out", out, *flags, "--quiet")
    try:
        wait_for(lambda: count_rows(out) >= 6 or proc.poll() is not None, timeout=180, what="6 stored runs")
        os.kill(proc.pid, signal.SIGKILL)
        assert proc.wait(timeout=30) == -signal.SIGKILL
    finally:
        kill_group(proc)
    before = load_results(out).set_index("task_id")
    assert 6 <= len(before) < 36, f"the sweep was not killed mid-way ({len(before)} of 36 runs stored)"
    rerun = subprocess.run(
        sweep_command(study, "--out", out, *flags), cwd=ROOT, capture_output=True, text=True, timeout=300
    )
    assert rerun.returncode == 0, rerun.stderr
    assert "bundles" in rerun.stdout
    after = load_results(out).set_index("task_id")
    assert len(after) == 36 and after.index.is_unique and set(after.status) == {"ms"}
    kept = after.loc[before.index]  # the runs stored before the kill are untouched
    assert kept.finished_at.equals(before.finished_at) and (kept.session == 1).all()
    new = after[after.session == 2]
    assert len(new) == 36 - len(before)
    sessions = load_sessions(out).set_index("session")
    assert sessions.loc[2, "n_submitted"] == 36 - len(before)
    # one whole final packing per stored run, none half-written
    assert sorted(os.listdir(out / "packings" / "final")) == sorted(f"{t}.npz" for t in after.index)
    # the same numbers as an unbundled sweep of the study
    plain = subprocess.run(
        sweep_command(study, "--out", tmp_path / "plain", "--workers", "2"),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert plain.returncode == 0, plain.stderr
    assert _numbers(out).equals(_numbers(tmp_path / "plain"))
