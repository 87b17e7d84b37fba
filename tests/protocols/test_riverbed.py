"""Riverbed (App. A2): terminal velocity of the drag law, MS beds that the floor holds up, the floor's
horizontal reaction equal to the total drag, no slip on the flat floor, unwrapped delta_ms, bad input."""

import functools

import numpy as np
import pytest

from grainshear.cli import main
from grainshear.engine.integrate import Simulation
from grainshear.errors import ParameterError
from grainshear.model.geometry import get_geometry
from grainshear.model.state import Packing
from grainshear.params import RiverbedParams
from grainshear.protocols import prepare_packing, run_once, shear_to_ms

RB = get_geometry("riverbed")


@functools.cache
def bed(L=10, seed=1, **kw):
    params = RiverbedParams(L=L, **kw)
    prep = prepare_packing(params, seed)
    assert prep.converged
    return params, prep.packing


def engine(packing, params, driven=True):
    return Simulation(packing, RB.engine_config(params, packing, driven=driven))


def test_lone_grain_reaches_terminal_velocity():
    params = RiverbedParams(L=10, sigma=0.4)
    y = 30.0
    p = Packing(
        pos=np.array([[3.0, y]]),
        vel=np.zeros((1, 2)),
        diam=np.array([1.4]),
        mass=np.array([1.96]),
        box=np.array([10.0, 0.0]),
        plate_pos=np.zeros(2),
        plate_vel=np.zeros(2),
        plate_offsets=np.zeros((0, 2)),
        floor_pos=np.zeros((0, 2)),
        meta={"geometry": "riverbed"},
    )
    sim = engine(p, params)
    m, B = 1.96, params.Gamma
    sim.run(6000, check=False)  # t = 19 = 48 relaxation times m/B: transients ~ exp(-48)
    y_now = sim.x[0, 1]
    tau = m / B
    # terminal velocity of m dv/dt = -m g' + B (v0 y/H - v): v_y = -m g'/B, and with y falling at that speed
    # v_x = v0 (y + tau m g'/B)/H, lagging the local flow by tau |v_y| (0.5 % here);
    # the integrator's relative error is O((B dt/m)^2) ~ 1e-5
    assert sim.v[0, 1] == pytest.approx(-m / B, rel=1e-4)
    v0 = params.sigma / params.Gamma
    assert sim.v[0, 0] == pytest.approx(v0 * (y_now + tau * m / B) / params.H, rel=1e-4)


@pytest.mark.parametrize("floor", ["flat_noslip", "frozen_lattice"])
def test_sedimented_bed_is_ms_and_floor_carries_weight(floor):
    params, packing = bed(L=10, seed=1, floor=floor)
    sim = engine(packing, params, driven=False)
    assert np.sqrt((sim.grain_forces**2).sum(axis=1)).max() < params.F_tol
    weight = packing.mass.sum()  # m g' per grain, g' = 1
    # every grain balanced to F_tol: the floor holds the weight to N F_tol
    assert sim.floor_contact_force[1] == pytest.approx(-weight, abs=packing.N * params.F_tol)
    assert 5.0 < RB.bed_height(packing) < 10.0  # 5L grains fill about 7 D


def test_drag_equals_floor_reaction_at_ms_under_flow():
    params, packing = bed(L=10, seed=1)
    res = shear_to_ms(packing, params.replace(sigma=0.2))
    assert res.status == "ms" and res.delta_ms > 0
    sim = engine(res.final, params.replace(sigma=0.2))
    v0 = 0.2 / params.Gamma
    drag = (params.Gamma * v0 * sim.x[: sim.N, 1] / params.H).sum()  # B v0 y_i / H, v ~ 0 at MS
    # the grains push the floor downstream with exactly the drag they receive (to N F_tol)
    assert sim.floor_contact_force[0] == pytest.approx(drag, abs=sim.N * params.F_tol)
    assert drag > 1.0  # not vacuous


def test_grains_on_flat_floor_never_slide():
    params, packing = bed(L=10, seed=2)
    sim = engine(packing, params.replace(sigma=1.0))  # well above Sigma'_c: the bed flows
    moved_while_touching = 0
    touched = 0
    for _ in range(400):
        # the engine sorts grains by cell at list rebuilds: compare in the grains' original order
        before = sim.original_order(sim.touch)
        x0 = sim.packing().unwrapped_pos()[:, 0]
        sim.run(5, check=False)
        still = before & sim.original_order(sim.touch)
        touched += still.sum()
        # x of a grain touching the floor through all the steps must not change
        dx = (sim.packing().unwrapped_pos()[:, 0] - x0)[still]
        moved_while_touching += np.count_nonzero(dx)
    assert touched > 100
    assert moved_while_touching == 0
    assert np.abs(sim.v[~sim.touch, 0]).max() > 1e-3  # the rest of the bed does flow


def test_delta_ms_unchanged_by_shift_of_L():
    params, packing = bed(L=10, seed=1)
    driven = params.replace(sigma=0.15)
    a = shear_to_ms(packing, driven)
    shifted = packing.copy()
    shifted.pos[:, 0] += shifted.L
    b = shear_to_ms(shifted, driven)
    assert a.status == b.status == "ms"
    # the shift only changes rounding (x + L loses a few bits): a short, non-chaotic run stays within 1e-6
    assert b.delta_ms == pytest.approx(a.delta_ms, rel=1e-6, abs=1e-9)


def test_same_seed_same_bits():
    params = RiverbedParams(L=6, sigma=0.3)
    a, b = run_once(params, 5), run_once(params, 5)
    assert a.final.equals(b.final) and a.delta_ms == b.delta_ms


@pytest.mark.parametrize(
    ("kw", "name"),
    [
        ({"L": 2}, "L"),
        ({"L": -3}, "L"),
        ({"sigma": -0.1}, "sigma"),
        ({"H": 0.0}, "H"),
        ({"H": -1.0}, "H"),
        ({"floor": "mud"}, "floor"),
    ],
)
def test_bad_riverbed_params(kw, name):
    with pytest.raises(ParameterError, match=name):
        RiverbedParams(**kw)


@pytest.mark.parametrize("argv", [["--L", "2"], ["--sigma", "-0.2"], ["--H", "0"], ["--H", "-2"]])
def test_cli_bad_riverbed_input(tmp_path, capsys, argv):
    out = tmp_path / "never"
    assert main(["run", "--geometry", "riverbed", *argv, "--out", str(out)]) == 2
    assert not out.exists()
    assert capsys.readouterr().err
