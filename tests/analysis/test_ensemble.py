"""Ensemble statistics of gamma_ms: sample mean, censored exponential MLE, Kaplan-Meier, P(gamma_ms)."""

import numpy as np
import pandas as pd
import pytest

from grainshear.analysis import (
    censored_mean,
    ensemble_stats,
    exponential_fit,
    kaplan_meier,
    km_restricted_mean,
)
from grainshear.errors import ParameterError


def capped_exponentials(rng, theta, cap, shape):
    """Exponential strains with mean theta, runs beyond the cap recorded at the cap and flagged censored."""
    t = rng.exponential(theta, size=shape)
    c = t >= cap
    return np.where(c, cap, t), c


def test_without_censoring_it_is_the_papers_sample_mean_and_sem():
    rng = np.random.default_rng(1)
    t = rng.exponential(0.7, 200)
    mean, err, method = censored_mean(t)
    assert method == "sample"
    # the same arithmetic as numpy: exact up to summation order
    assert mean == pytest.approx(t.mean(), rel=1e-14)
    assert err == pytest.approx(t.std(ddof=1) / np.sqrt(t.size), rel=1e-14)
    # an all-False censored array is the same as none
    assert censored_mean(t, np.zeros(t.size, bool)) == (mean, err, "sample")


def test_censored_mle_is_unbiased_where_the_naive_means_are_not():
    rng = np.random.default_rng(2)
    # 22 % of runs censored at the cap, like a point just above Sigma_c
    theta, cap, n, R = 1.0, 1.5, 200, 1000
    t, c = capped_exponentials(rng, theta, cap, (R, n))
    est = np.array([censored_mean(a, b)[:2] for a, b in zip(t, c)])
    means, errs = est[:, 0], est[:, 1]
    se_of_average = means.std(ddof=1) / np.sqrt(R)
    # unbiased: the average of R estimates lies within 3 standard errors of the average (the MLE's own O(1/d)
    # bias, measured at 0.1 % here, is well inside that)
    assert abs(means.mean() - theta) < 3 * se_of_average
    # the stated error is right: theta within 2 stated errors in ~95 % of ensembles (94 % here; the binomial
    # sd over 1000 ensembles is 0.7 %, and a Wald interval with d ~ 155 completed runs under-covers slightly)
    assert np.mean(np.abs(means - theta) < 2 * errs) > 0.92
    # ... and it is the actual scatter of the estimates, to 10 %
    assert np.median(errs) == pytest.approx(means.std(), rel=0.10)
    # the naive mean of completed runs estimates E[g | g < cap] = 0.569 theta: biased by > 50 standard errors
    completed_only = np.array([a[~b].mean() for a, b in zip(t, c)])
    assert completed_only.mean() < theta - 50 * se_of_average
    # so is treating censored runs as completed (E[min(g, cap)] = 0.777 theta)
    assert t.mean(axis=1).mean() < theta - 50 * se_of_average


def test_every_run_censored_gives_no_finite_mean():
    mean, err, method = censored_mean([10.0, 10.0], [True, True])
    assert (mean, err, method) == (np.inf, np.inf, "exponential_mle")


def test_kaplan_meier_by_hand():
    # runs: 1 (done), 2 (censored), 2 (done), 3 (done), 4 (censored)
    t = [1.0, 2.0, 2.0, 3.0, 4.0]
    c = [False, True, False, False, True]
    times, surv, at_risk, _events = kaplan_meier(t, c)
    np.testing.assert_array_equal(times, [1, 2, 3])
    np.testing.assert_array_equal(at_risk, [5, 4, 2])  # the run censored at 2 is still at risk at 2
    np.testing.assert_allclose(surv, [0.8, 0.6, 0.3], rtol=1e-14)
    rmst, _, tau = km_restricted_mean(t, c)
    # area under S up to tau = 4: 1*1 + 0.8*1 + 0.6*1 + 0.3*1
    assert tau == 4.0
    assert rmst == pytest.approx(2.7, rel=1e-14)


