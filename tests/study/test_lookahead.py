"""The planner's look-ahead: the linearised covariance of a design's fit and the greedy next batch.

Exact properties of the linearisation (it is the fit's own covariance; variances scale as 1/n; a point
outside the window adds nothing), the effect of a possible correction to scaling (it costs precision),
the budget respected, a batch that grows no size more than MAX_GROWTH-fold and runs only the
fit's window, and the batch read from a real run table as ``plan --from DIR --budget H`` does."""

import math

import numpy as np
import pandas as pd
import pytest

from grainshear.analysis import fit_critical, realistic_runs
from grainshear.study.planner import engine_run_cost, paper_truth
from grainshear.study.planner.design import design_from_dict
from grainshear.study.planner.lookahead import MAX_GROWTH, fisher_covariance, next_batch, plan_batch

SIGMA = tuple(round(0.088 + 0.0055 * k, 4) for k in range(13))


def _points(Ls, n, p=1.0):
    return pd.DataFrame([{"L": L, "sigma": s, "n": n, "p": p} for L in Ls for s in SIGMA])


def _design(Ls=(7, 10, 14, 20, 28, 40)):
    return design_from_dict(
        {
            "geometry": "shear",
            "dim": 2,
            "L": list(Ls),
            "sigma": list(SIGMA),
            "runs": 10,
            "params": {"strain_cap": 2.0, "finish": "fire", "dt_factor": 0.4, "placement": "pushed"},
        }
    )


def test_the_linearised_covariance_is_the_fits_own():
    """Points at the truth's exact Y with the errors of 400 exponential runs: the fit (the same window, no
    correction) ends at the truth, and its LM standard deviations are the look-ahead's (the same model: the
    cubic's four coefficients free beside Sigma_c, nu and beta/nu), to the cubic's small misfit of g."""
    truth = paper_truth("shear", 2)
    sigma = np.round(np.arange(0.086, 0.1341, 0.004), 4)
    n = 400
    rows = []
    for L in (10, 14, 20, 28, 40):
        y = truth.y(sigma, np.full(sigma.size, float(L)))
        rows += [
            {"L": L, "sigma": s, "y": v, "y_err": v / math.sqrt(n), "n": n, "p": 1.0}
            for s, v in zip(sigma, y)
        ]
    pts = pd.DataFrame(rows)
    fit = fit_critical(pts[["L", "sigma", "y", "y_err"]], X_max=(0.2,), L_min=(10,), n_bootstrap=0, grid=False,
                       collapse_check=False, correction="never")  # fmt: skip
    assert fit.sigma_c == pytest.approx(truth.sigma_c, abs=1e-6) and fit.chi2_per_dof < 0.01
    sd = np.sqrt(np.diag(fisher_covariance(truth, pts, X_max=0.2, L_min=10, b_sd=0.0)))
    np.testing.assert_allclose(sd, [fit.lm_err[k] for k in ("sigma_c", "nu", "beta_over_nu")], rtol=0.02)


def test_a_batch_grows_no_size_beyond_max_growth_and_runs_the_fits_window():
    """However cheap a size, one batch multiplies its seeds by at most MAX_GROWTH; and it runs only the
    grid's Sigma inside the fit's window about Sigma_c (widened by two of its sd), where runs inform the fit."""
    truth = paper_truth("shear", 2)
    wide = tuple(round(0.03 + 0.01 * k, 4) for k in range(21))  # 0.03-0.23 about Sigma_c = 0.11
    design = _design().with_(sigma=wide)
    cost = engine_run_cost(design)
    have = (7, 10, 14, 20, 28, 40)
    existing = pd.DataFrame({"L": np.repeat(have, 200 * len(wide)),
                             "sigma": np.tile(np.repeat(wide, 200), len(have))})  # fmt: skip
    ref = {"sigma_c": 0.01, "nu": 0.3, "beta_over_nu": 0.06}
    b = next_batch(existing, truth, cost, 20.0, sizes=design.L, sigma=wide, cap=2.0, reference=ref)
    assert 0 < b.core_hours <= 20.0
    for n in b.runs_per_L.values():
        assert 200 < n <= MAX_GROWTH * 200
    reach = 0.2 * truth.sigma_c + 2 * b.sd_before["sigma_c"]
    assert b.sigma == tuple(s for s in wide if abs(s - truth.sigma_c) <= reach) and len(b.sigma) < len(wide)
    assert set(b.added.sigma) <= set(b.sigma) and min(b.sigma) <= 0.088 and max(b.sigma) >= 0.132
    assert b.runs_per_L[7] == MAX_GROWTH * 200  # the cheapest size, stopped at the ceiling
    assert any("grown" in n for n in b.notes) and any("window" in n for n in b.notes)
    with pytest.raises(ValueError, match="max_growth"):
        next_batch(
            existing, truth, cost, 1.0, sizes=design.L, sigma=wide, cap=2.0, reference=ref, max_growth=0.5
        )


