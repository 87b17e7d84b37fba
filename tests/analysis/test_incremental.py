"""The incremental protocol's observables from step tables: paths that flowed stay in as censored
observations; the flow-onset statistics and their fit recover a known Sigma_c and nu, with calibrated errors."""

import math

import numpy as np
import pandas as pd
import pytest

from grainshear.analysis import ensemble_stats
from grainshear.analysis.incremental import fit_onsets, flow_onsets, onset_stats, path_observations
from grainshear.errors import ParameterError


def step_rows(L, seed, deltas, flows_at=None, step=0.01):
    """The step table of one path: MS steps with the given increments, the last one flowing when asked."""
    rows, total = [], 0.0
    for k, d in enumerate(deltas, start=1):
        total += d
        flowing = flows_at is not None and k == flows_at
        rows.append({"task_id": f"{L}-{seed}", "L": L, "seed": seed, "k": k, "sigma": round(k * step, 12),
                     "sigma_step": step, "delta_gamma_ms": d, "gamma_ms": total,
                     "status": "strain_cap" if flowing else "ms"})  # fmt: skip
        if flowing:
            break
    return rows


def test_paths_that_flowed_stay_in_as_censored_observations():
    steps = pd.DataFrame(step_rows(5, 0, [0.001, 0.002, 3.0], flows_at=3) + step_rows(5, 1, [0.001] * 5))
    obs = path_observations(steps)
    assert len(obs) == 10  # both paths at each of the 5 Sigma: the flowed one is not dropped
    flowed = obs[(obs.seed == 0) & (obs.sigma > 0.03)]
    assert flowed.censored.all() and flowed.flowed_before.all()
    assert list(flowed.gamma_ms) == pytest.approx([3.003, 3.003])
    assert not obs[obs.seed == 1].censored.any()
    stats = ensemble_stats(obs, value="gamma_ms")
    assert list(stats[stats.sigma == 0.05].n_censored) == [1]
    per_step = ensemble_stats(obs.drop(columns="gamma_ms"), value="delta_gamma_ms")
    assert per_step[per_step.sigma == 0.01]["mean"].iloc[0] == pytest.approx(0.001)


def test_onsets_and_the_cell_correction():
    steps = pd.DataFrame(
        step_rows(5, 0, [0.001] * 3, flows_at=3) + step_rows(5, 1, [0.001] * 5, flows_at=5)
        + step_rows(5, 2, [0.001] * 4)
    )  # fmt: skip
    on = flow_onsets(steps)
    assert on.flowed.tolist() == [True, True, False] and on.sigma_flow.iloc[0] == 0.03
    st = onset_stats(on).iloc[0]
    assert st.n == 3 and st.n_flowed == 2 and not st.all_flowed
    # cell centres 0.025 and 0.045; sample variance 2e-4 less the uniform cell's 1e-4/12
    assert st["mean"] == pytest.approx(0.035)
    assert st.sd == pytest.approx(math.sqrt(2e-4 - 1e-4 / 12))


def test_missing_columns_are_named():
    with pytest.raises(ParameterError, match="delta_gamma_ms"):
        path_observations(pd.DataFrame({"L": [5], "seed": [0], "k": [1], "sigma": [0.1], "status": ["ms"],
                                        "gamma_ms": [0.1]}))  # fmt: skip


def synthetic_onsets(rng, sigma_c=0.2, nu=1.5, a=0.4, b=0.3, Ls=(6, 8, 12, 16, 24), n=150, step=0.005):
    rows = []
    for L in Ls:
        x = rng.normal(sigma_c + a * L ** (-1 / nu), b * L ** (-1 / nu), n)
        flow = np.ceil(x / step) * step  # the first grid Sigma at or above the path's threshold
        rows += [{"L": L, "seed": i, "sigma_flow": f, "flowed": True, "sigma_last": f, "sigma_step": step,
                  "failed": False} for i, f in enumerate(flow)]  # fmt: skip
    return pd.DataFrame(rows)


def test_fit_onsets_recovers_sigma_c_and_nu_with_calibrated_errors():
    rng = np.random.default_rng(7)
    hits_c = hits_nu = 0
    n_draws = 60
    for _ in range(n_draws):
        f = fit_onsets(onset_stats(synthetic_onsets(rng)))
        hits_c += abs(f["sigma_c"] - 0.2) < f["sigma_c_err"]
        hits_nu += abs(f["nu"] - 1.5) < f["nu_err"]
    # one-sigma intervals cover about 68 %: neither much less nor much more (binomial sd 6 % at 60 draws)
    assert 0.5 < hits_c / n_draws < 0.85
    assert 0.5 < hits_nu / n_draws < 0.85


def test_fit_onsets_needs_three_sizes():
    st = onset_stats(synthetic_onsets(np.random.default_rng(1), Ls=(6, 8)))
    with pytest.raises(ParameterError, match="3 sizes"):
        fit_onsets(st)
