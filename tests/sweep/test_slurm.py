"""``grainshear sweep --slurm``: bad input exits 2 with nothing written (no Slurm needed)."""

import os
import subprocess
import sys

import pytest

from grainshear.cli import main
from grainshear.sweep.slurm import OPTIONS, parse_walltime, worker_lifetime

from .conftest import ROOT

STUDY = "L = [5]\nsigma = [0.1]\nruns = 2\n"


# --- bad input, no Slurm needed ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("args", "said"),
    [
        (["--slurm-option", "queu=short"], ["unknown key 'queu'", "allowed keys: " + ", ".join(OPTIONS)]),
        (["--slurm-option", "short"], ["--slurm-option must be KEY=VALUE"]),
        (["--slurm-option", "cores=two"], ["cores must be an integer >= 1", "'two'"]),
        (["--slurm-option", "cores=0"], ["cores must be an integer >= 1", "0"]),
        (["--slurm-option", "memory=1G", "--slurm-option", "memory=2G"], ["memory given twice"]),
        (["--slurm-jobs", "0"], ["--slurm-jobs must be an integer >= 1 (got 0)"]),
        (["--slurm-option", "walltime=1:2:3:4"], ["walltime must be a Slurm time", "hours:minutes:seconds"]),
        (["--slurm-option", "walltime=00:00:00"], ["walltime must be longer than zero"]),
        (
            ["--slurm-option", "walltime=10:00", "--slurm-option", "lifetime_margin=20"],
            ["lifetime_margin must be", "shorter than the walltime (600 s)"],
        ),
    ],
)
def test_bad_slurm_input_exits_2_and_writes_nothing(tmp_path, capsys, args, said):
    out = tmp_path / "out"
    study = tmp_path / "study.toml"
    study.write_text(STUDY)
    assert main(["sweep", str(study), "--out", str(out), "--slurm", *args]) == 2
    err = capsys.readouterr().err
    for text in said:
        assert text in err
    assert not out.exists()
    assert sorted(os.listdir(tmp_path)) == ["study.toml"]


@pytest.mark.parametrize("flag", [["--slurm-jobs", "2"], ["--slurm-option", "cores=2"]])
def test_slurm_flags_need_slurm(tmp_path, capsys, flag):
    study = tmp_path / "study.toml"
    study.write_text(STUDY)
    assert main(["sweep", str(study), "--out", str(tmp_path / "out"), *flag]) == 2
    assert "--slurm-jobs and --slurm-option go with --slurm" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_slurm_excludes_workers_and_scheduler(tmp_path, capsys):
    study = tmp_path / "study.toml"
    study.write_text(STUDY)
    with pytest.raises(SystemExit) as exc:
        main(["sweep", str(study), "--out", str(tmp_path / "out"), "--slurm", "--workers", "2"])
    assert exc.value.code == 2 and "not allowed with argument" in capsys.readouterr().err


def test_without_dask_jobqueue_exits_2(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "dask_jobqueue", None)  # what Python does when it is not installed
    study = tmp_path / "study.toml"
    study.write_text(STUDY)
    assert main(["sweep", str(study), "--out", str(tmp_path / "out"), "--slurm"]) == 2
    err = capsys.readouterr().err
    assert "--slurm needs the dask-jobqueue package" in err and "pip install 'grainshear[slurm]'" in err
    assert not (tmp_path / "out").exists()


def test_without_sbatch_exits_2_as_a_process(tmp_path):
    pytest.importorskip("dask_jobqueue", reason="dask-jobqueue is not installed (pip install -e '.[test]')")
    study = tmp_path / "study.toml"
    study.write_text(STUDY)
    empty = tmp_path / "bin"
    empty.mkdir()
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "grainshear.cli",
            "sweep",
            str(study),
            "--out",
            str(tmp_path / "out"),
            "--slurm",
        ],
        cwd=ROOT,
        env={**os.environ, "PATH": str(empty)},
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2, r.stderr
    assert "--slurm needs Slurm's sbatch" in r.stderr
    assert not (tmp_path / "out").exists()


def test_walltime_and_lifetime():
    assert [parse_walltime(t) for t in ("5", "5:30", "2:00:00", "1-2", "1-2:03", "1-2:03:04")] == [
        300,
        330,
        7200,
        93600,
        93780,
        93784,
    ]
    lifetime, stagger = worker_lifetime(parse_walltime("01:00:00"))
    assert (lifetime, stagger) == (3300, 150)  # leaves 2.5 to 7.5 minutes before the walltime
    assert lifetime + stagger < 3600
