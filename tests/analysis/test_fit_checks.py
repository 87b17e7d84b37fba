"""Fits that do not lie (issue 13): point selection, start values, reported bounds and fallbacks, intervals that
cover on repeated synthetic studies, the L_min drift, the correction to scaling, the collapse cross-check."""

import numpy as np
import pandas as pd
import pytest

from grainshear.analysis import (
    fit_critical,
    load_points,
    realistic_runs,
    select_points,
    synthetic_points,
    synthetic_runs,
)
from grainshear.analysis.intervals import bootstrap_intervals, chi2_threshold
from grainshear.analysis.synthetic import PAPER_2D
from grainshear.errors import ParameterError

SC, NU, BN = PAPER_2D["sigma_c"], PAPER_2D["nu"], PAPER_2D["beta_over_nu"]
TRUTH = {"sigma_c": SC, "nu": NU, "beta_over_nu": BN}
FAST = {"grid": False, "collapse_check": False}


def _point(rng, sigma, L, n, shape, cap_quantile):
    """n runs of mean 0.05, Gamma(shape) (shape 1: exponential), censored at a cap at that quantile (None: no
    cap)."""
    g = rng.gamma(shape, 0.05 / shape, size=n)
    c = np.zeros(n, dtype=bool)
    if cap_quantile is not None:
        cap = float(np.quantile(rng.gamma(shape, 0.05 / shape, size=20_000), cap_quantile))
        c = g >= cap
        g = np.where(c, cap, g)
    return pd.DataFrame({"L": L, "sigma": sigma, "gamma_ms": g, "censored": c})


def test_only_a_mean_that_leans_on_the_exponential_is_tested_for_its_shape():
    """20 draws of four kinds of point, 300 runs each: over-dispersed (Gamma shape 0.35, SD/mean 1.7) or
    exponential, uncensored or censored at the 88th percentile of their own law (12 % censored, enough to
    move the exponential MLE from the Kaplan-Meier mean by more than its error). An uncensored point's mean
    is the sample mean, model-free: never left out for its shape. A censored over-dispersed point is left
    out in every draw; a censored exponential one at about the test's 1 % (at most 2 of 20 here: binomial
    P = 0.017)."""
    flagged = {"over_free": 0, "exp_free": 0, "over_cens": 0, "exp_cens": 0}
    kinds = {
        "over_free": (0.35, None),
        "exp_free": (1.0, None),
        "over_cens": (0.35, 0.88),
        "exp_cens": (1.0, 0.88),
    }
    for draw in range(20):
        rng = np.random.default_rng(draw)
        runs = pd.concat(
            [
                _point(rng, 0.1 + 0.01 * k, 10 + 4 * (k % 2), 300, *kinds[name])
                for k, name in enumerate(kinds)
            ],
            ignore_index=True,
        )
        pts, clean, _ = load_points(runs)
        keep, excluded = select_points(pts, clean, censored_share=None, seed=draw)
        for e in excluded:
            assert e["reason"] == "non_exponential"
            flagged[list(kinds)[round((e["sigma"] - 0.1) / 0.01)]] += 1
        assert keep.sum() == len(pts) - len(excluded)
    assert flagged["over_free"] == 0 and flagged["exp_free"] == 0
    assert flagged["over_cens"] == 20
    assert flagged["exp_cens"] <= 2


def test_censoring_dominated_points_are_left_out_and_listed():
    runs = realistic_runs(seed=1, n_runs=200, n_non_exponential=4, shape=0.35, correction_b=0.0)
    pts, clean, _ = load_points(runs)
    keep, excluded = select_points(pts, clean)
    dominated = [e for e in excluded if e["reason"] == "censored_dominated"]
    for e in dominated:
        grp = clean[(clean["sigma"] == e["sigma"]) & (clean["L"] == e["L"])]
        assert grp.loc[grp["censored"], "value"].sum() > 0.5 * grp["value"].sum()
    for e in excluded:  # a point left out for its shape has censored runs: its mean leans on the model
        grp = clean[(clean["sigma"] == e["sigma"]) & (clean["L"] == e["L"])]
        assert grp["censored"].any()
    assert keep.sum() == len(pts) - len(excluded)


