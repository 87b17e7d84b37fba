"""A few draws of the calibration's cases kept honest (issue 29; the full rates: benchmarks/fit_calibration.py).

Coverage over several draws, never one seed: with 95 % intervals, 4 draws x 3 parameters miss the truth more
than twice with probability 2 %; a design that sees Sigma_c is reliable in most draws; the designs that cannot
(the Sigma grid entirely above Sigma_c, sizes far below the correlation length, 8 runs per point) are not
reliable, and the sentence names the data that would fix it; without a correction the likelihood-ratio test
keeps it rarely (5 % per draw), with b = 2 it covers the truth as well.
"""

import numpy as np
import pytest

from grainshear.analysis import FitOptions, fit_critical
from grainshear.analysis.calibration import CASES, draw, score

OPTIONS = FitOptions(n_bootstrap=0, collapse_check=False, grid=False)
NAMES = ("sigma_c", "nu", "beta_over_nu")


def _scores(name, n, first=0):
    case = CASES[name]
    return [score(fit_critical(draw(case, 100 + first + s), OPTIONS), case, s) for s in range(n)]


def _covered(rows):
    return sum(r[f"{n}_covered"] for r in rows for n in NAMES)


def test_a_design_that_sees_sigma_c_covers_the_truth_and_is_reliable_with_few_warnings():
    rows = _scores("paper2d", 4)
    assert _covered(rows) >= 10, rows  # of 12
    assert sum(r["reliable"] for r in rows) >= 3, rows
    assert np.median([r["n_warnings"] for r in rows]) <= 1
    assert sum(r["correction_kept"] for r in rows) <= 1
    # the one rule at the paper's values: "not consistent" at most once in 4 (its size is 5 %)
    assert sum(r["verdict_scattered_published"] == "not consistent" for r in rows) <= 1


def test_a_correction_in_the_data_still_covers_the_truth():
    rows = _scores("paper2d_corr", 4)
    assert _covered(rows) >= 10, rows


@pytest.mark.parametrize(
    ("name", "n", "fix"),
    [
        ("one_side", 3, ("Sigma values", "add")),  # the grid entirely above Sigma_c
        ("small_L", 2, ("larger sizes", "Sigma values")),  # L = 3-5: sizes far below the correlation length
        ("few_runs", 2, ("runs per point", "Sigma values")),  # 8 runs per point
    ],
)
def test_a_design_that_cannot_see_sigma_c_is_not_reliable_and_names_the_data(name, n, fix):
    """Every draw of a design that cannot see Sigma_c is flagged (the flag's miss rate, measured by
    benchmarks/fit_calibration.py, is 0-8 % on these cases), and its sentence says which data would fix it."""
    case = CASES[name]
    fits = [fit_critical(draw(case, 100 + s), OPTIONS) for s in range(n)]
    assert not any(f.reliable for f in fits), [f.reliability for f in fits]
    for f in fits:
        assert not f.reliable and any(w in f.reliability for w in fix), f.reliability


@pytest.mark.parametrize("name", ["other_truth", "medium"])
def test_other_truths_and_designs_cover(name):
    rows = _scores(name, 3)
    assert _covered(rows) >= 7, rows  # of 9: more than two misses has probability 0.8 %


def test_the_prior_on_the_correction_constrains_its_amplitude_and_covers_with_a_correction_in_the_data():
    """correction="prior": the corrected fit with b ~ N(0, 2^2) gives the values. A vanishing prior width
    gives back the fit without a correction; a very wide one the free corrected fit. Over the wide_corr draws
    (L = 5-80, Y (1 + 2/L)), where the likelihood-ratio test's fit misses the truth in most draws, its
    intervals cover in most."""
    from grainshear.analysis import synthetic_points
    from grainshear.analysis.correction import fit_with_correction
    from grainshear.analysis.window_fit import FitData, lm_fit

    pts = synthetic_points(seed=5, n_runs=200)
    fit = fit_critical(pts, FitOptions(n_bootstrap=0, collapse_check=False, grid=False, correction="never"))
    d = FitData.from_points(pts.reset_index(drop=True))
    mask = np.abs(d.sigma - fit.sigma_c) < 0.2 * fit.sigma_c
    bounds = ((0.05, 0.2), (0.5, 4.0), (-1.0, 3.0))
    lm = lm_fit(d, mask, np.array([fit.sigma_c, fit.nu, fit.beta_over_nu]), None, bounds)
    assert lm.ok
    best = lm.x  # the fit without a correction on these points
    free = fit_with_correction(d, mask, best, 1.0, bounds)
    tight = fit_with_correction(d, mask, best, 1.0, bounds, b_prior=1e-8)
    wide = fit_with_correction(d, mask, best, 1.0, bounds, b_prior=1e8)
    assert abs(tight["b"]) < 1e-6 and tight["b_prior"] == 1e-8 and tight["dof"] == free["dof"] + 1
    for n in NAMES:
        assert tight[n] == pytest.approx(best[NAMES.index(n)], abs=3e-3 * max(1, abs(best[NAMES.index(n)])))
        assert wide[n] == pytest.approx(free[n], rel=1e-3, abs=1e-5)
    case, o = CASES["wide_corr"], OPTIONS.replace(correction="prior")
    rows = [score(fit_critical(draw(case, 300 + s), o), case, s) for s in range(4)]
    assert all(r["correction_kept"] for r in rows)
    assert _covered(rows) >= 9, rows  # of 12; without the prior about 5 (coverage 0.29 / 0.73 / 0.20)
