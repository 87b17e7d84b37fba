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
    assert o.X_max == (0.1, 0.15, 0.2, 0.3) and o.n_bootstrap is None and o.correction == "test"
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
