"""The reliability rules about the data (issue 29): too few runs per point, estimates that drift with L_min,
nu not bounded at 68 %.

The threshold of the first rule is stated as a property of exponential runs, checked here; the rules
themselves on fits whose data break exactly one of them.
"""

import numpy as np
import pandas as pd

from grainshear.analysis import fit_critical
from grainshear.analysis.calibration import CASES, draw
from grainshear.analysis.checks import MAX_DRIFT_Z, MAX_RELATIVE_ERROR, lmin_drift
from grainshear.analysis.synthetic import synthetic_points

FAST = {"n_bootstrap": 0, "collapse_check": False, "grid": False}


def _residual_variance(n: int, draws: int = 20000) -> tuple[float, float]:
    """The fit's standardised residual of ln Y for the sample mean of n exponential runs (true mean 1):
    its variance and its two-sided 5 % tail, with the error estimated from the runs, as the fit does."""
    x = np.random.default_rng(n).exponential(1.0, (draws, n))
    m, sd = x.mean(axis=1), x.std(axis=1, ddof=1)
    z = np.log(m) / (sd / m / np.sqrt(n))
    return float(np.mean(z**2)), float(np.mean(np.abs(z) > 1.959963984540054))


def test_the_runs_per_point_threshold_is_where_the_residuals_stop_being_standard_normal():
    assert np.isclose(MAX_RELATIVE_ERROR, 1 / np.sqrt(20))
    var8, tail8 = _residual_variance(8)
    var20, tail20 = _residual_variance(20)
    var50, _ = _residual_variance(50)
    assert var8 > 1.5 and tail8 > 0.1  # 8 runs: the chi^2 is 70 % too large, the 5 % tail twice as heavy
    assert 1.1 < var20 < 1.3 and tail20 < 0.09  # 20 runs: within a quarter of a chi^2
    assert var50 < var20


def test_too_few_runs_per_point_is_not_reliable_and_says_how_many_to_measure():
    noisy = synthetic_points(n_runs=8, seed=4)
    r = fit_critical(noisy, **FAST)
    assert not r.reliable and r.fallback is None  # a clean fit, and yet
    assert "measure at least 20 runs per point" in r.reliability, r.reliability
    # the same design with 200 runs per point passes that rule
    r = fit_critical(synthetic_points(n_runs=200, seed=4), **FAST)
    assert "too noisy" not in r.reliability


def test_nu_not_bounded_at_68_percent_is_not_reliable():
    # the calibration's small_L design (L = 3-5, Sigma within +-0.01 of Sigma_c): a clean fit in the paper's
    # windows, chi2/n <= 2, 200 runs per point, but the sizes' curves barely fan out and nu is not bounded
    r = fit_critical(draw(CASES["small_L"], 101), **FAST)
    assert r.fallback is None and r.chi2_per_dof <= 2
    assert not r.reliable and "nu is not measured" in r.reliability, r.reliability
    lo, hi = r.ci68["nu"]
    assert lo <= r.bounds[1][0] + 1e-9 or hi >= r.bounds[1][1] - 1e-9
    assert "larger sizes (now L = 3-5)" in r.reliability  # Sigma_c's 95 % interval spans the whole grid
    # the paper's design, 200 runs per point: nu bounded, reliable
    r = fit_critical(synthetic_points(seed=1), **FAST)
    assert r.reliable, r.reliability


def _drift_table(rows):
    cols = {"L_min": [], "status": []}
    for n in ("sigma_c", "nu", "beta_over_nu"):
        cols[n], cols[f"{n}_err"] = [], []
    for L_min, status, bn, bn_err in rows:
        cols["L_min"].append(L_min)
        cols["status"].append(status)
        for n, v, e in (("sigma_c", 0.11, 0.005), ("nu", 1.8, 0.2), ("beta_over_nu", bn, bn_err)):
            cols[n].append(v)
            cols[f"{n}_err"].append(e)
    return pd.DataFrame(cols)


def test_the_l_min_drift_is_the_largest_move_in_combined_standard_deviations():
    t = _drift_table(
        [(10, "ok", 0.80, 0.03), (14, "ok", 0.70, 0.04), (20, "ok", 0.62, 0.06), (28, "fail", 0, 1)]
    )
    name, z, L0, v0, L1, v1 = lmin_drift(t, 10, sizes=[10, 14, 20, 28, 40])
    assert (name, L0, L1) == ("beta_over_nu", 10, 20) and (v0, v1) == (0.80, 0.62)
    assert np.isclose(z, (0.62 - 0.80) / np.hypot(0.03, 0.06))  # -2.68: beyond MAX_DRIFT_Z
    assert abs(z) > MAX_DRIFT_Z
    # a window that keeps fewer than three sizes does not count, nor one that is not clean
    name, z, *_, L1, _ = lmin_drift(t, 10, sizes=[10, 14, 20, 28])
    assert L1 == 14 and np.isclose(z, -0.10 / 0.05)
    assert lmin_drift(t, 28) is None and lmin_drift(t, 40) is None


def test_a_fit_whose_estimates_drift_with_l_min_is_not_reliable_and_says_so():
    # Y (1 + 2/L) over L = 5-80 (the calibration's wide_corr case): the uncorrected fit drifts with L_min in
    # about half of the draws; every draw whose drift exceeds the threshold is not reliable, and where no
    # earlier rule speaks first the sentence is the drift's, with what to do
    case = CASES["wide_corr"]
    said = 0
    for seed in range(4, 8):
        f = fit_critical(draw(case, 7000 + seed), **FAST)
        kept = bool(f.correction and f.correction.get("decision", {}).get("kept"))
        w = f.windows
        m = lmin_drift(w[np.isclose(w["X_max"], f.X_max)], f.L_min, case.L)
        if not kept and m is not None and abs(m[1]) > MAX_DRIFT_Z:
            assert not f.reliable, f.reliability
            if "drift with L_min" in f.reliability:
                assert "--l-min" in f.reliability and "--correction always" in f.reliability
                said += 1
    assert said >= 1