def test_km_restricted_mean_without_censoring_is_the_sample_mean():
    t = np.random.default_rng(3).exponential(2.0, 300)
    rmst, err, _ = km_restricted_mean(t)
    assert rmst == pytest.approx(t.mean(), rel=1e-12)
    # Greenwood's variance uses n, the SEM n - 1: they differ by sqrt(n/(n-1)), 0.2 % here
    assert err == pytest.approx(t.std(ddof=1) / np.sqrt(t.size), rel=0.005)


def test_km_restricted_mean_matches_the_exponential_model():
    rng = np.random.default_rng(4)
    t, c = capped_exponentials(rng, 1.0, 1.5, 5000)
    rmst, err, tau = km_restricted_mean(t, c)
    assert tau == 1.5
    # E[min(g, tau)] = theta (1 - exp(-tau/theta)); within 3 of its standard errors
    assert abs(rmst - (1 - np.exp(-1.5))) < 3 * err


def test_ensemble_stats_columns_errors_and_censoring_flag():
    rng = np.random.default_rng(5)
    t1 = rng.exponential(0.5, 200)  # cap 10 never reached: sample mean
    t2, c2 = capped_exponentials(rng, 8.0, 10.0, 200)  # ~29 % censored: MLE, flagged
    runs = pd.DataFrame(
        {
            "L": [10] * 200 + [20] * 200,
            "sigma": 0.1,
            "gamma_ms": np.concatenate([t1, t2]),
            "censored": np.concatenate([np.zeros(200, bool), c2]),
        }
    )
    st = ensemble_stats(runs).set_index("L")
    assert list(st["n"]) == [200, 200]
    assert st.loc[10, "method"] == "sample" and not st.loc[10, "flag_censored"]
    assert st.loc[20, "method"] == "exponential_mle" and st.loc[20, "flag_censored"]
    assert st.loc[20, "n_censored"] == c2.sum()
    for L in (10, 20):
        m, e = st.loc[L, "mean"], st.loc[L, "mean_err"]
        # Y = 1/<g>, e_Y = e_<g> / <g>^2 (spec, Analysis)
        assert st.loc[L, "y"] == pytest.approx(1 / m, rel=1e-14)
        assert st.loc[L, "y_err"] == pytest.approx(e / m**2, rel=1e-14)
    # the model-free KM check agrees with the exponential model within 3 of its errors
    row = st.loc[20]
    assert abs(row["km_mean"] - row["exp_restricted_mean"]) < 3 * row["km_mean_err"]


def test_ensemble_stats_finds_delta_ms_and_keeps_only_runs_with_a_value():
    runs = pd.DataFrame(
        {
            "L": [20] * 6,
            "sigma": [0.4] * 6,
            "delta_ms": [1.0, 3.0, np.nan, 2.0, np.nan, np.nan],
            "status": ["ms", "ms", "failed", "ms", "prepare_cap", "pending"],
        }
    )
    st = ensemble_stats(runs)
    # failed, prepare_cap (no driven stage) and pending runs carry no value: three runs remain
    assert st.loc[0, "n"] == 3 and st.loc[0, "mean"] == pytest.approx(2.0)
    assert st.loc[0, "n_censored"] == 0
    # a run cut off at a cap is censored by its status even without a censored column
    for cap in ("strain_cap", "step_cap"):
        runs.loc[3, "status"] = cap
        assert ensemble_stats(runs).loc[0, "n_censored"] == 1
    # a table without a status column is taken as it is
    plain = runs.drop(columns="status").dropna()
    assert ensemble_stats(plain).loc[0, "n"] == 3


@pytest.mark.parametrize("status", ["done", "censored", "running"])
def test_a_status_outside_the_vocabulary_is_an_error_naming_it(status):
    runs = pd.DataFrame(
        {"L": [20, 20], "sigma": [0.4, 0.4], "delta_ms": [1.0, 2.0], "status": ["ms", status]}
    )
    with pytest.raises(ParameterError, match=f"unknown value.*'{status}'.*RunStatus"):
        ensemble_stats(runs)