def test_variances_scale_as_one_over_n_and_the_window_counts():
    truth = paper_truth("shear", 2)
    c1 = fisher_covariance(truth, _points((7, 10, 14), 100), b_sd=0.0)
    c4 = fisher_covariance(truth, _points((7, 10, 14), 400), b_sd=0.0)
    np.testing.assert_allclose(np.diag(c4), np.diag(c1) / 4, rtol=1e-6)
    # half the uncensored fraction is half the information
    np.testing.assert_allclose(np.diag(fisher_covariance(truth, _points((7, 10, 14), 100, 0.5), b_sd=0.0)),
                               2 * np.diag(c1), rtol=1e-6)  # fmt: skip
    # a point far outside the window changes nothing
    far = pd.concat(
        [_points((7, 10, 14), 100), pd.DataFrame([{"L": 20, "sigma": 0.3, "n": 10**6, "p": 1.0}])]
    )
    np.testing.assert_allclose(fisher_covariance(truth, far, b_sd=0.0), c1, rtol=1e-12)
    # too few points: nothing can be said
    assert np.isinf(fisher_covariance(truth, _points((7,), 10).head(3))).all()


def test_a_possible_correction_costs_precision_and_the_budget_is_kept():
    truth = paper_truth("shear", 2)
    pts = _points((7, 10, 14), 200)
    with_b = np.diag(fisher_covariance(truth, pts, b_sd=2.0))
    without = np.diag(fisher_covariance(truth, pts, b_sd=0.0))
    # Sigma_c and beta/nu lose; nu, on this grid symmetric about Sigma_c in the window, is orthogonal to b
    assert with_b[0] > without[0] and with_b[2] > 1.1 * without[2] and with_b[1] >= without[1] * (1 - 1e-9)
    design = _design()
    cost = engine_run_cost(design)
    existing = pd.DataFrame({"L": np.repeat([7, 10, 14], 50 * len(SIGMA)),
                             "sigma": np.tile(np.repeat(SIGMA, 50), 3)})  # fmt: skip
    ref = {"sigma_c": 0.01, "nu": 0.3, "beta_over_nu": 0.06}
    kw = {"sizes": design.L, "sigma": SIGMA, "cap": 2.0, "reference": ref}
    plain = next_batch(existing, truth, cost, 1.0, b_sd=0.0, **kw)
    corrected = next_batch(existing, truth, cost, 1.0, b_sd=5.0, **kw)
    for b in (plain, corrected):
        assert 0 < b.core_hours <= 1.0
        assert math.isclose(b.added.core_hours.sum() + _prep_hours(b, cost), b.core_hours, rel_tol=1e-9)
        assert all(b.sd_after[k] < b.sd_before[k] for k in ref)
    # what the same budget buys is less precise when a correction may be there
    assert corrected.sd_after["sigma_c"] > plain.sd_after["sigma_c"]
    assert corrected.sd_after["beta_over_nu"] > 1.5 * plain.sd_after["beta_over_nu"]


def _prep_hours(batch, cost):
    added_seeds = batch.added.groupby("L").runs_added.max()  # every seed of a batch runs at every Sigma
    return sum(n * cost.prepare_seconds(L) for L, n in added_seeds.items()) / 3600.0


def test_plan_batch_from_a_run_table():
    runs = realistic_runs(L=(7, 10, 14), sigma=SIGMA, n_runs=80, strain_cap=2.0, seed=3)
    design = _design()
    batch = plan_batch(design, runs, 0.5, cost=engine_run_cost(design))
    assert 0 < batch.core_hours <= 0.5
    assert set(batch.runs_per_L) <= set(design.L)
    assert any("truth" in n for n in batch.notes) and any("correction" in n for n in batch.notes)
    with pytest.raises(ValueError, match="budget"):
        plan_batch(design, runs, -1.0, cost=engine_run_cost(design))


