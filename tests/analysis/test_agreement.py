"""The one consistency rule (issue 29, point 1): both uncertainties counted, one p-value; per-parameter
verdicts from the 95 % intervals; the sentence says when they and the joint verdict read differently."""

import numpy as np
import pytest

from grainshear.analysis.agreement import INSIDE, NOT_A_MEASUREMENT, OUTSIDE, agreement
from grainshear.errors import ParameterError

NAMES = ("sigma_c", "nu", "beta_over_nu")
PAPER = {"sigma_c": (0.11, 0.01), "nu": (1.84, 0.3), "beta_over_nu": (0.57, 0.06)}


def fit(best, sd, corr=None, open_=()):
    """A fit as a dict: best values, 95 % intervals best +- 1.96 sd (None at an open end), covariance."""
    sd = np.asarray(sd, dtype=float)
    R = np.eye(3) if corr is None else np.asarray(corr, dtype=float)
    cov = np.eye(7)
    cov[:3, :3] = R * np.outer(sd, sd)
    ci = {n: [b - 1.96 * s, None if n in open_ else b + 1.96 * s] for n, b, s in zip(NAMES, best, sd)}
    return {**dict(zip(NAMES, best)), "ci95": ci, "covariance": cov}


def test_both_errors_count_and_the_p_value_is_the_chi2_of_three():
    # ours exactly 1 combined sd away in each: chi2 = 3 with 3 dof
    sd = np.array([0.01, 0.3, 0.06])
    best = [p + np.hypot(s, p_err) for (p, p_err), s in zip(PAPER.values(), sd)]
    a = agreement(fit(best, sd), PAPER)
    assert a.dof == 3 and a.chi2 == pytest.approx(3.0, rel=1e-3)
    assert a.p_value == pytest.approx(0.3916, abs=1e-3) and a.consistent
    assert all(p["verdict"] == INSIDE for p in a.parameters.values())
    # the same distance without the paper's errors counted would be larger
    bare = agreement(fit(best, sd), {k: (v, 0.0) for k, (v, _) in PAPER.items()})
    assert bare.chi2 == pytest.approx(6.0, rel=1e-3)


def test_each_inside_but_jointly_rejected_is_said_in_one_sentence():
    # strongly correlated Sigma_c and nu, each 1.5 sd off in opposite directions: each alone inside, the pair not
    sd = np.array([0.1, 3.0, 0.6])  # ours much wider than the paper's, so our correlation dominates
    corr = [[1, 0.95, 0], [0.95, 1, 0], [0, 0, 1]]
    best = [0.11 + 1.5 * 0.1, 1.84 - 1.5 * 3.0, 0.57]
    a = agreement(fit(best, sd, corr), PAPER)
    assert [a.parameters[n]["verdict"] for n in NAMES] == [INSIDE, INSIDE, INSIDE]
    assert not a.consistent and a.p_value < 0.05
    assert "each value alone lies within its band, but not the 3 together" in a.sentence
    assert a.sentence.endswith(".") and ". " not in a.sentence  # one sentence


def test_one_outside_but_jointly_consistent_is_said_and_open_intervals_are_no_measurement():
    sd = np.array([0.01, 0.3, 0.06])
    best = [0.11 + 2.2 * np.hypot(0.01, 0.01), 1.84, 0.57]
    a = agreement(fit(best, sd), PAPER)
    assert a.parameters["sigma_c"]["verdict"] == OUTSIDE and a.consistent
    assert "Sigma_c alone lies outside its 95 % band" in a.sentence
    b = agreement(fit([0.11, 1.84, 0.57], sd, open_=("nu",)), PAPER)
    assert b.parameters["nu"]["verdict"] == NOT_A_MEASUREMENT and b.dof == 2
    assert "nu not measured" in b.sentence
    none = agreement(fit([0.11, 1.84, 0.57], sd, open_=NAMES), PAPER)
    assert none.consistent is None and none.verdict == "no verdict" and none.to_dict()["p_value"] is None


def test_bad_published_values_are_named():
    with pytest.raises(ParameterError, match="missing for beta_over_nu"):
        agreement(fit([0.11, 1.84, 0.57], [0.01, 0.3, 0.06]), {"sigma_c": 0.11, "nu": 1.84})
    with pytest.raises(ParameterError, match="nu must be finite"):
        agreement(fit([0.11, 1.84, 0.57], [0.01, 0.3, 0.06]), {**PAPER, "nu": (1.84, -1)})
