"""Finite-size scaling and the critical fit (Eq. 7, App. B, App. C) on data with a known answer."""

import numpy as np
import pandas as pd
import pytest

from grainshear.analysis import (
    collapse_quality,
    constant_ltilde_curves,
    constant_ltilde_data,
    crossover_g,
    fit_critical,
    grid_search,
    large_system_limit,
    plateau_amplitude,
    scale_single_branch,
    scale_two_branch,
    scaling_function_f,
    scaling_variable,
    synthetic_points,
    synthetic_runs,
    synthetic_y,
)
from grainshear.analysis.synthetic import DEFAULT_L, DEFAULT_SIGMA, PAPER_2D
from grainshear.errors import ParameterError
from grainshear.status import RunStatus

SC, NU, BN = PAPER_2D["sigma_c"], PAPER_2D["nu"], PAPER_2D["beta_over_nu"]
#: a cubic ln g for data the fit's model describes exactly
CUBIC = (1.0, -9.0, 2.0, 20.0)


def exact_cubic_points(rel_err=0.07):
    """Noise-free Y = L^(-beta/nu) exp(cubic(u)) on the paper's 2D design, with 7 % errors (200 runs)."""
    S, L = np.meshgrid(np.asarray(DEFAULT_SIGMA), np.asarray(DEFAULT_L, float), indexing="ij")
    S, L = S.ravel(), L.ravel()
    u = (S - SC) * L ** (1 / NU)
    y = L ** (-BN) * np.exp(np.polynomial.polynomial.polyval(u, CUBIC))
    return pd.DataFrame({"L": L, "sigma": S, "y": y, "y_err": rel_err * y})


# --- scaling variables ------------------------------------------------------------------------------------


def test_scaling_variable_uses_plus_one_over_nu():
    # Eq. (7) needs u = (Sigma - Sigma_c) L^(+1/nu): L^-1/|Sigma - Sigma_c|^nu = |u|^-nu. (B1 prints -1/nu.)
    sigma, L = 0.13, np.array([7.0, 40.0])
    u = scaling_variable(sigma, L, SC, NU)
    np.testing.assert_allclose(1 / (L * abs(sigma - SC) ** NU), np.abs(u) ** -NU, rtol=1e-12)
    assert u[1] > u[0] > 0  # above Sigma_c, u grows with L


def test_two_branch_data_lie_on_f_of_the_true_g():
    pts = synthetic_points(n_runs=2)
    pts["y"] = pts["y_true"]
    sd = scale_two_branch(pts, SC, NU, BN)
    beta = BN * NU
    # f_pm(x) = x^(beta/nu) g(pm x^(-1/nu)) is an identity of Eq. (7): exact to rounding
    f = sd.x**BN * crossover_g(sd.branch * sd.x ** (-1 / NU), beta)
    np.testing.assert_allclose(sd.y, f, rtol=1e-10)
    assert set(np.unique(sd.branch)) == {-1, 1}
    assert not np.any(sd.sigma == SC)  # the point at Sigma_c has no two-branch coordinates
    single = scale_single_branch(pts, SC, NU, BN)
    np.testing.assert_allclose(single.y, crossover_g(single.x, beta), rtol=1e-10)


def test_large_system_limit_and_plateau():
    beta = BN * NU
    big = synthetic_points(L=(1000, 2000), n_runs=2)
    big["y"] = big["y_true"]
    # for L >> xi below Sigma_c, f- -> 2^beta A (crossover_g's u -> -inf limit); f-/(2^beta A) - 1 is about
    # (beta/4) (w/|u|)^2 = 0.1 % at x = 0.5, so 0.5 % is a safe tolerance
    A, _, n = plateau_amplitude(big, SC, NU, BN, x_cut=0.5)
    assert n > 0 and pytest.approx(2**beta * 30.0, rel=5e-3) == A
    sig = np.array([0.05, 0.1, 0.12])
    lim = large_system_limit(sig, SC, beta, A)
    assert lim[2] == 0.0  # above Sigma_c, Y -> 0 as L/xi grows
    np.testing.assert_allclose(lim[:2], A * (SC - sig[:2]) ** beta)


