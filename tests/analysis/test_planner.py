"""The study planner: its predicted spreads against independent synthetic studies, censoring, the proposed
design against fresh draws, the calibration of g, and study files with runs per L."""

import math
import os
import tomllib

import numpy as np
import pandas as pd
import pytest

from grainshear.analysis import fit_critical, synthetic_runs
from grainshear.errors import ParameterError, SweepSpecError
from grainshear.study.planner import (
    RunCost,
    calibration_from_points,
    design_from_dict,
    effective_caps,
    load_design,
    paper_truth,
    plan_study,
    simulate,
)
from grainshear.study.planner.simulate import fit_options

#: the fit of the draws without its point selection (a KS test per point by parametric bootstrap): the
#: planner's statistics are what these tests check, and this halves their time
FAST_FIT = {"select": False}

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PARAMS = ("sigma_c", "nu", "beta_over_nu")


def design(geometry, dim, L, runs, cap, sigma_c, k=9):
    sig = [round(sigma_c * (1 + x), 4) for x in np.linspace(-0.2, 0.2, k)]
    d = {
        "geometry": geometry,
        "L": list(L),
        "sigma": sig,
        "runs": runs,
        "params": {("delta_cap" if geometry == "riverbed" else "strain_cap"): cap},
    }
    if geometry == "shear":
        d["dim"] = dim
    return design_from_dict(d)


#: three designs the fit can handle, one per geometry, runs falling with L in two, censoring in two
DESIGNS = {
    "shear2d": lambda: design("shear", 2, (7, 14, 28), {"7": 2000, "14": 1000, "28": 500}, 3.0, 0.11),
    "riverbed": lambda: design("riverbed", 2, (10, 40, 160), {"10": 800, "40": 400, "160": 200}, 50.0, 0.41),
    "shear3d": lambda: design("shear", 3, (4, 8, 16), 1000, 0.06, 0.109),
}


def independent_spread(d, truth, draws, seed):
    """The spread of fit_critical's values over studies drawn by the library's synthetic_runs, not by the
    planner: each L drawn on its own with its runs per point and the cap."""
    est = []
    for i in range(draws):
        parts = [
            synthetic_runs(
                sigma_c=truth.sigma_c,
                nu=truth.nu,
                beta_over_nu=truth.beta_over_nu,
                L=(L,),
                sigma=d.sigma,
                n_runs=n,
                strain_cap=d.cap,
                seed=seed * 100_000 + 1000 * i + L,
                amplitude=truth.amplitude,
                width=truth.width,
            )
            for L, n in zip(d.L, d.runs)
        ]
        runs = pd.concat(parts, ignore_index=True).rename(columns={"gamma_ms": d.observable})
        try:
            f = fit_critical(runs, value=d.observable, **fit_options(FAST_FIT))
        except ParameterError:
            continue
        est.append([f.sigma_c, f.nu, f.beta_over_nu])
    est = np.array(est)
    # the outlier-proof spread, as the planner's sd68: half the 16-84 % range
    return 0.5 * (np.percentile(est, 84.135, axis=0) - np.percentile(est, 15.865, axis=0)), len(est)


@pytest.mark.slow
def test_predicted_sd_matches_the_spread_of_independent_studies():
    # 3 designs x 3 parameters: the planner's spread (sd68 over 30 draws) against the spread of 30 studies
    # drawn independently. sd68, not the plain sd: a few fits far out (at the box edges) set a 30-draw sd.
    # Each sd68 is known to ~20 %, their ratio to ~28 %: a factor 1.5 is 1.4 of those, so ~15 % of the
    # comparisons may miss by chance. Coverage: at least 6 of 9 within 1.5 (4 misses or more: 3 %), none
    # beyond 2.5, and no common offset: the geometric mean of the ratios (known to ~10 %) within 0.75-1.33,
    # which a planner that dropped the censoring or the runs per L would leave.
    ratios = []
    for name, make in DESIGNS.items():
        d = make()
        truth = paper_truth(d.geometry, d.dim)
        plan = plan_study(d, draws=30, seed=1, fit=FAST_FIT)
        assert plan.predicted["p_fitted"] >= 0.9, name
        obs, n_ok = independent_spread(d, truth, 30, 1)
        assert n_ok >= 27, name
        for j, k in enumerate(PARAMS):
            ratios.append((name, k, plan.predicted[k]["sd68"] / obs[j]))
    within = [r for r in ratios if 1 / 1.5 <= r[2] <= 1.5]
    assert len(within) >= 6, ratios
    assert all(1 / 2.5 <= r[2] <= 2.5 for r in ratios), ratios
    gm = math.exp(np.mean([math.log(r[2]) for r in ratios]))
    assert 0.75 <= gm <= 1.33, (gm, ratios)