def test_exponential_fit_accepts_exponentials_and_rejects_a_peaked_distribution():
    rng = np.random.default_rng(6)
    # p-values of exponential samples are uniform: p < 0.05 in 5 % of 30 samples, i.e. 1.5 on average;
    # more than 5 happens with probability 0.3 %
    pvalues = [exponential_fit(rng.exponential(1.0, 200), n_mc=200, seed=k).ks_pvalue for k in range(30)]
    assert sum(p < 0.05 for p in pvalues) <= 5
    fit = exponential_fit(rng.exponential(1.0, 200), n_mc=0)
    assert np.isnan(fit.ks_pvalue) and fit.ks_statistic > 0
    # the histogram integrates to the completed fraction (1 without censoring)
    assert np.sum(fit.density * np.diff(fit.edges)) == pytest.approx(1.0, rel=1e-12)
    # a distribution peaked at gamma > 0 (as for large L below Sigma_c, Fig. 2a) is rejected every time
    for k in range(5):
        assert exponential_fit(rng.gamma(3.0, 1 / 3, 200), n_mc=200, seed=k).ks_pvalue < 0.01


def test_exponential_fit_with_censoring():
    rng = np.random.default_rng(7)
    t, c = capped_exponentials(rng, 1.0, 1.5, 400)
    fit = exponential_fit(t, c, n_mc=300)
    assert fit.method == "exponential_mle" and fit.n_censored == c.sum()
    # one fixed sample (p = 0.99 here): exponential data censored at the cap are not rejected
    assert fit.ks_pvalue > 0.05
    # the histogram of completed runs integrates to the completed fraction
    assert np.sum(fit.density * np.diff(fit.edges)) == pytest.approx(np.mean(~c), rel=1e-12)


@pytest.mark.parametrize(
    ("runs", "match"),
    [
        (pd.DataFrame({"sigma": [0.1], "gamma_ms": [1.0]}), "'L'"),
        (pd.DataFrame({"L": [10], "sigma": [0.1], "phi": [1.0]}), "gamma_ms"),
        (
            pd.DataFrame({"L": [10, 10], "sigma": [0.1, 0.1], "gamma_ms": [1.0, np.nan]}),
            "'gamma_ms' has 1 NaN",
        ),
        (pd.DataFrame({"L": [10], "sigma": [0.1], "gamma_ms": [1.0], "censored": ["maybe"]}), "boolean"),
        (pd.DataFrame({"L": [0], "sigma": [0.1], "gamma_ms": [1.0]}), "positive integer"),
    ],
    ids=["missing L", "no observable", "NaN", "censored not bool", "L = 0"],
)
def test_bad_run_tables_name_the_problem(runs, match):
    with pytest.raises(ParameterError, match=match):
        ensemble_stats(runs)


def test_a_negative_strain_is_kept_in_the_mean():
    """gamma_ms is the plate's signed displacement over its height: a run that ends behind its start counts."""
    runs = pd.DataFrame({"L": [10, 10, 10], "sigma": [0.1] * 3, "gamma_ms": [1.0, -0.5, 0.5]})
    p = ensemble_stats(runs).iloc[0]
    assert p["mean"] == pytest.approx(1.0 / 3) and p["y"] == pytest.approx(3.0) and p["n"] == 3


def test_bad_arrays_name_the_problem():
    with pytest.raises(ParameterError, match="one flag per run"):
        censored_mean([1.0, 2.0], [True])
    with pytest.raises(ParameterError, match="finite"):
        censored_mean([1.0, np.nan])
    with pytest.raises(ParameterError, match="n_mc"):
        exponential_fit([1.0, 2.0], n_mc=-1)
    with pytest.raises(ParameterError, match="value column 'gamma'"):
        ensemble_stats(pd.DataFrame({"L": [10], "sigma": [0.1], "gamma_ms": [1.0]}), value="gamma")
