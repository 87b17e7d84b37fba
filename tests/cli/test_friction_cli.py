"""Friction through the command line: run (and --from a frictional packing), sweep, reproduce; bad input
exits 2 with nothing written."""

import json

import numpy as np
import pytest

from grainshear.cli import main
from grainshear.model.state import Packing
from grainshear.study import load_study
from grainshear.sweep import load_results


def test_run_with_friction_writes_a_frictional_packing(tmp_path, capsys):
    out = tmp_path / "x"
    rc = main(
        ["run", "--L", "5", "--sigma", "0.2", "--seed", "1", "--friction", "0.3", "--out", str(out), "--json"]
    )
    assert rc == 0
    d = json.loads(capsys.readouterr().out)
    assert d["params"]["friction"] == 0.3 and d["status"] == "ms"
    final = Packing.from_npz(out / "final.npz")
    assert final.omega.shape == (25, 1) and final.contacts[0].shape[0] > 0
    # driving the frictional MS packing again at the same Sigma: it is already at MS
    rc = main(["run", "--from", str(out / "final.npz"), "--sigma", "0.2", "--friction", "0.3", "--out",
               str(tmp_path / "y"), "--json"])  # fmt: skip
    assert rc == 0
    d2 = json.loads(capsys.readouterr().out)
    assert d2["steps"] == 100 and abs(d2["gamma_ms"]) < 1e-9


@pytest.mark.parametrize(
    "extra",
    [["--friction", "-0.2"], ["--friction", "0.3", "--kt-ratio", "2"], ["--kt-ratio", "0.5"],
     ["--friction", "nan"], ["--geometry", "riverbed", "--friction", "0.3", "--kt-ratio", "1.5"]],
)  # fmt: skip
def test_bad_friction_input_exits_2_writing_nothing(tmp_path, capsys, extra):
    out = tmp_path / "x"
    rc = main(["run", "--L", "5", "--sigma", "0.2", *extra, "--out", str(out)])
    assert rc == 2
    assert not out.exists()
    err = capsys.readouterr().err
    assert "friction" in err or "kt_ratio" in err


def test_riverbed_run_and_sweep_with_friction_on_the_flat_floor(tmp_path, capsys):
    """The riverbed with its default flat no-slip floor and mu = 0.3: a run reaches MS below onset and
    writes a frictional packing; a tiny sweep over two Sigma' gives finite delta_ms."""
    out = tmp_path / "r"
    rc = main(["run", "--geometry", "riverbed", "--L", "8", "--sigma", "0.2", "--seed", "1", "--friction",
               "0.3", "--out", str(out), "--json"])  # fmt: skip
    assert rc == 0
    d = json.loads(capsys.readouterr().out)
    assert d["params"]["friction"] == 0.3 and d["params"]["floor"] == "flat_noslip" and d["status"] == "ms"
    final = Packing.from_npz(out / "final.npz")
    assert final.omega.shape == (40, 1) and final.floor_pos.shape[0] == 0
    study = tmp_path / "s.toml"
    study.write_text(
        'name = "rf"\ngeometry = "riverbed"\nL = [8]\nsigma = [0.1, 0.2]\nruns = 1\n[params]\nfriction = 0.3\n'
    )
    rc = main(["sweep", str(study), "--out", str(tmp_path / "out"), "--workers", "1", "--quiet"])
    assert rc == 0
    df = load_results(tmp_path / "out")
    assert len(df) == 2 and (df["param_friction"] == 0.3).all()
    assert (df["param_floor"] == "flat_noslip").all()
    assert np.isfinite(df["delta_ms"]).all()


def test_sweep_with_friction(tmp_path):
    study = tmp_path / "s.toml"
    study.write_text(
        'name = "f"\ngeometry = "shear"\ndim = 2\nL = [5]\nsigma = [0.2]\nruns = 2\n'
        "[params]\nfriction = 0.3\nstrain_cap = 2.0\n"
    )
    rc = main(["sweep", str(study), "--out", str(tmp_path / "out"), "--workers", "1", "--quiet"])
    assert rc == 0
    df = load_results(tmp_path / "out")
    assert len(df) == 2 and (df["param_friction"] == 0.3).all()
    assert np.isfinite(df["gamma_ms"]).all()


def test_reproduce_with_friction(tmp_path):
    """Every shipped study takes friction (the riverbed's on its flat no-slip floor), with the spec's settings
    and with --fast (the FIRE finish, which moves the rotations): every state point carries both."""
    for geometry in ("shear2d", "riverbed"):
        for fast in (False, True):
            spec = load_study("smoke", geometry, fast=fast, friction=0.3)
            points = spec.statepoints()
            assert points and all(sp.params["friction"] == 0.3 for sp in points)
            assert all((sp.params.get("finish") == "fire") == fast for sp in points)