@pytest.mark.slow
def test_censoring_is_drawn_at_the_cap_and_widens_the_spread():
    light = DESIGNS["riverbed"]()
    heavy = light.with_(params={"delta_cap": 1.0})
    truth = paper_truth("riverbed", 2)
    for d in (light, heavy):
        caps = effective_caps(d, None)
        assert (caps["cap"] == d.cap).all() and (caps["binding"] == "delta_cap").all()
    p_light = plan_study(light, draws=12, seed=3, fit=FAST_FIT)
    p_heavy = plan_study(heavy, draws=12, seed=3, fit=FAST_FIT)
    # the fraction of runs censored is what the exponential of mean 1/Y gives at the cap, to 3 binomial SE
    for p, d in ((p_light, light), (p_heavy, heavy)):
        S, L = np.meshgrid(d.sigma, d.L, indexing="ij")
        n = np.broadcast_to(np.asarray(d.runs), S.shape)
        want = float(np.sum(n * np.exp(-d.cap / truth.mean(S, L))) / n.sum())
        se = math.sqrt(want * (1 - want) / (n.sum() * p.draws.n))
        assert abs(p.draws.censored_fraction - want) < 3 * se + 1e-3
    assert p_heavy.draws.censored_fraction > 0.6
    assert p_light.draws.censored_fraction < 0.3
    # censoring 80 % of the runs at delta = 1 costs precision: Sigma_c's spread grows several-fold
    assert p_heavy.predicted["sigma_c"]["sd"] > 2 * p_light.predicted["sigma_c"]["sd"]


class PowerLawCost(RunCost):
    """Costs as the README gives their scaling: steps per unit strain ~ L^2, seconds per step ~ N = L^2."""

    source = "steps ~ L^2 per unit strain, 20 ns per grain-step"

    def prepare_seconds(self, L):
        return 0.2 * (L / 10) ** 3.8

    def drive_steps(self, L, sigma, value, censored):
        return 1e4 * (L / 10) ** 2 + 2.6e6 * (L / 10) ** 2 * np.abs(np.asarray(value, float))

    def drive_seconds(self, L, sigma, value, censored):
        return self.drive_steps(L, sigma, value, censored) * 2e-8 * L**2


