"""Command-line manners: output into a closed pipe ends quietly for every sub-command, --sigma has no hidden
default, and the generated parameter flags carry their meaning, range and default."""

import os
import subprocess
import sys

import pytest

from grainshear.cli import BROKEN_PIPE_STATUS, COMMANDS, build_parser, main
from grainshear.sweep import SweepSpec
from grainshear.sweep.store import Store

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
ENV = {**os.environ, "PYTHONPATH": ROOT + os.pathsep + os.environ.get("PYTHONPATH", "")}


@pytest.fixture
def sweep_dir(tmp_path):
    """A sweep directory whose study is registered (every run pending): enough for status and export."""
    (tmp_path / "s.toml").write_text("L = [5, 6]\nsigma = [0.1, 0.2, 0.3]\nruns = 40\n")
    out = tmp_path / "out"
    out.mkdir()
    with Store.open(out / "sweep.sqlite") as store:
        store.add_study(SweepSpec.from_toml(tmp_path / "s.toml"), store.begin_session(pid=1))
    return out


def _into_closed_pipe(argv) -> subprocess.CompletedProcess:
    """Run ``grainshear ARGV`` with its stdout a pipe whose reading end is closed before it writes."""
    r, w = os.pipe()
    os.close(r)  # nobody will read: the first write that reaches the pipe fails with EPIPE
    try:
        return subprocess.run(
            [sys.executable, "-m", "grainshear.cli", *argv],
            stdout=w,
            stderr=subprocess.PIPE,
            text=True,
            env=ENV,
            timeout=300,
            check=False,
        )
    finally:
        os.close(w)


@pytest.mark.parametrize("command", [None, *COMMANDS])
def test_help_into_a_closed_pipe_is_quiet(command):
    res = _into_closed_pipe([command, "--help"] if command else ["--help"])
    assert "Traceback" not in res.stderr and "BrokenPipeError" not in res.stderr, res.stderr
    assert res.stderr == ""
    # argparse swallows the error of a write that fails inside --help (status 0); a failed final flush
    # gives the Unix status of a tool killed by SIGPIPE
    assert res.returncode in (0, BROKEN_PIPE_STATUS)


@pytest.mark.parametrize(
    "argv", [["status", "{d}"], ["status", "{d}", "--json"], ["export", "{d}", "-o", "-"]]
)
def test_output_into_a_closed_pipe_is_quiet(sweep_dir, argv):
    res = _into_closed_pipe([a.format(d=sweep_dir) for a in argv])
    assert res.stderr == "" and res.returncode == BROKEN_PIPE_STATUS


def test_status_piped_into_head(sweep_dir):
    """The real thing: a shell pipe into ``head -1`` (head leaves after one line)."""
    cmd = f"{sys.executable} -m grainshear.cli status {sweep_dir} | head -1"
    res = subprocess.run(cmd, shell=True, capture_output=True, text=True, env=ENV, timeout=300, check=False)
    assert res.returncode == 0 and res.stderr == ""
    assert res.stdout.startswith(f"{sweep_dir}: 240 runs") and res.stdout.count("\n") == 1


def test_sigma_is_required_for_a_driven_run(tmp_path, capsys):
    out = tmp_path / "never"
    assert main(["run", "--L", "5", "--seed", "1", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--sigma" in err and "--prepare-only" in err and not out.exists()


def test_sigma_is_required_with_from(tmp_path, capsys):
    out = tmp_path / "p"
    assert main(["run", "--L", "4", "--seed", "1", "--prepare-only", "--out", str(out)]) == 0
    capsys.readouterr()
    assert main(["run", "--from", str(out / "initial.npz"), "--out", str(tmp_path / "never")]) == 2
    assert "--sigma" in capsys.readouterr().err and not (tmp_path / "never").exists()


def _run_parser():
    return next(a for a in build_parser()._actions if a.dest == "command").choices["run"]


@pytest.mark.parametrize(
    ("flag", "words"),
    [
        ("--kappa", ("stiffness", "> 0", "default 1000")),
        ("--dt-factor", ("time step", "(0, 1]", "default 0.1")),
        ("--floor", ("frozen_lattice", "flat_noslip (riverbed)")),
        ("--H", ("flow speed", "[D]", "riverbed only")),
        ("--phi0", ("packing fraction", "(0, 0.6]", "default 0.3")),
    ],
)
def test_parameter_flags_have_help(flag, words):
    parser = _run_parser()
    entry = next(a.help for a in parser._actions if flag in a.option_strings)
    for w in words:
        assert w in entry, (flag, w, entry)


def test_every_parameter_flag_has_a_help_line():
    params = [a for a in _run_parser()._actions if a.dest.startswith("param_")]
    assert len(params) > 20
    for a in params:
        assert a.help and "default" in a.help and "(ShearParams)" not in a.help, a.dest
