"""``grainshear plan``: bad input exits 2 naming it and writes nothing; the JSON keys; a real pilot sweep's
store as the cost source; the proposed design written as a study file."""

import json
import os

import pytest

from grainshear.cli import main
from grainshear.study.planner import load_design

STUDY = """name = "plan-test"
geometry = "shear"
dim = 2
L = [7, 14, 28]
sigma = [0.088, 0.0935, 0.099, 0.1045, 0.11, 0.1155, 0.121, 0.1265, 0.132]
runs = {{ 7 = 2000, 14 = 1000, 28 = 500 }}
[params]
strain_cap = {cap}
"""


@pytest.fixture
def study(tmp_path):
    path = tmp_path / "study.toml"
    path.write_text(STUDY.format(cap=3.0))
    return str(path)


@pytest.fixture(scope="module")
def pilot(tmp_path_factory):
    """A real (tiny) pilot sweep: 2D L = 4, 5, 24 runs with the fast settings."""
    from grainshear.sweep import run_sweep

    d = tmp_path_factory.mktemp("pilot")
    spec = d / "pilot.toml"
    spec.write_text(
        'L = [4, 5]\nsigma = [0.06, 0.09, 0.12]\nruns = 4\n[params]\nstrain_cap = 1.0\nfinish = "fire"\nphi0 = 0.45\n'
    )
    out = d / "out"
    run_sweep(str(spec), str(out), workers=2)
    return str(out)


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["--target", "zeta=0.1"], "unknown parameter 'zeta'"),
        (["--target", "nu=abc"], "nu must be a number > 0"),
        (["--target", "nu=0"], "nu must be a finite number > 0"),
        (["--target", "beta_over_nu=-0.06"], "beta_over_nu must be a finite number > 0"),
        (["--target", "sigma_c"], "'sigma_c' is not NAME=VALUE"),
        (["--draws", "1"], "--draws must be an integer >= 2"),
        (["--level", "1.5"], "--level must be in"),
        (["--workers", "0"], "--workers must be"),
        (["--from", "{tmp}/nowhere"], "--from: .*nowhere is not a directory"),
        (["--from", "{tmp}"], "--from: .* is not a sweep results directory"),
        (["--write-study", "{tmp}/new.toml"], "--write-study needs --target or --budget"),
        (["--budget", "-1"], "--budget must be a number of core-hours > 0"),
        (["--budget", "1", "--target", "nu=0.3"], "give --target or --budget, not both"),
        (["--target", "nu=0.3", "--write-study", "{tmp}/no/such/dir/new.toml"], "does not exist"),
    ],
)
def test_bad_input_exits_2_naming_it_and_writes_nothing(study, tmp_path, capsys, args, match):
    import re

    before = sorted(os.listdir(tmp_path))
    argv = ["plan", study] + [a.format(tmp=tmp_path) for a in args]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert re.search(match, err), err
    assert sorted(os.listdir(tmp_path)) == before


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("# just a comment\nnot toml at all [", "not a study file"),
        ("title = 'a TOML file, not a study'\n", "unknown key"),
        (STUDY.format(cap=3.0).replace("14 = 1000, ", ""), r"runs: no runs given for L = \[14\]"),
        (STUDY.format(cap=-1.0), "strain_cap"),
    ],
)
def test_a_non_study_file_exits_2(tmp_path, capsys, text, match):
    import re

    path = tmp_path / "x.toml"
    path.write_text(text)
    assert main(["plan", str(path)]) == 2
    assert re.search(match, capsys.readouterr().err)


def test_json_keys(study, capsys):
    # the study's own design evaluated (a --target search's keys: the pilot test below)
    assert main(["plan", study, "--draws", "6", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    for k in ("core_hours", "predicted", "cost_table"):
        assert k in d
    for k in ("sigma_c", "nu", "beta_over_nu"):
        assert d["predicted"][k]["sd"] > 0
    if d["core_hours"] is None:
        assert any("no cost" in n for n in d["notes"])


@pytest.mark.slow
def test_pilot_store_gives_the_costs_and_the_proposal_is_written(study, pilot, tmp_path, capsys):
    assert main(["plan", study, "--from", pilot, "--draws", "6", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["core_hours"] > 0
    assert "measured in the pilot" in d["cost_source"]
    drive = [r for r in d["cost_table"] if r["stage"] == "drive"]
    assert len(drive) == 27 and {r["runs"] for r in drive} == {2000, 1000, 500}
    assert sum(r["share"] for r in d["cost_table"]) == pytest.approx(1.0)
    # the pilot (L = 4, 5, three Sigma) cannot be fitted: the truth falls back to the paper's, and says so
    assert any("could not be fitted" in n for n in d["notes"])
    assert any("extrapolated" in n for n in d["notes"])

    out = tmp_path / "proposed.toml"
    argv = [
        "plan",
        study,
        "--from",
        pilot,
        "--draws",
        "8",
        "--target",  # loose: each shape meets it on its first rung of runs (a third of the search's time)
        "sigma_c=0.05,nu=2,beta_over_nu=1",
    ]
    assert main([*argv, "--write-study", str(out), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    prop = d["design"]
    assert prop["core_hours"] > 0 and "p_within_target" in prop["predicted"]["nu"]
    text = out.read_text()
    assert text.startswith("# Proposed by `grainshear plan")
    back = load_design(out)
    assert list(back.L) == prop["L"] and [back.runs_per_L[L] for L in back.L] == list(
        prop["runs_per_L"].values()
    )
    assert back.cap == 3.0