def test_one_run_at_the_cap_among_twenty_dominates_the_mean_and_is_flagged():
    # the point (Sigma = 0.13, L = 14): 19 runs of mean 0.089 and one censored at gamma = 3
    rng = np.random.default_rng(0)
    t = np.concatenate((rng.exponential(0.089, 19), [3.0]))
    runs = pd.DataFrame({"L": 14, "sigma": 0.13, "gamma_ms": t, "censored": [False] * 19 + [True]})
    more = synthetic_runs(L=(7, 10), sigma=(0.1, 0.12), n_runs=20, seed=1)
    pts, clean, _ = load_points(pd.concat([runs, more], ignore_index=True))
    _keep, excluded = select_points(pts, clean)
    assert [(e["sigma"], e["L"], e["reason"]) for e in excluded] == [(0.13, 14, "censored_dominated")]
    # the same rule from a point table alone (n_censored, n_completed, mean and km_tau = the cap)
    _, excluded2 = select_points(pts, None)
    assert [(e["sigma"], e["L"]) for e in excluded2] == [(0.13, 14)]


def test_the_fit_states_its_selection_and_can_keep_every_point():
    runs = realistic_runs(seed=3, n_runs=120, n_non_exponential=3)
    r = fit_critical(runs, **FAST)
    assert r.points_excluded and "KS test" in r.selection_rule
    assert set(r.points.loc[r.points["excluded"] != "", "excluded"]) <= {
        "non_exponential",
        "censored_dominated",
    }
    assert not r.points.loc[r.points["excluded"] != "", "in_window"].any()
    d = r.to_dict()
    assert {"sigma", "L", "reason"} <= set(d["points_excluded"][0])
    every = fit_critical(runs, select=False, **FAST)
    assert every.points_excluded == () and every.selection_rule == "every point is used"


def test_start_values_are_inside_the_box_and_named():
    for seed in range(3):
        r = fit_critical(synthetic_points(seed=seed, n_runs=100), **FAST)
        cands = r.start["candidates"]
        assert {c["method"] for c in cands} >= {"collapse", "box_centre"}
        for c in cands:
            for k, (lo, hi) in zip(("sigma_c", "nu", "beta_over_nu"), r.bounds):
                assert lo < c[k] < hi, (c, k)
        assert r.start["method"] in {c["method"] for c in cands}


def test_a_fit_outside_the_paper_windows_is_a_stated_fallback_or_a_failure_naming_the_data():
    # Sigma = 0.04, 0.06, ..., 0.2 at four sizes: X < 0.2 about 0.11 holds 2 x 4 points, X < 0.3 4 x 4
    sig = np.round(np.arange(0.04, 0.201, 0.02), 3)
    pts = synthetic_points(L=(7, 10, 14, 20), sigma=sig, n_runs=200, seed=2)
    r = fit_critical(pts, **FAST)
    assert r.X_max > 0.2 and r.fallback is not None and not r.reliable
    assert "measure at least" in r.fallback and any(w.startswith("fallback") for w in r.warnings)
    with pytest.raises(ParameterError, match=r"strict: .*measure at least"):
        fit_critical(pts, strict=True, **FAST)


def test_bootstrap_percentiles_count_failed_refits_beyond_both_ends():
    rng = np.random.default_rng(0)
    good = rng.normal(0.0, 1.0, size=(1000, 3))
    iv = bootstrap_intervals(good, 1000)["95"]["sigma_c"]
    assert iv.low == pytest.approx(-1.96, abs=0.2) and iv.high == pytest.approx(1.96, abs=0.2)
    # 3 % failures: more than the 2.5 % tail on each side, so neither end is bounded
    failed = good.copy()
    failed[:30] = np.nan
    iv = bootstrap_intervals(failed, 1000)["95"]["nu"]
    assert iv.low is None and iv.high is None
    # 1 % failures widen each end to the 1.5 % / 98.5 % quantile of the rest
    some = good.copy()
    some[:10] = np.nan
    iv = bootstrap_intervals(some, 1000)["95"]["beta_over_nu"]
    v = np.sort(good[10:, 2])
    assert iv.low == v[25 - 10 - 1] and iv.high == v[975 - 1]


