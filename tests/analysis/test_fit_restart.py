"""The grid search's lower minimum (issue 29, point 1: the flag is about the data, not the fit's bookkeeping).

The grid holds the primary window's points fixed while it moves Sigma_c; LM re-selects the window at its own
Sigma_c. :func:`restart_from_grid` fits every window again from the grid's minimum: a lower fit there replaces
the first one; a return to the first fit moves the grid's finding to the details.
"""

import dataclasses

import numpy as np

from grainshear.analysis import (
    FitOptions,
    choose_window,
    fit_critical,
    fit_input,
    interval_estimates,
    restart_from_grid,
    run_checks,
    scan_windows,
    synthetic_points,
)
from grainshear.analysis.calibration import CASES, draw

OPTS = FitOptions(n_bootstrap=0, collapse_check=False)


def _steps(table, starts=None):
    inp = fit_input(table, OPTS)
    scan = scan_windows(inp, OPTS, starts=starts)
    choice = choose_window(inp, scan, OPTS)
    ivs = interval_estimates(inp, choice, OPTS)
    return inp, scan, choice, ivs, run_checks(inp, scan, choice, ivs, OPTS)


def test_a_grid_minimum_on_fixed_points_that_is_no_fit_goes_to_the_details():
    """A draw of the paper's 2D design (the calibration's paper2d, seed 7043) whose grid search, on the
    primary window's points held fixed, finds chi2/n 0.61 at Sigma_c 0.1075, below LM's 0.84 at 0.093: LM
    started there returns to its fit, so the fit stands and neither the warnings nor the flag carry it."""
    inp, scan, choice, ivs, chk = _steps(draw(CASES["paper2d"], 7043))
    assert chk.grid_disagrees and any(w.startswith("grid search found") for w in chk.warnings)
    _, choice2, ivs2, chk2 = restart_from_grid(inp, scan, choice, ivs, chk, OPTS)
    assert choice2 is choice and ivs2 is ivs
    assert not chk2.grid_disagrees and chk2.grid_not_a_fit
    assert not any(w.startswith("grid search found") for w in chk2.warnings)
    assert any("is not a fit of its own window" in d for d in chk2.details)
    fit = fit_critical(draw(CASES["paper2d"], 7043), OPTS)
    assert fit.sigma_c == choice.values["sigma_c"] and fit.nu == choice.values["nu"]
    assert "grid search found a lower chi2" not in fit.reliability
    assert not any(w.startswith("grid search found") for w in fit.warnings)


def test_a_real_local_minimum_is_left_for_the_grid_minimum():
    """LM started far off (Sigma_c 0.13, nu 3.5) on a synthetic paper-like table ends at chi2/n 1.24; told
    by the grid that the paper-like start's minimum is lower, every window is fitted again from there, and
    the lower fit replaces the first one (said in the details)."""
    pts = synthetic_points(seed=1, n_runs=200)
    inp, scan, choice, ivs, chk = _steps(pts, starts=[("far", np.array([0.13, 3.5, 1.8]))])
    best = _steps(pts)[2]
    assert best.chi2_per_dof < choice.chi2_per_dof - 0.05
    x = best.primary.lm.x
    told = dataclasses.replace(
        chk,
        grid_disagrees=True,
        grid=dataclasses.replace(chk.grid, sigma_c=float(x[0]), nu=float(x[1]), beta_over_nu=float(x[2])),
    )
    _, choice2, _, chk2 = restart_from_grid(inp, scan, choice, ivs, told, OPTS)
    assert choice2.chi2_per_dof < choice.chi2_per_dof - 0.05
    assert np.allclose(choice2.primary.lm.x[:3], x[:3], rtol=1e-3)
    assert any(d.startswith("LM had stopped in a local minimum") for d in chk2.details)


def test_start_values_given_by_hand_are_never_replaced():
    inp, scan, choice, ivs, chk = _steps(draw(CASES["paper2d"], 7043))
    o = OPTS.replace(initial=(0.093, 1.23, 0.12))
    assert restart_from_grid(inp, scan, choice, ivs, chk, o)[3] is chk