@pytest.mark.slow
def test_proposed_design_meets_the_target_on_fresh_draws():
    base = design("shear", 2, (7, 14, 28), 100, 3.0, 0.11)
    target = {"sigma_c": 0.01, "nu": 0.3, "beta_over_nu": 0.15}
    level = 0.7
    family = {"grids": ((9, 0.2, 0.2),), "a": (1.0,), "n0_ref": 2000, "search_draws": 10}
    plan = plan_study(
        base, target=target, draws=24, seed=5, level=level, cost=PowerLawCost(), family=family, fit=FAST_FIT
    )
    prop = plan.proposal
    assert prop is not None and prop.core_hours > 0
    assert len(plan.searched) == 1
    stated = prop.predicted["p_all_within"]
    se = math.sqrt(level * (1 - level) / prop.draws.n)
    assert stated >= level - se  # the acceptance rule
    truth = paper_truth("shear", 2)
    capmap = {
        (int(r.L), float(r.sigma)): float(r.cap) for r in effective_caps(prop.design, None).itertuples()
    }
    fresh = simulate(prop.design, truth, capmap, draws=40, seed=12345, fit=FAST_FIT).summary(target)[
        "p_all_within"
    ]
    se60 = math.sqrt(level * (1 - level) / 40)
    # fresh draws land in the band at the stated probability, to the two samples' binomial errors
    assert abs(fresh - stated) < 3 * math.hypot(se, se60), (fresh, stated)
    assert fresh >= level - 3 * se60
    # and it is the least cost: half the runs per point misses the level
    half = prop.design.with_(runs=tuple(max(8, n // 2) for n in prop.design.runs))
    p_half = simulate(half, truth, capmap, draws=40, seed=54321, fit=FAST_FIT).summary(target)["p_all_within"]
    assert p_half < level, (p_half, fresh)


def test_calibration_of_g_is_reproduced_from_the_committed_small_study():
    with open(os.path.join(ROOT, "grainshear", "data", "planner-g.toml"), "rb") as fh:
        shipped = tomllib.load(fh)
    for key, (geometry, dim) in {
        "shear2d": ("shear", 2),
        "shear3d": ("shear", 3),
        "riverbed": ("riverbed", 2),
    }.items():
        pts = pd.concat(
            pd.read_csv(os.path.join(ROOT, "docs", "results", s, "tables", f"points_{key}.csv"))
            for s in ("small", "small-fast")
        )
        got = calibration_from_points(pts, geometry, dim)
        assert got["n_points"] == shipped[key]["n_points"]
        for k in ("amplitude", "width"):
            assert got[k] == pytest.approx(shipped[key][k], rel=1e-5), (key, k)
        # the calibrated form describes the points it was fitted to (chi2/n well below the 2.5 of a poor fit)
        assert got["chi2_per_dof"] < 2.5


def test_runs_per_L_tables_round_trip(tmp_path):
    d = design("shear", 2, (7, 10, 14), {"7": 40, "10": 20, "14": 10}, 2.0, 0.11)
    assert d.runs_per_L == {7: 40, 10: 20, 14: 10} and d.n_runs == 9 * 70 and d.n_preparations == 70
    path = tmp_path / "s.toml"
    path.write_text(d.to_toml("a header\nline two"))
    text = path.read_text()
    assert text.startswith("# a header\n# line two\n")
    back = load_design(path)
    assert back == d and back.params == {"strain_cap": 2.0}
    uniform = design("shear", 2, (7, 10), 5, 2.0, 0.11)
    assert tomllib.loads(uniform.to_toml())["runs"] == 5


@pytest.mark.parametrize(
    ("runs", "match"),
    [
        ({"7": 40, "11": 3}, r"runs\.11: L = 11 is not in"),
        ({"7": 40}, r"runs: no runs given for L = \[10\]"),
        ({"7": 40, "10": 0}, r"runs\.10: must be an integer >= 1"),
        ({"seven": 4, "10": 2}, r"runs\.seven: keys of the runs table"),
    ],
)
def test_bad_runs_tables_are_refused_naming_the_key(runs, match):
    with pytest.raises(SweepSpecError, match=match):
        design_from_dict({"L": [7, 10], "sigma": [0.1, 0.12], "runs": runs})


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"target": {"zeta": 1.0}}, "unknown parameter 'zeta'"),
        ({"target": {"nu": 0.0}}, "nu must be a finite number > 0"),
        ({"target": {"nu": "x"}}, "nu must be a number > 0"),
        ({"draws": 1}, "draws must be an integer >= 2"),
        ({"level": 1.0}, "level must be in"),
        ({"pilot": "not a table"}, "pilot must be a run table"),
    ],
)
def test_bad_api_input_raises_naming_it(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        plan_study(DESIGNS["shear2d"](), **kwargs)


@pytest.mark.slow
def test_a_budget_buys_the_design_closest_to_the_reference_precision():
    base = design("shear", 2, (7, 10, 14, 20), 20, 2.0, 0.11)
    family = {
        "grids": ((9, 0.2, 0.2),),
        "a": (0.0, 1.0),
        "search_draws": 4,
        "L_sets": [(7, 10, 14), (10, 14, 20)],
    }
    plan = plan_study(base, budget=0.5, draws=6, seed=2, cost=PowerLawCost(), family=family, fit=FAST_FIT)
    p = plan.proposal
    # it spends the budget (to the rounding of the runs), no more
    assert 0.9 * 0.5 < p.core_hours <= 0.5 * (1 + 1e-9)
    tried = plan.searched
    assert len(tried) == 3  # two sets of L, then the other exponent on the better one
    best = tried.loc[tried["score"].idxmin()]
    assert list(p.design.L) == best["L"] and list(p.design.runs) == best["runs"]
    assert "runs per point" in p.design.description and str(p.design.n_runs) in p.design.description
    with pytest.raises(ParameterError, match="target or a budget"):
        plan_study(base, budget=1.0, target={"nu": 0.3}, cost=PowerLawCost())


def test_every_shipped_study_is_a_design_that_states_its_runs():
    folder = os.path.join(ROOT, "grainshear", "data", "studies")
    names = sorted(f for f in os.listdir(folder) if f.endswith(".toml"))
    assert {"shear2d-medium.toml", "shear3d-medium.toml", "riverbed-medium.toml"} <= set(names)
    for f in names:
        d = load_design(os.path.join(folder, f))
        assert d.name == f[:-5], f
        assert str(d.n_runs) in d.description, f
        if "medium" in f or "precision" in f:
            # the planner's designs: runs per point fall with L, and 2D shear has no L = 5
            assert list(d.runs) == sorted(d.runs, reverse=True), f
            assert not (d.key == "shear2d" and 5 in d.L), f