def test_constant_ltilde_curves_and_data_agree_with_the_truth():
    pts = exact_cubic_points()
    lt = np.array([10.0, 30.0])  # L~^-1 = L^-1/|Sigma - Sigma_c|^nu spans 4 to 700 on this design
    sig = np.array([0.09, 0.1, 0.12, 0.13])
    curves = constant_ltilde_curves(sig, lt, SC, NU, BN, CUBIC)
    # at constant L~ the curve is Y(Sigma, L*) with L* = 1/(L~^-1 |Sigma - Sigma_c|^nu): exact for an exact g
    y_direct = curves["L"] ** (-BN) * np.exp(
        np.polynomial.polynomial.polyval(scaling_variable(curves["sigma"], curves["L"], SC, NU), CUBIC)
    )
    np.testing.assert_allclose(curves["y"], y_direct, rtol=1e-10)
    # the data interpolated in ln L to L* follow the same curves: to 3 %, the error of linear interpolation
    # in ln L between sizes a factor 1.4 apart for this g (1.1 % at most, measured)
    data = constant_ltilde_data(pts, SC, NU, lt)
    assert len(data) > 10
    A = scaling_function_f(data["ltilde_inv"], data["branch"], NU, BN, CUBIC)
    np.testing.assert_allclose(data["y"], A * np.abs(data["sigma"] - SC) ** (BN * NU), rtol=0.03)
    assert np.all((data["L"] >= 7) & (data["L"] <= 40))  # no extrapolation


def test_collapse_quality_is_perfect_only_at_the_truth():
    pts = exact_cubic_points()
    chi2n, coeffs = collapse_quality(pts, SC, NU, BN, X_max=0.3)
    assert chi2n < 1e-20  # noise-free data of exactly this form
    np.testing.assert_allclose(coeffs, CUBIC, rtol=1e-8)
    assert collapse_quality(pts, SC + 0.01, NU, BN, X_max=0.3)[0] > 1.0


# --- the fit ----------------------------------------------------------------------------------------------


def test_exact_data_are_recovered_exactly():
    r = fit_critical(exact_cubic_points(), grid=True)
    # noise-free data of the model's form: every window gives the truth to LM's convergence (~1e-8)
    assert r.sigma_c == pytest.approx(SC, rel=1e-6)
    assert r.nu == pytest.approx(NU, rel=1e-6)
    assert r.beta_over_nu == pytest.approx(BN, rel=1e-6)
    np.testing.assert_allclose(r.coeffs, CUBIC, rtol=1e-5)
    assert r.chi2_per_dof < 1e-12
    assert r.scatter["nu"] < 1e-5  # all windows agree
    # the grid finds the same minimum to within its resolution
    g = r.grid
    assert abs(g.sigma_c - SC) <= g.step[0] and abs(g.nu - NU) <= g.step[1]
    assert abs(g.beta_over_nu - BN) <= g.step[2]
    assert r.points["in_window"].sum() == r.n_points == 54  # X < 0.2 about 0.11: 9 Sigma values x 6 L


@pytest.mark.slow
def test_fit_recovers_the_truth_within_its_errors_over_repeated_draws():
    """Coverage over 20 independent draws of the paper's design: 6 L from 7 to 40, 31 Sigma, 200 runs each."""
    n_draws = 20
    dev, err, lm = {k: [] for k in PAPER_2D}, {k: [] for k in PAPER_2D}, {k: [] for k in PAPER_2D}
    for seed in range(n_draws):
        # only the windows that enter the paper's error (0.1 <= X_max <= 0.2); the grid is tested below
        r = fit_critical(synthetic_points(seed=seed), X_max=(0.1, 0.15, 0.2), grid=False)
        for k, truth in PAPER_2D.items():
            dev[k].append(getattr(r, k) - truth)
            err[k].append(getattr(r, f"{k}_err"))
            lm[k].append(r.lm_err[k])
    for k in PAPER_2D:
        d, e, s = np.abs(dev[k]), np.array(err[k]), np.array(lm[k])
        # the reported error (the paper's: scatter over windows plus one LM sd) covers the truth at 2 sigma in
        # at least 85 % of draws (17 of 20); measured: 100 % for all three over 60 draws, it is conservative
        assert np.mean(d < 2 * e) >= 0.85, (k, d, e)
        # ... but not uselessly so: its median is under 4 times the rms deviation from the truth
        # (measured over 60 draws: 1.7 for Sigma_c and nu, 1.9 for beta/nu; 2.6 for nu over these 20)
        assert np.median(e) < 4 * np.sqrt(np.mean(d**2)), (k, np.median(e), np.sqrt(np.mean(d**2)))
        # LM's own sd alone is somewhat optimistic (0.5-0.75 of the rms deviation; 2-sigma coverage 90-98 %
        # over 60 draws, as its errors grow with the deviation): at least 60 % here
        assert np.mean(d < 2 * s) >= 0.60, (k, d, s)


