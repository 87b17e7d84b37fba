"""grainshear merge on real sweeps, real run tables and a real SQLite file: the union of the runs, idempotent
and independent of the order of the sources; a source of another study, or a corrupt or foreign file, refused
whole with DEST unchanged; a merge killed with SIGKILL at any moment leaves DEST as it was or fully merged; a
sweep on a merged directory runs only what it lacks; runs of one identity under different caps shown once."""

import gzip
import hashlib
import os
import random
import signal
import sqlite3
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest

from grainshear.cli import main
from grainshear.study.merge import merge
from grainshear.sweep import SweepSpec, load_results, run_sweep
from grainshear.sweep.identity import run_key
from grainshear.sweep.layout import db_path

from ..sweep.conftest import study_text
from .conftest import study_file

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _study(tmp_path, name, **kw):
    return study_file(tmp_path, name, **kw)


def _values(out) -> pd.Series:
    df = load_results(out)
    return df.set_index("task_id").sort_index().gamma_ms


def _digest(out) -> str:
    """The stored results of a directory, as a hash (what a refused merge must leave unchanged)."""
    if not os.path.exists(db_path(out)):
        return "absent"
    conn = sqlite3.connect(f"file:{db_path(out)}?mode=ro", uri=True)
    try:
        rows = conn.execute("SELECT * FROM results ORDER BY task_id").fetchall()
        tasks = conn.execute("SELECT task_id, params FROM tasks ORDER BY task_id").fetchall()
    finally:
        conn.close()
    return hashlib.sha256(repr((rows, tasks)).encode()).hexdigest()


@pytest.fixture(scope="module")
def two_sweeps(tmp_path_factory, cluster):
    """Two results directories of one study: seeds 0-1 and seeds 2-3 (L = 5, two Sigma)."""
    tmp = tmp_path_factory.mktemp("sweeps")
    a, b = tmp / "a", tmp / "b"
    addr = cluster.scheduler_address
    run_sweep(_study(tmp, "a", L=(5,), sigma=(0.05, 0.15), runs=2), a, scheduler=addr)
    run_sweep(_study(tmp, "b", L=(5,), sigma=(0.05, 0.15), runs=2, base_seed=2), b, scheduler=addr)
    return tmp, a, b


def test_union_idempotent_and_order_independent(two_sweeps, tmp_path):
    _tmp, a, b = two_sweeps
    s1 = merge(tmp_path / "ab", [a, b])
    s2 = merge(tmp_path / "ba", [b, a])
    assert s1.added == s2.added == 8 and s1.present == 0
    ab, ba = _values(tmp_path / "ab"), _values(tmp_path / "ba")
    expect = pd.concat([_values(a), _values(b)]).sort_index()
    pd.testing.assert_series_equal(ab, expect)
    pd.testing.assert_series_equal(ba, expect)
    before = _digest(tmp_path / "ab")
    again = merge(tmp_path / "ab", [b, a])  # the same sources again: nothing changes
    assert again.added == 0 and again.present == 8
    assert _digest(tmp_path / "ab") == before
    df = load_results(tmp_path / "ab")
    assert set(df.source) == {"a", "b"} and df.merged_at.notna().all()
    assert not any(os.sep in s for s in df.source)  # a name, never a path


def test_a_table_round_trip_and_a_sweep_runs_only_what_is_missing(two_sweeps, tmp_path, cluster):
    tmp, a, _b = two_sweeps
    table = tmp_path / "a.csv.gz"
    assert main(["export", str(a), "-o", str(table)]) == 0  # written as csv; pandas reads the .gz name too
    df = pd.read_csv(table)
    table_gz = tmp_path / "a2.csv.gz"
    df.to_csv(table_gz, index=False, compression="gzip")
    dest = tmp_path / "d"
    assert main(["merge", str(dest), str(table_gz)]) == 0
    pd.testing.assert_series_equal(_values(dest), _values(a))
    orig, merged = load_results(a).set_index("task_id"), load_results(dest).set_index("task_id")
    for col in ("z", "init_z", "phi_ms", "init_phi", "steps", "plate_final_y", "cpu_seconds"):
        np.testing.assert_array_equal(merged.loc[orig.index, col].astype(float), orig[col].astype(float))
    # a sweep of the study with one more seed runs only that seed's runs
    s = run_sweep(
        _study(tmp, "a3", L=(5,), sigma=(0.05, 0.15), runs=3), dest, scheduler=cluster.scheduler_address
    )
    assert s.executed == 2 and len(load_results(dest)) == 6


def test_another_study_refused_whole_unless_kept_apart(two_sweeps, tmp_path, cluster, capsys):
    tmp, a, _b = two_sweeps
    k = tmp_path / "kappa500"
    run_sweep(
        _study(tmp, "k", L=(5,), sigma=(0.05,), runs=1, params={"kappa": 500.0}),
        k,
        scheduler=cluster.scheduler_address,
    )
    dest = tmp_path / "d"
    merge(dest, [a])
    before = _digest(dest)
    assert main(["merge", str(dest), str(k)]) == 2
    err = capsys.readouterr().err
    assert "kappa = 1000.0 in DEST against 500.0 in kappa500" in err and "Traceback" not in err
    assert _digest(dest) == before
    # two sources of different studies into a new DEST: refused whatever the order, nothing made
    assert main(["merge", str(tmp_path / "new"), str(k), str(a)]) == 2
    assert not os.path.exists(tmp_path / "new")
    # kept as a separate study
    s = merge(dest, [a, k], other=tmp_path / "other")
    assert s.other == 1 and s.added == 0 and _digest(dest) == before
    assert len(load_results(tmp_path / "other")) == 1
    # and a sweep of the other study into DEST is refused too, naming the parameter (issue 33)
    with pytest.raises(Exception, match=r"kappa = 1000\.0"):
        run_sweep(_study(tmp, "k2", L=(5,), sigma=(0.05,), runs=1, params={"kappa": 500.0}), dest, workers=1)
    assert _digest(dest) == before


