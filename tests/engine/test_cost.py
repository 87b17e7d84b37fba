"""The cost model's API (grainshear.engine.cost): its laws as stated, the study sum, bad input, and the
package data it ships with."""

import json
import os
import subprocess
import sys

import pytest

from grainshear.engine.cost import CostModel, load_cost_model, n_grains, study_core_hours
from grainshear.errors import ParameterError
from grainshear.sweep import SweepSpec

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

MODEL = {
    "dt_exponent": -1.0,
    "prepare": {"shear/2": {"spec": {"a": 1000.0, "b": 2.0}, "fast": {"a": 100.0, "b": 2.0}}},
    "drive": {
        "shear/2": {
            "ms": {"a": 1e4, "b": 1.0, "c": 0.0},
            "flow": {"a": 2e3, "b": 1.0, "c": -1.0},
            "relax": {"fire": {"a": 500.0, "b": 1.0}, "damped": {"a": 5000.0, "b": 1.0}},
        }
    },
    "ns_per_grain_step": {"shear/2": [[100, 20.0], [1600, 10.0]]},
    "overhead_seconds": {"run": 0.5, "prepare": 1.0},
    "sigma_c": {"shear/2": 0.11},
    "typical_strain": {"shear/2": 0.05},
}


@pytest.fixture
def model(tmp_path):
    path = tmp_path / "m.json"
    path.write_text(json.dumps(MODEL))
    return load_cost_model(path)


def test_laws_as_stated(model):
    assert model.prepare_steps("shear", 2, 10) == pytest.approx(1e5)
    assert model.prepare_steps("shear", 2, 10, kind="fast") == pytest.approx(1e4)
    assert model.prepare_steps("shear", 2, 10, fast=True) == pytest.approx(
        1e5
    )  # the fast settings keep the spec's
    assert model.prepare_steps("shear", 2, 10, kind="fire") == pytest.approx(1e5)  # missing kind: spec's
    # MS-seeking: rate * strain + the finish's relaxation; flowing: the flow rate, no relaxation
    assert model.drive_steps("shear", 2, 10, 0.1, 0.2) == pytest.approx(1e5 * 0.2 + 5000)
    assert model.drive_steps("shear", 2, 10, 0.1, 0.2, finish="damped") == pytest.approx(2e4 + 5e4)
    assert model.drive_steps("shear", 2, 10, 0.2, 3.0, censored=True) == pytest.approx(2e3 * 10 / 0.2 * 3)
    # four times the time step, four times fewer steps
    assert model.drive_steps("shear", 2, 10, 0.1, 0.2, dt_factor=0.4) == pytest.approx((2e4 + 5000) / 4)
    assert model.prepare_steps("shear", 2, 10, dt_factor=0.4) == pytest.approx(1e5 / 4)


def test_core_seconds_from_ns_per_grain_step(model):
    assert model.ns_per_grain_step("shear", 2, 100) == 20.0
    assert model.ns_per_grain_step("shear", 2, 400) == pytest.approx(15.0)  # halfway in log N
    assert model.ns_per_grain_step("shear", 2, 10**6) == 10.0  # clamped
    assert model.core_seconds(1e6, "shear", 2, 10) == pytest.approx(1e6 * 100 * 20e-9)
    assert n_grains("riverbed", 2, 40) == 200 and n_grains("shear", 3, 4) == 64


def test_study_sum(model):
    spec = SweepSpec.from_dict(
        {"geometry": "shear", "dim": 2, "L": [5, 10], "sigma": [0.05, 0.2], "runs": 3, "params": {}}
    )
    guess = study_core_hours(spec, model=model)
    assert guess["runs"] == 12 and guess["preparations"] == 6 and guess["guessed"]
    cap = spec.build_params(5, 0.2).strain_cap
    want = 0.0
    for L in (5, 10):
        want += 3 * (model.core_seconds(model.prepare_steps("shear", 2, L), "shear", 2, L) + 1.0)
        ms = model.drive_steps("shear", 2, L, 0.05, 0.05, finish="damped")
        flow = model.drive_steps("shear", 2, L, 0.2, cap, censored=True)
        want += 3 * (model.core_seconds(ms, "shear", 2, L) + model.core_seconds(flow, "shear", 2, L) + 1.0)
    assert guess["core_hours"] * 3600 == pytest.approx(want)
    assert sum(guess["per_L"].values()) == pytest.approx(guess["core_hours"])
    # measured strains: every run at 0.01, none censored
    values = {(sp.L, sp.sigma, sp.seed): 0.01 for sp in spec.statepoints()}
    given = study_core_hours(spec, values, model=model)
    assert not given["guessed"] and given["core_hours"] < guess["core_hours"]
    with pytest.raises(ParameterError, match="values has no strain"):
        study_core_hours(spec, {}, model=model)


def test_bad_input(model, tmp_path):
    with pytest.raises(ParameterError, match="no drive law for shear/3"):
        model.drive_steps("shear", 3, 4, 0.1, 0.1)
    with pytest.raises(ParameterError, match="strain"):
        model.drive_steps("shear", 2, 4, 0.1, -1.0)
    with pytest.raises(ParameterError, match="dt_factor"):
        model.prepare_steps("shear", 2, 4, dt_factor=0.0)
    (tmp_path / "bad.json").write_text("{}")
    with pytest.raises(ParameterError, match="not a cost model"):
        load_cost_model(tmp_path / "bad.json")
    with pytest.raises(ParameterError, match="cannot read"):
        load_cost_model(tmp_path / "missing.json")


def test_package_model_covers_every_geometry():
    m = load_cost_model()
    assert isinstance(m, CostModel)
    for geometry, dim, L in (("shear", 2, 10), ("shear", 3, 6), ("riverbed", 2, 40)):
        quick = "fast" if geometry == "shear" else "fire"  # the quicker preparations, opt-in
        assert m.prepare_steps(geometry, dim, L) > m.prepare_steps(geometry, dim, L, kind=quick) > 0
        assert m.prepare_steps(geometry, dim, L, fast=True) == m.prepare_steps(geometry, dim, L)
        assert m.drive_steps(geometry, dim, L, 0.1, 0.05) > 0
        assert m.drive_steps(geometry, dim, 2 * L, 0.1, 1.0, censored=True) > m.drive_steps(
            geometry, dim, L, 0.1, 1.0, censored=True
        )
        assert m.ns_per_grain_step(geometry, dim) > 0


def test_numba_free():
    code = "import sys, grainshear.engine.cost as c; c.load_cost_model(); print('numba' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "False"
