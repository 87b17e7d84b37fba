"""Frictional grains with the FIRE finish and the fast settings: the finish ends on an MS state (forces and
torques balanced), leaves each driven run's gamma_ms as the damped dynamics gives it (the tail's verified
prediction), and a checkpointed frictional finish continues bit for bit, mid-attempt included (saved
stretches, rotations and list). The ensembles are validated in benchmarks/friction_ensembles.py."""

import numpy as np
import pytest

from grainshear.engine import kernels as kn
from grainshear.engine.friction import FrictionalSimulation
from grainshear.engine.kernels import fire as fr
from grainshear.model.geometry import get_geometry
from grainshear.params import RiverbedParams, ShearParams, fast_settings
from grainshear.protocols import prepare_packing, run_once, shear_to_ms
from grainshear.protocols.stages import finisher_for

MU = 0.5


def _advance(sim, runner, packing, max_steps=2_000_000, until=None):
    """Run blocks of 500 steps until a status other than RAN_OUT (or ``until(runner)`` is true)."""
    x0, y0 = packing.plate_pos[0], packing.plate_pos[1]
    status = kn.RAN_OUT
    while status == kn.RAN_OUT and sim.step < max_steps:
        status = runner.run(500, x0, y0, 10.0)
        if until is not None and until(runner):
            break
    return status


@pytest.mark.parametrize(("dim", "L", "sigma"), [(2, 6, 0.12), (3, 3, 0.10)])
def test_fire_finish_ends_on_a_frictional_ms_state(dim, L, sigma):
    """Preparation and driven stage with the FIRE finish: converged, FIRE took part, and the final packing,
    reloaded with its stretches, has every grain's |F| and |T| / a below F_tol."""
    params = ShearParams(dim=dim, L=L, sigma=sigma, friction=MU, finish="fire")
    for seed in (1, 2):
        res = run_once(params, seed)
        assert res.converged, res.status
        assert res.extras["fire_attempts"] >= 1
        sim = FrictionalSimulation(res.final, get_geometry("shear").engine_config(params, res.final, True))
        assert sim.residual() < params.F_tol
        assert np.abs(sim.omega).max() == 0.0  # FIRE's end point is at rest


def test_fire_finish_keeps_the_damped_gamma_ms():
    """On the same prepared packings the driven stage with the FIRE finish gives the damped dynamics'
    gamma_ms: FIRE's end point is accepted only within fire_verify (0.1 D) of the damped tail's predicted
    one, so gamma differs by at most about 2 fire_verify / plate height."""
    damped = ShearParams(dim=2, L=6, sigma=0.12, friction=MU)
    fire = damped.replace(finish="fire")
    for seed in range(1, 5):
        prep = prepare_packing(damped, seed)
        a = shear_to_ms(prep.packing, damped, seed)
        b = shear_to_ms(prep.packing, fire, seed)
        assert a.converged and b.converged
        bound = 2 * fire.fire_verify / prep.packing.plate_pos[1]
        assert abs(a.value - b.value) <= bound, (seed, a.value, b.value)


def test_a_checkpointed_frictional_finish_continues_bit_for_bit():
    """get_state / set_state of a FrictionalSimulation and its FireFinish, taken inside a FIRE attempt,
    continue exactly as the uninterrupted finish: positions, rotations, stretches and statistics."""
    params = ShearParams(dim=2, L=6, sigma=0.12, friction=MU, **fast_settings("shear", 2))
    prep = prepare_packing(params, 3)
    geom = get_geometry("shear")
    p0 = prep.packing

    def fresh():
        sim = FrictionalSimulation(p0, geom.engine_config(params, p0, True))
        return sim, finisher_for(sim, params, "shear")

    a, fa = fresh()
    # to inside a FIRE attempt (mode 1, a saved state held)
    _advance(a, fa, p0, until=lambda f: f.state[fr.S_MODE] != 0.0)
    assert fa.state[fr.S_MODE] != 0.0, "no FIRE attempt to checkpoint in"
    fa.run(7, p0.plate_pos[0], p0.plate_pos[1], 10.0)  # a few FIRE iterations in
    saved_sim, saved_fire = a.get_state(), fa.get_state()
    assert int(saved_fire["nb_start_s"][-1]) > 0  # the saved list with its stretches
    b, fb = fresh()
    b.set_state(saved_sim)
    fb.set_state(saved_fire)
    sa = _advance(a, fa, p0)
    sb = _advance(b, fb, p0)
    assert sa == sb == kn.MS_REACHED
    pa, pb = a.packing(), b.packing()
    assert pa.equals(pb)
    assert a.step == b.step and fa.stats == fb.stats


def test_fast_settings_take_friction():
    """--fast with friction: accepted in 2D, 3D and the riverbed, and a 2D run reaches MS."""
    assert ShearParams(dim=3, L=3, friction=MU, **fast_settings("shear", 3)).finish == "fire"
    assert RiverbedParams(L=10, friction=MU, **fast_settings("riverbed")).finish == "fire"
    res = run_once(ShearParams(dim=2, L=6, sigma=0.12, friction=MU, **fast_settings("shear", 2)), 1)
    assert res.converged