@pytest.mark.parametrize("damage", ["truncated", "garbage", "foreign", "tampered", "empty", "missing"])
def test_corrupt_or_foreign_input_refused_with_dest_unchanged(two_sweeps, tmp_path, damage, capsys):
    _tmp, a, _b = two_sweeps
    dest = tmp_path / "d"
    merge(dest, [a])
    before = _digest(dest)
    table = tmp_path / "x.csv.gz"
    load_results(a).to_csv(table, index=False, compression="gzip")
    data = table.read_bytes()
    if damage == "truncated":
        table.write_bytes(data[: len(data) // 2])
    elif damage == "garbage":
        table.write_bytes(os.urandom(4000))
    elif damage == "foreign":
        pd.DataFrame({"x": [1, 2], "y": [3, 4]}).to_csv(table, index=False, compression="gzip")
    elif damage == "tampered":  # a row whose task id does not match its parameters
        df = pd.read_csv(table)
        df.loc[0, "param_kappa"] = 999.0
        df.to_csv(table, index=False, compression="gzip")
    elif damage == "empty":
        with gzip.open(table, "wb"):
            pass
    else:
        table = tmp_path / "nothing.csv.gz"
    assert main(["merge", str(dest), str(table)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and table.name in err
    assert _digest(dest) == before


def test_one_run_under_two_caps_is_shown_once(tmp_path, cluster):
    """A strain cap is a censoring point: the same run (seed, parameters) stopped at a small cap and run to
    MS under a larger one is one run; the table shows the run that ended."""
    out = tmp_path / "caps"
    addr = cluster.scheduler_address
    small = run_sweep(
        _study(tmp_path, "s", L=(5,), sigma=(0.15,), runs=2, params={"strain_cap": 1e-4}), out, scheduler=addr
    )
    assert small.executed == 2
    df = load_results(out)
    assert (df.status == "strain_cap").all()
    run_sweep(_study(tmp_path, "l", L=(5,), sigma=(0.15,), runs=2), out, scheduler=addr)
    every = load_results(out, each_run_once=False)
    once = load_results(out)
    assert len(every) == 4 and len(once) == 2 and every.run_key.nunique() == 2
    assert (once.status == "ms").all() and set(once.cap) == {10.0}


def _synthetic_table(tmp_path, runs=100) -> tuple:
    """A run table of a study (params columns included) with made-up values: nothing is simulated."""
    text = study_text(L=(5, 6), sigma=tuple(round(0.02 * k, 2) for k in range(1, 16)), runs=runs)
    path = tmp_path / "big.toml"
    path.write_text(text)
    spec = SweepSpec.from_toml(path)
    rng = random.Random(0)
    rows = []
    for p in spec.statepoints():
        row = {"task_id": p.task_id, "geometry": "shear", "dim": 2, "L": p.L, "sigma": p.sigma, "seed": p.seed,
               "gamma_ms": rng.expovariate(20.0), "status": "ms", "censored": False, "steps": 1000}  # fmt: skip
        row.update(
            {f"param_{k}": v for k, v in p.params.items() if k not in ("geometry", "dim", "L", "sigma")}
        )
        rows.append(row)
    table = tmp_path / "big.csv.gz"
    pd.DataFrame(rows).to_csv(table, index=False, compression="gzip")
    return table, spec, len(rows)


def _results(out) -> int:
    if not os.path.exists(db_path(out)):
        return -1
    conn = sqlite3.connect(f"file:{db_path(out)}?mode=ro", uri=True)
    try:
        return conn.execute("SELECT COUNT(*) FROM results").fetchone()[0]
    finally:
        conn.close()


@pytest.mark.slow
def test_sigkill_mid_merge_leaves_dest_whole(tmp_path):
    table, spec, n = _synthetic_table(tmp_path)
    assert n == 3000
    half = tmp_path / "half.csv.gz"
    df = pd.read_csv(table)
    df[df.seed < 50].to_csv(half, index=False, compression="gzip")
    cmd = [sys.executable, "-m", "grainshear.cli", "merge"]
    t0 = time.perf_counter()
    subprocess.run([*cmd, str(tmp_path / "timing"), str(table)], check=True, capture_output=True, cwd=ROOT)
    full = time.perf_counter() - t0
    rng = random.Random(1)
    outcomes = []
    for trial in range(4):
        existing = trial % 2 == 1
        dest = tmp_path / f"d{trial}"
        if existing:
            subprocess.run([*cmd, str(dest), str(half)], check=True, capture_output=True, cwd=ROOT)
        before = _results(dest)
        proc = subprocess.Popen([*cmd, str(dest), str(table)], cwd=ROOT, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)  # fmt: skip
        time.sleep(rng.uniform(0.2, 0.95) * full)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        after = _results(dest)
        assert after in (before, n), (trial, before, after)
        outcomes.append(after == n)
        # whatever was left, merging again completes it, and the values are the table's
        subprocess.run([*cmd, str(dest), str(table)], check=True, capture_output=True, cwd=ROOT)
        assert _results(dest) == n
        got = load_results(dest).set_index("task_id").gamma_ms
        np.testing.assert_array_equal(got.loc[df.task_id].values, df.gamma_ms.values)
        # the merge that completed DEST removed the build folder the killed one left
        assert [f for f in os.listdir(tmp_path) if f.startswith(f".{dest.name}.merging-")] == []
    assert run_key(spec.statepoints()[0].params, 0)  # the identity is computable for every run
