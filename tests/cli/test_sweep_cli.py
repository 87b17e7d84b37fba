"""``grainshear sweep | status | export``: bad studies exit 2 naming the key before anything is written; the
example study end to end; status and export of a results directory; export of one packing."""

import json
import os
import subprocess
import sys

import pandas as pd
import pytest

from grainshear.cli import main
from grainshear.sweep import load_results
from grainshear.sweep.lock import DirLock

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
GOOD = "L = [5]\nsigma = [0.1]\nruns = 2\n"


def write(tmp_path, text, name="study.toml"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


@pytest.mark.parametrize(
    ("text", "key", "reason"),
    [
        (GOOD + "sigmas = [0.2]\n", "sigmas", "unknown key"),
        (GOOD.replace("[5]", "[-4]"), "L[0]", "integer >= 2"),
        (GOOD.replace("[0.1]", "[]"), "sigma", "non-empty"),
        (GOOD.replace("runs = 2", "runs = 'two'"), "runs", "integer >= 1"),
        (GOOD.replace("[0.1]", "['0.1']"), "sigma[0]", "real number"),
        (GOOD + "[params]\nkappa = 'stiff'\n", "params.kappa", "kappa must be a finite real number"),
        (GOOD + "[params]\nGama = 5.0\n", "params", "unknown parameter"),
        ("L = [5\n", "study.toml", "not a valid TOML"),
    ],
)
def test_bad_study_exits_2_and_writes_nothing(tmp_path, capsys, text, key, reason):
    out = tmp_path / "out"
    rc = main(["sweep", write(tmp_path, text), "--out", str(out), "--workers", "1"])
    err = capsys.readouterr().err
    assert rc == 2
    assert key in err and reason in err
    assert not out.exists()


def test_bad_study_as_a_process(tmp_path):
    out = tmp_path / "out"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "grainshear.cli",
            "sweep",
            write(tmp_path, GOOD + "L2 = 3\n"),
            "--out",
            str(out),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2 and "L2" in r.stderr and "unknown key" in r.stderr
    assert not out.exists()


def test_bad_options_exit_2(tmp_path, capsys):
    study = write(tmp_path, GOOD)
    assert main(["sweep", study, "--out", str(tmp_path / "o"), "--workers", "0"]) == 2
    assert main(["sweep", study, "--out", str(tmp_path / "o"), "--retries", "-1"]) == 2
    (tmp_path / "file").write_text("")
    assert main(["sweep", study, "--out", str(tmp_path / "file")]) == 2
    with pytest.raises(SystemExit) as info:  # --workers and --scheduler exclude each other
        main(["sweep", study, "--out", str(tmp_path / "o"), "--workers", "1", "--scheduler", "tcp://x:1"])
    assert info.value.code == 2
    assert not (tmp_path / "o").exists()
    assert "--workers must be" in capsys.readouterr().err


def test_locked_dir_refuses(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    with DirLock(out / "lock"):
        rc = main(["sweep", write(tmp_path, GOOD), "--out", str(out), "--workers", "1"])
    assert rc == 1 and "another sweep" in capsys.readouterr().err
    assert sorted(os.listdir(out)) == ["lock"]


@pytest.mark.slow
def test_example_end_to_end_then_status_and_export(tmp_path, capsys):
    out = tmp_path / "tiny"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "grainshear.cli",
            "sweep",
            "examples/tiny-2d.toml",
            "--out",
            str(out),
            "--workers",
            "2",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    assert "24 runs" in r.stdout and "8 preparations computed" in r.stdout
    assert "\r" not in r.stderr  # no progress bar when stderr is not a terminal
    df = load_results(out)
    assert len(df) == 24 and df.task_id.is_unique and df.status.isin(["ms", "strain_cap", "step_cap"]).all()
    assert df.groupby(["L", "sigma"]).size().eq(4).all()

    assert main(["status", str(out)]) == 0
    text = capsys.readouterr().out
    assert "24 runs, 24 done" in text and "no sweep running" in text and "CPU seconds" in text
    assert main(["status", str(out), "--json"]) == 0
    st = json.loads(capsys.readouterr().out)
    assert (st["runs"], st["done"], st["pending"]) == (24, 24, 0) and len(st["points"]) == 6
    assert {p["runs"] for p in st["points"]} == {4} and len(st["preparations"]) == 2

    assert main(["export", str(out), "--format", "csv"]) == 0
    csv = pd.read_csv(out / "runs.csv")
    assert len(csv) == 24
    for col in (
        "task_id",
        "geometry",
        "dim",
        "L",
        "sigma",
        "seed",
        "gamma_ms",
        "censored",
        "converged",
        "steps",
        "wall_seconds",
        "phi_ms",
        "status",
        "error",
        "version",
    ):
        assert col in csv.columns
    assert list(csv.gamma_ms) == list(df.gamma_ms)  # full precision
    assert main(["export", str(out), "--format", "csv", "-o", str(tmp_path / "t.csv")]) == 0
    assert (tmp_path / "t.csv").exists()

    # a packing file goes to grainshear.io (extxyz here)
    prep = min((out / "packings" / "prep").iterdir())
    capsys.readouterr()
    assert main(["export", str(prep), "--format", "extxyz", "-o", str(tmp_path / "p.xyz")]) == 0
    assert (tmp_path / "p.xyz").read_text().splitlines()[0].strip().isdigit()
    assert main(["export", str(prep), "--format", "csv"]) == 2
    assert main(["export", str(out), "--format", "vtk"]) == 2


def test_export_parquet(tmp_path, capsys, monkeypatch):
    out = tmp_path / "out"
    assert (
        main(
            [
                "sweep",
                write(tmp_path, "L = 5\nsigma = 0.1\nruns = 1\n"),
                "--out",
                str(out),
                "--workers",
                "1",
                "--quiet",
            ]
        )
        == 0
    )
    import importlib.util

    if importlib.util.find_spec("pyarrow") or importlib.util.find_spec("fastparquet"):
        assert main(["export", str(out), "--format", "parquet"]) == 0
        assert len(pd.read_parquet(out / "runs.parquet")) == 1
    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util,
        "find_spec",
        lambda name, *a: None if name in ("pyarrow", "fastparquet") else real(name, *a),
    )
    capsys.readouterr()
    assert main(["export", str(out), "--format", "parquet", "-o", str(tmp_path / "x.parquet")]) == 2
    assert "pip install pyarrow" in capsys.readouterr().err and not (tmp_path / "x.parquet").exists()


def test_status_and_export_of_a_non_sweep_dir(tmp_path, capsys):
    assert main(["status", str(tmp_path)]) == 2
    assert main(["export", str(tmp_path)]) == 2
    assert main(["export", str(tmp_path / "x.txt")]) == 2
    assert "no sweep store" in capsys.readouterr().err


@pytest.mark.parametrize("content", ["schema99", "other", "junk"])
def test_a_dir_holding_another_store_refuses(tmp_path, capsys, content):
    import sqlite3

    out = tmp_path / "out"
    out.mkdir()
    db = out / "sweep.sqlite"
    if content == "junk":
        db.write_bytes(b"this is not an SQLite database, only text " * 10)
    else:
        conn = sqlite3.connect(db)
        if content == "schema99":
            conn.execute("CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)")
            conn.execute("INSERT INTO meta VALUES ('schema_version', '99')")
        else:
            conn.execute("CREATE TABLE things (x)")
        conn.commit()
        conn.close()
    before = db.read_bytes()
    rc = main(["sweep", write(tmp_path, GOOD), "--out", str(out), "--workers", "1"])
    assert rc == 2 and "sweep store" in capsys.readouterr().err  # a foreign file is bad input
    assert db.read_bytes() == before and sorted(os.listdir(out)) == ["sweep.sqlite"]  # as it was
