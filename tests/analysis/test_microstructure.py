"""Ensemble means and the fits of Figs. 5-6 on synthetic run tables with known answers."""

import numpy as np
import pandas as pd
import pytest

from grainshear.analysis.microstructure import (
    ensemble_mean,
    fit_jamming,
    fit_ratio_slope,
    initial_rows,
    jamming_fit,
    ratio_slope,
    select,
)
from grainshear.errors import ParameterError

PHI_J, A, NU_J, SLOPE_A = 0.643, 0.12, 0.8, 0.4


def synthetic_table(seed=0, runs=200, noise_phi=2e-3, noise_ratio=0.02, dim=3):
    """Runs with phi_ms = phi_J - A L^(-1/nu_J) + noise and R_xy/R_yy = -a Sigma + noise (Fig. 5, 6f)."""
    rng = np.random.default_rng(seed)
    rows = []
    for L in (4, 6, 8, 12, 16):
        for s in (0.0, 0.05, 0.1, 0.15):
            for _ in range(runs):
                rows.append(
                    dict(
                        dim=dim,
                        L=L,
                        sigma=s,
                        censored=False,
                        phi_ms=PHI_J - A * L ** (-1 / NU_J) + noise_phi * rng.standard_normal(),
                        fabric_ratio_xy=-SLOPE_A * s + noise_ratio * rng.standard_normal(),
                        stress_ratio_xy=-s + 0.1 * noise_ratio * rng.standard_normal(),
                    )
                )
    return pd.DataFrame(rows)


def test_ensemble_mean_is_mean_and_sem():
    t = pd.DataFrame(dict(L=[4, 4, 4, 8], sigma=[0.1, 0.1, 0.1, 0.1], x=[1.0, 2.0, 6.0, 5.0]))
    m = ensemble_mean(t, "x")
    row = m[m["L"] == 4].iloc[0]
    assert row["mean"] == pytest.approx(3.0)
    assert row["sem"] == pytest.approx(np.std([1, 2, 6], ddof=1) / np.sqrt(3))
    assert row["n"] == 3
    assert np.isnan(m[m["L"] == 8].iloc[0]["sem"])


def test_censored_runs_and_other_dimensions_are_left_out():
    t = pd.DataFrame(
        dict(dim=[2, 2, 3], L=[4, 4, 4], sigma=[0.1] * 3, censored=[False, True, False], x=[1.0, 100.0, 7.0])
    )
    assert ensemble_mean(t, "x", dim=2)["mean"].tolist() == [1.0]
    assert ensemble_mean(t, "x", dim=2, include_censored=True)["mean"].tolist() == [50.5]
    with pytest.raises(ParameterError, match="dim"):
        ensemble_mean(t, "x")
    # the sweep's run table: censored is a nullable boolean, <NA> for failed runs (dropped with the censored)
    t2 = t[t.dim == 2].assign(censored=pd.array([False, pd.NA], dtype="boolean"))
    assert ensemble_mean(t2, "x")["mean"].tolist() == [1.0]
    with pytest.raises(ParameterError, match="lacks"):
        select(t, ("phi_ms",), dim=2)


def test_slope_recovered_within_its_error():
    t = synthetic_table(seed=1)
    fab = ratio_slope(t, "fabric_ratio_xy")
    assert abs(fab.a - SLOPE_A) < 4 * fab.a_err and fab.a_err < 0.01
    assert fab.chi2_per_dof == pytest.approx(1.0, abs=0.8)  # 19 dof: chi2/n = 1 with sd sqrt(2/19) = 0.32
    st = ratio_slope(t, "stress_ratio_xy")
    assert st.a == pytest.approx(1.0, abs=4 * st.a_err)
    one_L = ratio_slope(t, "fabric_ratio_xy", L=8)
    assert one_L.n == 4 and abs(one_L.a - SLOPE_A) < 4 * one_L.a_err


def test_slope_exact_without_noise_and_unweighted():
    s = np.array([0.0, 0.05, 0.1, 0.2])
    fit = fit_ratio_slope(s, -0.33 * s)
    assert fit.a == pytest.approx(0.33, rel=1e-12) and fit.a_err == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(ParameterError, match="Sigma != 0"):
        fit_ratio_slope([0.0, 0.0], [0.1, 0.2])


def test_jamming_fit_recovers_phi_J_and_nu_J():
    t = synthetic_table(seed=2)
    fit = jamming_fit(t)
    assert not fit.fixed_phi_J and fit.n == 5
    for est, err, true in (
        (fit.phi_J, fit.phi_J_err, PHI_J),
        (fit.nu_J, fit.nu_J_err, NU_J),
        (fit.A, fit.A_err, A),
    ):
        assert abs(est - true) < 4 * err, (est, err, true)
    assert fit.nu_J_err < 0.2
    np.testing.assert_allclose(
        fit.curve([4, 16]), [fit.phi_J - fit.A * L ** (-1 / fit.nu_J) for L in (4, 16)]
    )


def test_jamming_fit_with_fixed_phi_J_is_the_log_log_line():
    L = np.array([4.0, 6.0, 8.0, 12.0, 16.0])
    phi = PHI_J - A * L ** (-1 / NU_J)
    fit = fit_jamming(L, phi, phi_J=PHI_J)
    assert fit.fixed_phi_J and fit.phi_J_err == 0.0
    assert fit.nu_J == pytest.approx(NU_J, rel=1e-10) and pytest.approx(A, rel=1e-10) == fit.A
    free = fit_jamming(L, phi)  # noiseless: the free fit finds the same
    assert free.phi_J == pytest.approx(PHI_J, rel=1e-6) and free.nu_J == pytest.approx(NU_J, rel=1e-4)


def test_jamming_fit_bad_input():
    with pytest.raises(ParameterError, match=">= 3 sizes"):
        fit_jamming([4, 8], [0.6, 0.62])
    with pytest.raises(ParameterError, match="does not decrease"):
        fit_jamming([4, 8, 16], [0.63, 0.62, 0.61], phi_J=0.643)


def test_initial_rows_from_the_sweeps_prefixed_columns():
    # two Sigma > 0 runs share the Sigma = 0 packing of prep "a"; run 3 has its own
    t = pd.DataFrame(
        {
            "dim": [2, 2, 2],
            "L": [7, 7, 7],
            "seed": [0, 0, 1],
            "prep_id": ["a", "a", "b"],
            "sigma": [0.05, 0.1, 0.1],
            "censored": [False, False, False],
            "phi_ms": [0.83, 0.84, 0.82],
            "init_phi_ms": [0.80, 0.80, 0.81],
            "init_z": [3.5, 3.5, 3.6],
        }
    )
    r = initial_rows(t)
    assert len(r) == 2 and set(r.columns) >= {"phi_ms", "z", "sigma", "L", "dim", "censored"}
    assert r.sigma.tolist() == [0.0, 0.0] and sorted(r.phi_ms) == [0.80, 0.81]
    both = pd.concat([t, r], ignore_index=True)
    m = ensemble_mean(both, "phi_ms")
    assert m[m.sigma == 0.0]["mean"].item() == pytest.approx(0.805)
    assert initial_rows(t.drop(columns=["init_phi_ms", "init_z"])).empty