def test_a_pilot_without_preparation_times_takes_them_from_the_engines_model():
    """Runs merged from run tables carry no preparation time: the measured cost then prices preparations with
    the engine's model (once NaN, which made every step's cost NaN and the batch "buy nothing")."""
    from grainshear.study.planner.cost import MeasuredRunCost

    rng = np.random.default_rng(0)
    L = np.repeat([7, 10, 14], 40)
    g = rng.exponential(0.05, L.size)
    runs = pd.DataFrame({"L": L, "sigma": 0.1, "gamma_ms": g, "steps": (2000 * L**2 * (0.01 + g)).astype(int),
                         "cpu_seconds": 1e-6 * L**4 * (0.01 + g), "prepare_seconds": np.nan,
                         "prep_id": np.arange(L.size)})  # fmt: skip
    design = _design((7, 10, 14))
    engine = engine_run_cost(design)
    bare = MeasuredRunCost(runs, "gamma_ms", 2)
    assert not bare.prepares_measured and math.isnan(bare.prepare_seconds(10))
    c = MeasuredRunCost(runs, "gamma_ms", 2, prepare_fallback=engine)
    for size in (7, 10, 14, 20):
        assert c.prepare_seconds(size) == engine.prepare_seconds(size)
    assert math.isfinite(float(np.atleast_1d(c.drive_seconds(10, 0.1, np.array([0.05]), False))[0]))


def _drift_table(sc_at_10):
    """An L_min drift table: clean windows at L_min = 7, 10, 14 with Sigma_c 0.093 +- 0.01 at 7."""
    rows = []
    for L_min, sc in ((7.0, 0.093), (10.0, sc_at_10), (14.0, sc_at_10)):
        rows.append({"L_min": L_min, "status": "ok", "sigma_c": sc, "sigma_c_err": 0.01, "nu": 1.5,
                     "nu_err": 0.3, "beta_over_nu": 0.6, "beta_over_nu_err": 0.1})  # fmt: skip
    return pd.DataFrame(rows)


def _fit_like(sc_at_10, reliable=False, kept=False):
    from types import SimpleNamespace

    return SimpleNamespace(
        lmin_drift=_drift_table(sc_at_10), L_min=7.0, reliable=reliable,
        correction={"decision": {"kept": kept}},
    )  # fmt: skip


def test_a_pilot_that_drifts_with_l_min_is_planned_without_its_smallest_sizes():
    """The fit's own rule (MAX_DRIFT_Z combined standard deviations between the window and a clean one with a
    larger L_min) sends the planner's truth to that L_min; no drift, a reliable fit or a kept correction
    leave every size in."""
    from grainshear.analysis.checks import MAX_DRIFT_Z
    from grainshear.study.planner.truth import drift_l_min

    sizes = np.array([7, 10, 14, 20, 28], dtype=float)
    # Sigma_c moves by 0.045 between L_min 7 and 10: 3.2 combined standard deviations (0.01 * sqrt 2 each)
    far = 0.093 + 0.045
    assert 0.045 / (0.01 * math.sqrt(2)) > MAX_DRIFT_Z
    moved = drift_l_min(_fit_like(far), sizes)
    assert moved is not None and moved[0] == 10.0 and "L >= 10" in moved[1]
    near = 0.093 + 0.02  # 1.4 combined standard deviations
    assert drift_l_min(_fit_like(near), sizes) is None
    assert drift_l_min(_fit_like(far, reliable=True), sizes) is None
    assert drift_l_min(_fit_like(far, kept=True), sizes) is None
    # larger L_min that keep fewer than three sizes (10-14, 14) do not count
    assert drift_l_min(_fit_like(far), np.array([7, 10, 14], dtype=float)) is None


def test_next_batch_adds_nothing_below_the_truths_l_min():
    """The setting where L = 7, the cheapest size, grows to the batch's ceiling without an L_min (the test
    above): with L_min = 10 the look-ahead's fit holds no L = 7 point, so the batch leaves L = 7 as it was."""
    truth = paper_truth("shear", 2)
    wide = tuple(round(0.03 + 0.01 * k, 4) for k in range(21))
    design = _design().with_(sigma=wide)
    have = (7, 10, 14, 20, 28, 40)
    existing = pd.DataFrame({"L": np.repeat(have, 200 * len(wide)),
                             "sigma": np.tile(np.repeat(wide, 200), len(have))})  # fmt: skip
    ref = {"sigma_c": 0.01, "nu": 0.3, "beta_over_nu": 0.06}
    b = next_batch(existing, truth, engine_run_cost(design), 20.0, sizes=design.L, sigma=wide, cap=2.0,
                   reference=ref, L_min=10.0)  # fmt: skip
    assert 0 < b.core_hours <= 20.0
    assert b.runs_per_L[7] == 200 and max(b.runs_per_L.values()) > 200
