"""The shape of P(value): an exponential ensemble reads as exponential (over repeated draws, within the
statistic's own bootstrap error), a peaked one as peaked, censored points are not measured, and the crossover
size is interpolated where the statistic rises through its threshold."""

import numpy as np
import pandas as pd

from grainshear.analysis.shape import EXPONENTIAL_Q10, shape_crossover, shape_table


def _runs(rng, L, sigma, values, censored=None):
    n = len(values)
    return pd.DataFrame({"L": L, "sigma": sigma, "gamma_ms": values,
                         "censored": np.zeros(n, bool) if censored is None else censored})  # fmt: skip


def test_exponential_reads_exponential_and_peaked_reads_peaked():
    rng = np.random.default_rng(0)
    within = 0
    for _k in range(40):
        t = shape_table(_runs(rng, 10, 0.1, rng.exponential(0.05, 400)))
        row = t.iloc[0]
        within += abs(row.q10_over_median - EXPONENTIAL_Q10) <= 2 * row.q10_err
        assert abs(row.cv - 1) < 0.25
    assert 34 <= within <= 40  # about 95 % of draws within two bootstrap errors
    peaked = shape_table(_runs(rng, 10, 0.1, rng.gamma(4.0, 0.05 / 4, 400))).iloc[0]
    assert peaked.q10_over_median > 2 * EXPONENTIAL_Q10 and peaked.cv < 0.7


def test_censored_or_small_points_are_not_measured():
    rng = np.random.default_rng(1)
    v = rng.exponential(0.05, 100)
    c = v > 0.08  # ~20 % censored
    t = shape_table(_runs(rng, 10, 0.1, np.minimum(v, 0.08), c))
    assert np.isnan(t.iloc[0].q10_over_median) and t.iloc[0].censored_fraction > 0.1
    assert np.isnan(shape_table(_runs(rng, 10, 0.1, v[:10])).iloc[0].q10_over_median)


def test_crossover_interpolates_in_log_L():
    t = pd.DataFrame({"L": [7, 10, 14], "sigma": 0.1, "q10_over_median": [0.1, 0.2, 0.3]})
    out = shape_crossover(t, threshold=0.15)
    expect = np.exp(np.log(7) + 0.5 * (np.log(10) - np.log(7)))
    assert np.isclose(out.L_star.iloc[0], expect)
    assert np.isnan(shape_crossover(t, threshold=0.5).L_star.iloc[0])
