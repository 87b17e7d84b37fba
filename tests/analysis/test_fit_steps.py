"""The fit as public steps (issue 32, point 3): one frozen, checked FitOptions; the steps run by hand give
fit_critical's result; no private name is imported across the modules of analysis/ and report/."""

import ast
import dataclasses
from pathlib import Path

import pytest

import grainshear
from grainshear.analysis import (
    FitOptions,
    assemble,
    choose_window,
    fit_critical,
    fit_input,
    interval_estimates,
    run_checks,
    scan_windows,
    synthetic_points,
)
from grainshear.errors import ParameterError

PKG = Path(grainshear.__file__).parent


def test_options_are_frozen_checked_and_named():
    o = FitOptions()
    assert o.X_max == (0.1, 0.15, 0.2, 0.3) and o.n_bootstrap is None and o.correction == "marginal"
    with pytest.raises(dataclasses.FrozenInstanceError):
        o.seed = 3  # type: ignore[misc]
    for bad, match in (
        ({"X_max": ()}, "X_max"),
        ({"X_max": (0.2, -1)}, "X_max"),
        ({"n_bootstrap": -1}, "n_bootstrap"),
        ({"correction": "sometimes"}, "correction must be one of"),
        ({"omega": "soon"}, "omega"),
        ({"initial": (0.1, -1, 0.5)}, "initial"),
        ({"ks_alpha": 2}, "ks_alpha"),
        ({"u_max": 0}, "u_max must be a number > 0"),
        ({"u_max": "wide"}, "u_max must be a number > 0"),
    ):
        with pytest.raises(ParameterError, match=match):
            FitOptions(**bad)
    with pytest.raises(ParameterError, match="unknown fit option"):
        o.replace(windows=3)
    assert o.replace(seed=4).seed == 4 and o.seed == 0
    assert o.to_dict()["X_max"] == [0.1, 0.15, 0.2, 0.3]


def test_the_steps_by_hand_give_fit_critical():
    pts = synthetic_points(seed=2, n_runs=200)
    o = FitOptions(grid=False, collapse_check=False)
    inp = fit_input(pts, o)
    scan = scan_windows(inp, o)
    choice = choose_window(inp, scan, o)
    ivs = interval_estimates(inp, choice, o)
    chk = run_checks(inp, scan, choice, ivs, o)
    by_hand = assemble(inp, scan, choice, ivs, chk, o)
    once = fit_critical(pts, o)
    for name in ("sigma_c", "nu", "beta_over_nu", "chi2_per_dof", "X_max", "L_min", "reliable"):
        assert getattr(by_hand, name) == getattr(once, name)
    assert by_hand.ci95 == once.ci95 and by_hand.warnings == once.warnings
    # keywords are options: the same as a FitOptions
    assert fit_critical(pts, grid=False, collapse_check=False).sigma_c == once.sigma_c
    assert by_hand.to_dict()["options"]["grid"] is False


def _private_imports(path: Path) -> list[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module != "__future__":
            out += [f"{path.name}: {a.name}" for a in node.names if a.name.startswith("_")]
    return out


def test_no_private_name_crosses_a_module_of_analysis_or_report():
    found = []
    for sub in ("analysis", "report"):
        for path in sorted((PKG / sub).rglob("*.py")):
            if "planner" in path.parts:
                continue  # the planner moves to the study layer (issue 32, point 2)
            found += _private_imports(path)
    assert found == []


def test_a_u_bound_keeps_each_window_within_it_at_the_fitted_values():
    """``u_max``: the windows are bounded in u = (Sigma - Sigma_c) L^(1/nu) too, and a settled window holds
    exactly the points of its X window with |u| < u_max at its own fitted Sigma_c and nu; without it, the same
    data's windows reach beyond that u (so the bound is what selects)."""
    import numpy as np

    pts = synthetic_points(seed=3, n_runs=200)
    o = FitOptions(grid=False, collapse_check=False, n_bootstrap=0)

    def reach(fit_options):
        inp = fit_input(pts, fit_options)
        scan = scan_windows(inp, fit_options)
        d, out = inp.data, []
        for w in scan.ok:
            if not w.settled:
                continue
            sc, nu = w.lm.x[0], w.lm.x[1]
            u = np.abs(d.sigma - sc) * d.L ** (1 / nu)
            x_window = d.valid & (np.abs(d.sigma - sc) < w.X_max * sc) & (w.L_min <= d.L)
            out.append((w.sel, u, x_window))
        return out

    bounded = reach(o.replace(u_max=0.1))
    assert bounded
    for sel, u, x_window in bounded:
        assert np.array_equal(sel, x_window & (u < 0.1))
    assert any(np.max(u[sel]) > 0.1 for sel, u, _ in reach(o))
