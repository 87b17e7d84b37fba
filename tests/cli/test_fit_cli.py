"""``grainshear fit``: JSON on good input, exit status 2 and nothing written on bad input."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from grainshear.analysis import fit_critical, synthetic_points, synthetic_runs
from grainshear.cli import main
from grainshear.commands.fit import OUTPUT_FILES
from grainshear.errors import ParameterError
from grainshear.sweep import load_results

KEYS = {
    "sigma_c",
    "sigma_c_err",
    "nu",
    "nu_err",
    "beta_over_nu",
    "beta_over_nu_err",
    "chi2_per_dof",
    "n_points",
    "windows",
    "sigma_c_ci95",
    "nu_ci95",
    "beta_over_nu_ci95",
    "points_excluded",
    "lmin_drift",
    "collapse_check",
}
REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def points_csv(tmp_path):
    path = tmp_path / "points.csv"
    synthetic_points(seed=4).drop(columns="y_true").to_csv(path, index=False)
    return path


def test_fit_prints_json_and_writes_the_window_scan(points_csv, tmp_path, capsys):
    out = tmp_path / "fit"
    rc = main(["fit", str(points_csv), "--out", str(out), "--json", "--x-max", "0.15", "0.2"])
    assert rc == 0
    res = json.loads(capsys.readouterr().out)
    assert set(res) >= KEYS
    # the 2D truth is Sigma_c = 0.11, nu = 1.84, beta/nu = 0.57: the fit lands within its stated errors
    assert abs(res["sigma_c"] - 0.11) < 2 * res["sigma_c_err"]
    assert abs(res["nu"] - 1.84) < 2 * res["nu_err"]
    windows = pd.read_csv(out / "windows.csv")
    assert len(windows) == len(res["windows"]) and set(windows["X_max"]) == {0.15, 0.2}
    assert {"L_min", "chi2_per_dof", "nu", "nu_err", "status"} <= set(windows.columns)
    assert len(pd.read_csv(out / "points.csv")) == 186  # 31 Sigma x 6 L
    assert json.loads((out / "fit.json").read_text())["sigma_c"] == res["sigma_c"]
    # the three files and no temporary (half-written) one left behind
    assert sorted(os.listdir(out)) == sorted(OUTPUT_FILES)


def test_fit_of_runs_prints_a_summary_with_the_bootstrap(tmp_path, capsys):
    runs = tmp_path / "runs.csv"
    synthetic_runs(seed=5, n_runs=100, strain_cap=10.0).to_csv(runs, index=False)
    rc = main(["fit", str(runs), "--x-max", "0.2", "--bootstrap", "20", "--no-grid"])
    text = capsys.readouterr().out
    assert rc == 0
    assert "Sigma_c" in text and "bootstrap" in text and "censored" in text


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda df: df.drop(columns="y_err"), "y_err"),
        (lambda df: df[df["L"] == 20], "two distinct L"),
        (lambda df: df.assign(y_err=-df["y_err"]), "negative"),
        (lambda df: df.assign(y=float("nan")), "NaN"),
    ],
    ids=["missing column", "one L", "negative errors", "NaN"],
)
def test_bad_input_exits_2_and_writes_nothing(tmp_path, capsys, edit, match):
    bad = tmp_path / "bad.csv"
    edit(synthetic_points(seed=0, n_runs=20).drop(columns="y_true")).to_csv(bad, index=False)
    out = tmp_path / "out"
    assert main(["fit", str(bad), "--out", str(out), "--json"]) == 2
    captured = capsys.readouterr()
    assert match in captured.err and captured.out == ""
    assert not out.exists()


def test_an_existing_out_dir_is_left_untouched_on_bad_input(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    assert main(["fit", str(tmp_path / "missing.csv"), "--out", str(out)]) == 2
    assert "neither a file nor a directory" in capsys.readouterr().err
    assert list(out.iterdir()) == []
    not_a_dir = tmp_path / "file"
    not_a_dir.write_text("x")
    assert main(["fit", str(tmp_path / "missing.csv"), "--out", str(not_a_dir)]) == 2


def test_compare_gives_the_verdict_in_the_json(points_csv, capsys):
    rc = main(
        ["fit", str(points_csv), "--json", "--no-grid", "--compare", "sigma_c=0.11,nu=1.84,beta_over_nu=0.57"]
    )
    assert rc == 0
    res = json.loads(capsys.readouterr().out)
    cmp = res["compare"]
    assert set(cmp) >= {"chi2_per_dof", "p_value", "inside_joint_95"}
    # the points were drawn at these values
    assert cmp["p_value"] > 0.01 and cmp["inside_joint_95"] is True
    lo, hi = res["sigma_c_ci95"]
    assert lo < res["sigma_c"] < hi


@pytest.mark.parametrize(
    ("value", "match"),
    [
        ("zeta=0.1,nu=1.8,beta_over_nu=0.5", "unknown parameter 'zeta'"),
        ("sigma_c=abc,nu=1.8,beta_over_nu=0.5", "sigma_c must be a number"),
        ("sigma_c=0.11,nu=1.8", "missing beta_over_nu"),
        ("sigma_c,nu=1.8,beta_over_nu=0.5", "not NAME=VALUE"),
        ("sigma_c=0.11,nu=-1,beta_over_nu=0.5", "nu must be > 0"),
    ],
)
def test_bad_compare_exits_2_naming_it(points_csv, tmp_path, capsys, value, match):
    out = tmp_path / "out"
    assert main(["fit", str(points_csv), "--compare", value, "--out", str(out)]) == 2
    captured = capsys.readouterr()
    assert match in captured.err and captured.out == ""
    assert not out.exists()


def test_bad_omega_exits_2(points_csv, capsys):
    assert main(["fit", str(points_csv), "--omega", "soon"]) == 2
    assert "--omega" in capsys.readouterr().err


STUDY = """name = "fit-cli"
geometry = "shear"
dim = 2
L = [5]
sigma = [0.1, 0.15]
runs = 2
base_seed = 0
keep_packings = false
[params]
strain_cap = 1.0
"""


def test_a_real_sweep_directory_is_read_by_the_command_not_the_analysis(tmp_path, capsys):
    """A real 4-run sweep (2 points: too few to fit): the command reads its table, the analysis refuses a path."""
    study, sweep = tmp_path / "study.toml", tmp_path / "sweep"
    study.write_text(STUDY)
    assert main(["sweep", str(study), "--out", str(sweep), "--workers", "1"]) == 0
    capsys.readouterr()
    assert main(["fit", str(sweep), "--json"]) == 2
    err = capsys.readouterr().err
    # the sweep's own points reached the fit: one L (5), two Sigma
    assert "finite-size scaling needs at least two distinct L (got only L = 5)" in err
    table = load_results(sweep)
    assert len(table) == 4 and set(table["status"]) <= {"ms", "strain_cap"}
    with pytest.raises(ParameterError, match=r"grainshear\.sweep\.load_results"):
        fit_critical(sweep)
    with pytest.raises(ParameterError, match="two distinct L"):
        fit_critical(table)


def test_fit_as_a_subprocess(points_csv, tmp_path):
    env = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "grainshear.cli",
            "fit",
            str(points_csv),
            "--json",
            "--x-max",
            "0.2",
            "--no-grid",
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert set(json.loads(proc.stdout)) >= KEYS


def test_compare_on_data_that_cannot_be_fitted_still_gives_the_verdict(tmp_path, capsys):
    """Two sizes and five Sigma: too few points for the 7-parameter fit, enough to test fixed values."""
    path = tmp_path / "few.csv"
    sig = [0.1, 0.105, 0.11, 0.115, 0.12]
    synthetic_points(seed=1, L=(10, 14), sigma=sig).drop(columns="y_true").to_csv(path, index=False)
    assert main(["fit", str(path)]) == 2
    capsys.readouterr()
    rc = main(["fit", str(path), "--json", "--compare", "sigma_c=0.11,nu=1.84,beta_over_nu=0.57"])
    assert rc == 0
    res = json.loads(capsys.readouterr().out)
    assert "no window has enough points" in res["fit_error"]
    assert res["compare"]["inside_joint_95"] is None and 0 <= res["compare"]["p_value"] <= 1


def test_a_point_table_with_an_all_censored_point_is_fitted_without_it(tmp_path, capsys):
    from grainshear.analysis import ensemble_stats

    runs = synthetic_runs(seed=6, n_runs=40, strain_cap=10.0)
    pts = ensemble_stats(runs)
    # one point whose every run was censored: y = 0, y_err = inf, as ensemble_stats writes it
    i = pts.index[-1]
    pts.loc[i, ["n_censored", "n_completed", "y", "y_err"]] = [pts.loc[i, "n"], 0, 0.0, float("inf")]
    path = tmp_path / "points.csv"
    pts.to_csv(path, index=False)
    assert main(["fit", str(path), "--json", "--no-grid", "--x-max", "0.2"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert any("every run censored dropped" in w for w in res["warnings"])


def _study_table(seed, geometry="shear", dim=2):
    """A run table as load_results gives it (status, geometry), one run of L = 5 ending below zero."""
    r = synthetic_runs(
        L=(5, 7, 10, 14),
        sigma=(0.06, 0.08, 0.09, 0.1, 0.105, 0.11, 0.115, 0.12, 0.13, 0.14, 0.16),
        n_runs=24,
        strain_cap=30.0,
        seed=seed,
    )
    value = "delta_ms" if geometry == "riverbed" else "gamma_ms"
    t = r.rename(columns={"gamma_ms": value}).assign(
        geometry=geometry,
        dim=dim,
        seed=0,
        status=lambda d: d["censored"].map({True: "strain_cap", False: "ms"}),
    )
    t.loc[t.index[0], value] = -0.004  # the plate ended behind its start: kept, as the report keeps it
    return t


def test_fit_of_a_reproduce_directory_fits_each_geometry_as_the_report_does(tmp_path, capsys):
    """`fit DIR` on a results directory (runs/<geometry>.csv.gz) fits each geometry with the report's
    defaults: the numbers are analyse_table's on the same runs (a negative gamma_ms kept by both)."""
    from grainshear.study import analyse_table
    from grainshear.sweep import SweepSpec

    (tmp_path / "runs").mkdir()
    tables = {"shear2d": _study_table(1), "riverbed": _study_table(2, "riverbed")}
    for g, t in tables.items():
        t.to_csv(tmp_path / "runs" / f"{g}.csv.gz", index=False)
    assert main(["fit", str(tmp_path), "--json", "--bootstrap", "0", "--no-grid"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert set(res) == {"shear2d", "riverbed"}
    for g, t in tables.items():
        spec = SweepSpec.from_dict(
            {"name": g, "geometry": "riverbed" if g == "riverbed" else "shear", "L": [5, 7, 10, 14],
             "sigma": sorted(set(t["sigma"])), "runs": 24, **({} if g == "riverbed" else {"dim": 2})}
        )  # fmt: skip
        a = analyse_table(spec, t, g, n_bootstrap=0)
        assert a.counts["negative"] == 1
        ours = fit_critical(a.runs, value=a.value, n_bootstrap=0, grid=False)
        for name in ("sigma_c", "nu", "beta_over_nu", "X_max", "L_min"):
            assert res[g][name] == pytest.approx(getattr(ours, name), rel=1e-9)
        assert res[g]["sigma_c"] == pytest.approx(a.fit.sigma_c, rel=1e-9)  # the report's own fit
    # the text form says which geometry each block is, and keeps the bookkeeping behind --verbose
    assert main(["fit", str(tmp_path), "--bootstrap", "0", "--no-grid", "--compare", "paper"]) == 0
    text = capsys.readouterr().out
    assert "== shear2d" in text and "== riverbed" in text and "verdict     :" in text
    assert "detail :" not in text


@pytest.mark.parametrize(
    "compare",
    [None, "sigma_c=0.11+-0.01,nu=1.84+-0.3,beta_over_nu=0.57"],
    ids=["fit", "compare"],
)
def test_the_library_function_gives_the_commands_json(points_csv, capsys, compare):
    """``grainshear.fit_source`` is what ``grainshear fit --json`` prints, to the byte."""
    import grainshear

    flags = ["--x-max", "0.2", "--no-grid", *([] if compare is None else ["--compare", compare])]
    assert main(["fit", str(points_csv), "--json", *flags]) == 0
    printed = capsys.readouterr().out
    fits = grainshear.fit_source(points_csv, compare=compare, X_max=(0.2,), grid=False)
    assert not fits.per_geometry and fits.tables[0].fit is not None
    assert json.dumps(fits.to_dict(), indent=2) + "\n" == printed
    assert (fits.tables[0].compare is None) == (compare is None)


def test_the_library_function_tests_values_on_data_it_cannot_fit(tmp_path, capsys):
    path = tmp_path / "few.csv"
    sig = [0.1, 0.105, 0.11, 0.115, 0.12]
    synthetic_points(seed=1, L=(10, 14), sigma=sig).drop(columns="y_true").to_csv(path, index=False)
    values = {"sigma_c": 0.11, "nu": 1.84, "beta_over_nu": 0.57}
    assert main(["fit", str(path), "--json", "--compare", "sigma_c=0.11,nu=1.84,beta_over_nu=0.57"]) == 0
    from grainshear import fit_source

    (t,) = fit_source(path, compare=values).tables  # a dict of values is the text's equal
    assert t.fit is None and "no window has enough points" in t.fit_error and t.agreement is None
    assert json.dumps(t.to_dict(), indent=2) + "\n" == capsys.readouterr().out
    with pytest.raises(ParameterError, match="no window has enough points"):
        fit_source(path)  # without values, a table that cannot be fitted is an error


def test_a_reproduce_directory_that_fails_in_its_second_geometry_prints_and_writes_nothing(tmp_path, capsys):
    """Every geometry is fitted before anything is printed or written: the riverbed here has too few points
    about the paper's Sigma_c to test its values, so the command exits 2 with shear2d's results unwritten."""
    (tmp_path / "runs").mkdir()
    _study_table(1).to_csv(tmp_path / "runs" / "shear2d.csv.gz", index=False)
    _study_table(2, "riverbed").query("L >= 10").to_csv(tmp_path / "runs" / "riverbed.csv.gz", index=False)
    out = tmp_path / "out"
    argv = ["fit", str(tmp_path), "--bootstrap", "0", "--no-grid", "--compare", "paper", "--out", str(out)]
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and "too few to test the values" in captured.err
    assert not out.exists() or list(out.iterdir()) == []
