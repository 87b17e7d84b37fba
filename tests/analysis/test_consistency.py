"""The consistency verdict (issue 13, item 2): data drawn at the paper's values are accepted, data drawn at
Sigma_c = 0.15 are rejected; bad values are errors naming the parameter; the joint regions and their figure."""

import numpy as np
import pytest

from grainshear.analysis import consistency, fit_critical, joint_region, synthetic_points
from grainshear.analysis.synthetic import PAPER_2D
from grainshear.errors import ParameterError
from grainshear.plots import fig_confidence_regions, save

FAST = {"grid": False, "collapse_check": False}


@pytest.mark.slow
def test_data_at_the_papers_values_are_accepted_and_data_at_sigma_c_015_rejected():
    """12 draws at the paper's 2D values and 12 at Sigma_c = 0.15 (the same nu, beta/nu), 200 runs a point on
    the paper's design: p >= 0.05 in most of the first (a calibrated p-value is below 0.05 in 5 % of draws;
    more than 3 of 12 has probability 2 %), p < 0.05 and outside the joint 95 % region in all of the second."""
    accept, inside, reject = [], [], []
    for seed in range(12):
        same = synthetic_points(seed=seed, n_runs=200)
        c = consistency(same, PAPER_2D, **FAST)
        accept.append(c.p_value >= 0.05)
        inside.append(c.inside_joint_95)
        off = synthetic_points(seed=100 + seed, n_runs=200, sigma_c=0.15)
        c = consistency(off, PAPER_2D, **FAST)
        reject.append(c.p_value < 0.05 and c.inside_joint_95 is False)
    assert sum(accept) >= 9, accept
    assert sum(inside) >= 9, inside
    assert all(reject), reject


def test_a_fit_and_its_table_give_one_verdict_and_bad_values_are_named():
    pts = synthetic_points(seed=3, n_runs=200)
    fit = fit_critical(pts, **FAST)
    a = consistency(fit, PAPER_2D)
    b = consistency(pts, PAPER_2D, **FAST)
    assert a.chi2_per_dof == pytest.approx(b.chi2_per_dof) and a.inside_joint_95 == b.inside_joint_95
    d = a.to_dict()
    assert set(d) >= {"chi2_per_dof", "p_value", "inside_joint_95"}
    assert a.dof == a.n_points - 4 and 0 <= a.p_value <= 1
    # the best fit itself is inside its own region, with Delta chi^2 = 0
    own = consistency(fit, {"sigma_c": fit.sigma_c, "nu": fit.nu, "beta_over_nu": fit.beta_over_nu})
    assert own.delta_chi2 == pytest.approx(0.0, abs=1e-6) and own.inside_joint_95
    for bad, match in (
        ({"sigma_c": 0.11, "nu": 1.8}, "missing.*beta_over_nu"),
        ({**PAPER_2D, "zeta": 1.0}, "unknown parameter.*'zeta'"),
        ({**PAPER_2D, "nu": "x"}, "nu must be a number"),
        ({**PAPER_2D, "nu": -1.0}, "nu must be > 0"),
    ):
        with pytest.raises(ParameterError, match=match):
            consistency(fit, bad)


def test_the_verdict_needs_no_fit_when_the_data_cannot_be_fitted():
    # two sizes, too few points for a 7-parameter fit, enough for a 4-coefficient g at fixed values
    pts = synthetic_points(seed=1, n_runs=200, L=(10, 14), sigma=np.round(np.arange(0.1, 0.121, 0.005), 3))
    with pytest.raises(ParameterError):
        fit_critical(pts, **FAST)
    c = consistency(pts, PAPER_2D)
    assert c.inside_joint_95 is None and np.isnan(c.delta_chi2) and c.n_points >= 5
    assert c.to_dict()["inside_joint_95"] is None


def test_joint_regions_and_their_figure(tmp_path):
    pts = synthetic_points(seed=5, n_runs=200)
    fit = fit_critical(pts, **FAST)
    reg = joint_region(fit, ("sigma_c", "nu"), n=9)
    assert len(reg) == 81 and reg["delta_chi2"].min() < 0.5
    # the 95 % joint region of two parameters is wider than one parameter's 95 % profile interval
    inside = reg[reg["delta_chi2"] < 5.99]
    lo, hi = fit.ci95["sigma_c"]
    assert inside["sigma_c"].min() <= lo + 1e-9 or inside["sigma_c"].max() >= hi - 1e-9
    fig = fig_confidence_regions(fit, PAPER_2D, n=7, geometry="shear2d")
    paths = save(fig, tmp_path / "regions")
    assert sorted(p.rsplit(".", 1)[1] for p in paths) == ["pdf", "png"]
    assert all((tmp_path / f"regions.{e}").stat().st_size > 1000 for e in ("png", "pdf"))
    with pytest.raises(ParameterError, match="pair"):
        joint_region(fit, ("sigma_c", "sigma_c"))