def test_profile_intervals_match_lm_where_chi2_is_quadratic():
    """Exact cubic data with 2 % errors: chi^2 is nearly quadratic, so the 68 % profile half-width equals the
    LM standard deviation and the 95 % one is 1.96 of it (the plain profile, ``correction="test"``: the
    default's also counts a possible correction, which LM's covariance of the fit without one does not)."""
    S, L = np.meshgrid(
        np.round(np.arange(0.08, 0.145, 0.005), 4), np.array([7.0, 10, 14, 20, 28]), indexing="ij"
    )
    S, L = S.ravel(), L.ravel()
    u = (S - SC) * L ** (1 / NU)
    y = L ** (-BN) * np.exp(np.polynomial.polynomial.polyval(u, (1.0, -9.0, 2.0, 20.0)))
    pts = pd.DataFrame({"L": L, "sigma": S, "y": y, "y_err": 0.02 * y})
    r = fit_critical(pts, X_max=(0.2,), correction="test", **FAST)
    for k in ("sigma_c", "nu", "beta_over_nu"):
        lo, hi = r.ci68[k]
        assert 0.5 * (hi - lo) == pytest.approx(r.lm_err[k], rel=0.1)
        lo95, hi95 = r.ci95[k]
        assert 0.5 * (hi95 - lo95) == pytest.approx(1.96 * r.lm_err[k], rel=0.15)
    assert chi2_threshold(0.95) == pytest.approx(3.841, abs=1e-3)


def test_lmin_drift_correction_and_collapse_check_are_reported():
    pts = synthetic_points(seed=4, n_runs=200)
    r = fit_critical(pts, omega=1.0, grid=False)
    drift = r.lmin_drift
    assert list(drift["L_min"]) == sorted(drift["L_min"]) and r.L_min in set(drift["L_min"])
    assert {"sigma_c", "sigma_c_err", "nu", "beta_over_nu", "chi2_per_dof", "n_points"} <= set(drift.columns)
    assert (drift["status"] == "ok").sum() >= 2
    c = r.correction
    assert c["omega"] == 1.0 and not c["omega_fitted"] and np.isfinite(c["b"])
    # the data have no correction: b is consistent with 0 and the critical values barely move
    assert abs(c["b"]) < 3 * c["b_err"] + 0.5
    hh = r.collapse_check
    # the model-light collapse agrees with the truth within a few of the LM errors
    assert abs(hh["sigma_c"] - SC) < 4 * r.lm_err["sigma_c"] + 0.005
    assert hh["S_min"] < 2.0
    d = r.to_dict()
    assert {
        "lmin_drift",
        "correction",
        "collapse_check",
        "sigma_c_ci95",
        "nu_ci95",
        "beta_over_nu_ci95",
    } <= set(d)
    with pytest.raises(ParameterError, match="omega"):
        fit_critical(pts, omega=-1, **FAST)


@pytest.mark.slow
def test_95_percent_intervals_cover_the_truth_on_realistic_synthetic_studies():
    """40 synthetic 2D studies with censoring (cap 10), 3 over-dispersed points each and a weak 1/L correction
    (b = 0.3), runs per point falling with L: the reported 95 % intervals contain the truth in >= 90 % of the
    draws and are not grossly over-wide (pooled coverage <= 99 %, mean width < 2.5 x the spread of the
    estimates' central 95 %)."""
    hits = {k: [] for k in TRUTH}
    widths = {k: [] for k in TRUTH}
    est = {k: [] for k in TRUTH}
    for seed in range(40):
        runs = realistic_runs(seed=1000 + seed, n_runs=(80, 60, 50, 40))
        r = fit_critical(runs, n_bootstrap=50, seed=seed, **FAST)
        for k, v in TRUTH.items():
            lo, hi = r.ci95[k]
            hits[k].append((lo is None or lo <= v) and (hi is None or v <= hi))
            widths[k].append(np.inf if lo is None or hi is None else hi - lo)
            est[k].append(getattr(r, k))
    cover = {k: float(np.mean(h)) for k, h in hits.items()}
    pooled = float(np.mean([x for h in hits.values() for x in h]))
    print("coverage", cover, "pooled", pooled, "mean width", {k: np.mean(w) for k, w in widths.items()})
    assert min(cover.values()) >= 0.85 and pooled >= 0.90, cover
    assert pooled <= 0.99, cover
    for k in ("sigma_c", "beta_over_nu"):
        spread = np.subtract(*np.percentile(est[k], [97.5, 2.5]))
        assert np.mean(widths[k]) < 2.5 * spread, (k, np.mean(widths[k]), spread)


def test_the_fast_path_keeps_the_values_and_says_it_has_no_intervals():
    pts = synthetic_points(seed=6, n_runs=200)
    full = fit_critical(pts, **FAST)
    fast = fit_critical(pts, intervals=False, **FAST)
    assert fast.sigma_c == full.sigma_c and fast.nu == full.nu
    assert fast.ci95 == {"sigma_c": None, "nu": None, "beta_over_nu": None} and fast.interval_method == "none"
    assert fast.to_dict()["sigma_c_ci95"] is None
