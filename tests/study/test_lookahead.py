"""The planner's look-ahead: the linearised covariance of a design's fit and the greedy next batch.

Exact properties of the linearisation (variances scale as 1/n; a point outside the window adds nothing), the
effect of a possible correction to scaling (it moves the batch to larger sizes), the budget respected, and
the batch read from a real run table as ``plan --from DIR --budget H`` does."""

import math

import numpy as np
import pandas as pd
import pytest

from grainshear.analysis import realistic_runs
from grainshear.study.planner import engine_run_cost, paper_truth
from grainshear.study.planner.design import design_from_dict
from grainshear.study.planner.lookahead import fisher_covariance, next_batch, plan_batch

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


def test_a_possible_correction_costs_precision_and_moves_the_batch_to_large_sizes():
    truth = paper_truth("shear", 2)
    pts = _points((7, 10, 14), 200)
    assert np.all(
        np.diag(fisher_covariance(truth, pts, b_sd=2.0)) > np.diag(fisher_covariance(truth, pts, b_sd=0.0))
    )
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

    def large_share(b):
        h = b.added.groupby("L").core_hours.sum()
        return h[h.index >= 20].sum() / h.sum()

    assert large_share(corrected) > large_share(plain)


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