def test_lm_and_grid_search_find_the_same_minimum():
    r = fit_critical(synthetic_points(seed=100), X_max=(0.2,))
    g = r.grid
    assert g.fixed_window and g.n_points == r.n_points
    # on the same points, LM's minimum is at least as low as every grid point (1e-9: rounding) ...
    assert g.chi2_per_dof >= r.chi2_per_dof - 1e-9
    # ... and the refined grid comes within Delta chi^2 = 1 of it (its resolution)
    assert (g.chi2_per_dof - r.chi2_per_dof) * r.dof < 1.0
    # both name the same critical values, within one LM standard deviation
    for k in ("sigma_c", "nu", "beta_over_nu"):
        assert abs(getattr(g, k) - getattr(r, k)) < r.lm_err[k], k
    assert not any("local minimum" in w for w in r.warnings)


def test_the_window_is_self_consistent_and_the_scan_is_tabulated():
    r = fit_critical(synthetic_points(seed=7), grid=False)
    w = r.windows
    assert set(w["X_max"]) == {0.1, 0.15, 0.2, 0.3}
    ok = w[w["status"] == "ok"]
    assert (ok["n_points"] >= 14).all()  # at least twice as many points as the 7 parameters
    # the primary window holds exactly the points with X < X_max about the fitted Sigma_c (if it settled)
    prim = ok[(ok["X_max"] == r.X_max) & (ok["L_min"] == r.L_min)].iloc[0]
    if prim["settled"]:
        expect = (np.abs(r.points["sigma"] - r.sigma_c) < r.X_max * r.sigma_c) & (r.points["L"] >= r.L_min)
        assert (r.points["in_window"] == expect).all()
    # scanning L_min stops once a window would have too few points
    assert any("too few points" in s for s in w["status"])
    assert any("too few points" in s for s in r.details)  # bookkeeping: the details, not the warnings


def test_censored_runs_end_to_end_with_bootstrap():
    # strain cap 10, as in the spec: above Sigma_c and at large L up to ~75 % of runs are censored
    runs = synthetic_runs(seed=3, strain_cap=10.0, nu=1.8)
    r = fit_critical(runs, X_max=(0.15, 0.2), n_bootstrap=40, grid=False)
    assert any("more than 10% censored" in s for s in r.warnings)
    for k, truth in (("sigma_c", SC), ("nu", 1.8), ("beta_over_nu", BN)):
        assert abs(getattr(r, k) - truth) < 2 * getattr(r, f"{k}_err"), k
        # the bootstrap over runs sees the same noise as LM: within a factor 3 either way
        assert r.lm_err[k] / 3 < r.bootstrap_err[k] < 3 * r.lm_err[k], k
    assert r.n_bootstrap >= 36  # at most 10 % of resamplings may fail
    assert "n" in r.points.columns and r.points["n"].eq(200).all()


def test_warnings_for_one_sided_windows_and_bounds():
    pts = synthetic_points(seed=1)
    above = pts[pts["sigma"] >= 0.115]  # every point above the true Sigma_c = 0.11
    r = fit_critical(
        above, X_max=(0.2,), bounds={"sigma_c": (0.05, 0.2)}, initial=(0.11, 1.8, 0.57), grid=False
    )
    assert any("no points on one side" in s for s in r.warnings + r.details)
    assert not r.reliable and "Sigma" in r.reliability  # and it says which data would fix it
    # with the default box (the measured Sigma range) LM's Sigma_c ends on the box's edge
    r = fit_critical(above, X_max=(0.3,), initial=(0.11, 1.8, 0.57), grid=False)
    assert any("parameter bound" in s or "one side" in s for s in r.warnings + r.details)
    assert not r.reliable


def test_a_scaling_form_that_does_not_fit_is_reported():
    # riverbed-like sizes (L up to 320) make u span +-2 in the window, where ln g of crossover_g with width
    # 0.3 is far from a cubic: chi2/n is 2 to 30, so no window counts as good and the fit says so
    pts = synthetic_points(
        sigma_c=0.41,
        nu=1.75,
        beta_over_nu=1.7,
        L=(10, 20, 40, 80, 160, 320),
        sigma=np.round(np.arange(0.2, 0.62, 0.02), 3),
        seed=1,
        width=0.3,
        amplitude=5.0,
    )
    r = fit_critical(pts, X_max=(0.1, 0.2), grid=False)
    assert r.chi2_per_dof > 2
    assert any("does not describe these data" in s for s in r.warnings)
    # the best values then come from the lowest chi2/n, here the narrowest window
    ok = r.windows[r.windows["status"] == "ok"]
    assert r.chi2_per_dof == pytest.approx(ok["chi2_per_dof"].min())


