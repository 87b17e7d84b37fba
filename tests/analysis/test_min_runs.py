"""A point of too few runs does not enter the fit nor count as a size (issue 29, found on the large study: three
runs at L = 40 turned its verdict): the same fit as without those points, and the CLI's --min-runs."""

import numpy as np
import pandas as pd
import pytest

from grainshear.analysis import FitOptions, fit_critical, fit_input, realistic_runs, select_points
from grainshear.analysis.selection import DEFAULT_MIN_RUNS
from grainshear.cli import main
from grainshear.errors import ParameterError

FAST = {"n_bootstrap": 0, "grid": False, "collapse_check": False}
SIGMA = np.round(np.arange(0.09, 0.13 + 1e-9, 0.005), 4)


def _study(seed=0, few=2):
    """L = 10, 14, 20 with 60 runs a point, and a size L = 40 of ``few`` runs at five Sigma."""
    main_runs = realistic_runs(L=(10, 14, 20), sigma=SIGMA, n_runs=60, seed=seed, n_non_exponential=0)
    extra = realistic_runs(L=(40,), sigma=SIGMA[2:7], n_runs=few, seed=seed + 1000, n_non_exponential=0)
    return main_runs, pd.concat([main_runs, extra], ignore_index=True)


def test_the_default_is_the_planners_fewest_runs_and_is_checked():
    from grainshear.study.planner.search import DEFAULT_FAMILY

    assert DEFAULT_MIN_RUNS == 8 == DEFAULT_FAMILY["runs_min"]
    assert FitOptions().min_runs == 8
    for bad in (0, -3, 2.5, True, "8"):
        with pytest.raises(ParameterError, match="min_runs must be an integer >= 1"):
            FitOptions(min_runs=bad)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_size_of_two_run_points_is_left_out_and_changes_nothing(seed):
    clean, with_few = _study(seed)
    inp = fit_input(with_few, FitOptions(**FAST))
    assert 40 not in set(inp.kept["L"])
    gone = [e for e in inp.excluded if e["reason"] == "too_few_runs"]
    assert {(e["L"], e["sigma"]) for e in gone} == {(40, float(s)) for s in SIGMA[2:7]}
    assert all("2 run(s), fewer than 8" in e["detail"] for e in gone)
    assert any("too_few_runs" in w for w in inp.warnings)
    a = fit_critical(with_few, **FAST)
    b = fit_critical(clean, **FAST)
    for k in ("sigma_c", "nu", "beta_over_nu", "chi2_per_dof"):
        assert getattr(a, k) == getattr(b, k)
    assert (a.X_max, a.L_min) == (b.X_max, b.L_min)
    # asked for, the few-run size enters the fit as a size of its own
    inp_all = fit_input(with_few, FitOptions(min_runs=None, **FAST))
    assert 40 in set(inp_all.kept["L"])


def test_points_tables_are_tested_by_their_n_column():
    pts = pd.DataFrame({"sigma": [0.1, 0.1, 0.12], "L": [10, 20, 10], "n": [40, 3, 8]})
    keep, excluded = select_points(pts, None, ks_alpha=None, censored_share=None)
    assert keep.tolist() == [True, False, True]
    assert excluded[0]["reason"] == "too_few_runs" and excluded[0]["L"] == 20
    keep, _ = select_points(pts, None, ks_alpha=None, censored_share=None, min_runs=None)
    assert keep.all()


def test_the_cli_takes_min_runs_and_refuses_a_bad_one(tmp_path, capsys):
    _, with_few = _study(0)
    path = tmp_path / "runs.csv"
    with_few.to_csv(path, index=False)
    assert main(["fit", str(path), "--bootstrap", "0", "--no-grid", "--min-runs", "0"]) == 2
    err = capsys.readouterr().err
    assert "min_runs must be an integer >= 1" in err
    assert main(["fit", str(path), "--bootstrap", "0", "--no-grid", "--json"]) == 0
    import json

    d = json.loads(capsys.readouterr().out)
    reasons = {e["reason"] for e in d["points_excluded"]}
    assert "too_few_runs" in reasons
