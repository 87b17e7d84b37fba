"""An end of the reported 95 % interval that lies on the search box is open, whatever gave it (issue 29, point
5): the union of the profile and the bootstrap once ended at nu's box (4) with a bootstrap percentile of refits
stopped at the bound, was called measured, and the report read "agrees" off it."""

from pathlib import Path

import pandas as pd
import pytest

from grainshear.analysis import agreement, fit_critical, realistic_runs
from grainshear.analysis.agreement import NOT_A_MEASUREMENT

PAPER = {"sigma_c": (0.11, 0.01), "nu": (1.84, 0.3), "beta_over_nu": (0.57, 0.06)}
NAMES = ("sigma_c", "nu", "beta_over_nu")


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_an_end_on_the_box_is_open_and_not_a_measurement(seed):
    # sizes far below the correlation length: nu's interval runs into its box
    runs = realistic_runs(L=(3, 4, 5), n_runs=16, seed=seed, n_non_exponential=0)
    fit = fit_critical(runs, n_bootstrap=40, grid=False, collapse_check=False)
    on_box = 0
    for i, n in enumerate(NAMES):
        lo, hi = fit.ci95[n]
        b_lo, b_hi = fit.bounds[i]
        tol = 1e-6 * (b_hi - b_lo)
        opened = fit.open_intervals.get(n, [False, False])
        if lo is None or lo <= b_lo + tol:
            assert opened[0], (n, lo, b_lo)
            on_box += 1
        if hi is None or hi >= b_hi - tol:
            assert opened[1], (n, hi, b_hi)
            on_box += 1
        # the agreement reads the side facing the published value: on the box, it is not a measurement
        row = agreement(fit, PAPER).parameters[n]
        facing_open = opened[0] if PAPER[n][0] < getattr(fit, n) else opened[1]
        assert (row["verdict"] == NOT_A_MEASUREMENT) == bool(facing_open)
    assert on_box >= 1  # the design does reach the box (so the test can fail)


def test_the_smoke_studys_bootstrap_end_on_the_box_is_open():
    """The 3D smoke study's runs: with 40 resamplings the bootstrap's 95 % percentile of nu is the box's 4
    (refits stopped there) while the profile's is 1.73; their union ends on the box, so it is open there and
    the paper's nu (above ours) is not compared with it."""
    runs = pd.read_csv(Path(__file__).parents[1] / "data" / "smoke3d_runs.csv")
    fit = fit_critical(runs, n_bootstrap=40, grid=False, collapse_check=False)
    assert fit.ci95["nu"][1] == pytest.approx(fit.bounds[1][1], abs=1e-6)
    assert fit.open_intervals["nu"] == [True, True]
    assert agreement(fit, PAPER).parameters["nu"]["verdict"] == NOT_A_MEASUREMENT