def test_sources_csv_dataframe_and_a_sweep_shaped_table(tmp_path):
    pts = synthetic_points(seed=2).drop(columns="y_true")
    csv = tmp_path / "points.csv"
    pts.to_csv(csv, index=False)
    a = fit_critical(pts, X_max=(0.2,), grid=False)
    b = fit_critical(str(csv), X_max=(0.2,), grid=False)
    # the CSV round trip keeps float64 to 17 significant digits: the same fit to rounding
    assert a.sigma_c == pytest.approx(b.sigma_c, rel=1e-9) and a.nu == pytest.approx(b.nu, rel=1e-9)

    # a table as grainshear.sweep.load_results gives it: the run statuses of grainshear.status
    runs = synthetic_runs(seed=2, n_runs=50, strain_cap=10.0)
    runs["status"] = np.where(runs["censored"], RunStatus.STRAIN_CAP, RunStatus.MS)
    runs["censored"] = runs["censored"].astype("boolean")  # load_results: <NA> for runs without a value
    runs.loc[0, ["status", "gamma_ms", "censored"]] = [RunStatus.FAILED, np.nan, pd.NA]
    runs.loc[1, ["status", "gamma_ms", "censored"]] = [RunStatus.PREPARE_CAP, np.nan, pd.NA]
    r = fit_critical(runs, X_max=(0.2,), grid=False)
    pt = r.points.set_index(["sigma", "L"])
    # a failed run and a run whose preparation never reached MS have no strain: both left out
    assert pt.loc[(runs.loc[0, "sigma"], runs.loc[0, "L"]), "n"] == 48
    plain = runs[runs["status"].isin(["ms", "strain_cap"])].drop(columns="status")
    same = fit_critical(plain, X_max=(0.2,), grid=False)
    assert same.sigma_c == r.sigma_c and same.nu == r.nu

    # a directory is the caller's to load (the analysis takes tables)
    with pytest.raises(ParameterError, match=r"load_results\(path\)"):
        fit_critical(tmp_path)


def _bad(kind):
    pts = synthetic_points(seed=0, n_runs=20).drop(columns="y_true")
    if kind == "missing column":
        return pts.drop(columns="y_err"), "missing column.*'y_err'"
    if kind == "one L only":
        return pts[pts["L"] == 20], "at least two distinct L"
    if kind == "negative errors":
        pts.loc[5, "y_err"] = -0.1
        return pts, "'y_err' has 1 negative error"
    if kind == "NaN":
        pts.loc[3, "y"] = np.nan
        return pts, "'y' has 1 NaN"
    if kind == "zero Y":
        pts.loc[3, "y"] = 0.0
        return pts, "'y' must be > 0"
    if kind == "too few points":
        few = pts[pts["sigma"].isin([0.1, 0.11, 0.12]) & pts["L"].isin([7, 10])]
        return few, "no window has enough points"
    raise AssertionError(kind)


@pytest.mark.parametrize(
    "kind", ["missing column", "one L only", "negative errors", "NaN", "zero Y", "too few points"]
)
def test_bad_input_raises_parameter_error_naming_the_problem(kind):
    table, match = _bad(kind)
    with pytest.raises(ParameterError, match=match):
        fit_critical(table, grid=False)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"X_max": (0.2, -0.1)}, "X_max"),
        ({"L_min": (0,)}, "L_min"),
        ({"n_bootstrap": -1}, "n_bootstrap"),
        ({"bounds": {"nu": (2.0, 1.0)}}, "lo < hi"),
        ({"bounds": {"zeta": (0, 1)}}, "unknown bounds"),
        ({"initial": (0.1, -1.0, 0.5)}, "initial"),
        ({"grid_shape": (2, 10, 10)}, "grid shape"),
        ({"primary": (0.5, 7)}, "primary window"),
    ],
)
def test_bad_options_raise_parameter_error(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        fit_critical(synthetic_points(seed=0, n_runs=20), grid=False, **kwargs)


def test_bad_source_raises_parameter_error(tmp_path):
    with pytest.raises(ParameterError, match="neither a file nor a directory"):
        fit_critical(tmp_path / "nothing.csv")
    with pytest.raises(ParameterError, match="DataFrame or a CSV path"):
        fit_critical(42)
    with pytest.raises(ParameterError, match="nu must be > 0"):
        scale_two_branch(synthetic_points(n_runs=2), SC, 0.0, BN)


def test_grid_search_alone():
    pts = exact_cubic_points()
    g = grid_search(pts, X_max=0.2, window_sigma_c=SC, shape=(21, 21, 21))
    # exact data: the refined grid's minimum is the truth to one (final) grid step
    tol = 1 + 1e-9  # one step, to rounding
    assert abs(g.sigma_c - SC) <= tol * g.step[0] and abs(g.nu - NU) <= tol * g.step[1]
    assert g.chi2_per_dof_grid.shape == (21, 21, 21)
    # every point, no window
    g_all = grid_search(pts, shape=(11, 11, 11))
    assert g_all.n_points == len(pts) and not np.isfinite(g_all.X_max)
    assert synthetic_y(0.1, 10, SC, NU, BN) > 0
