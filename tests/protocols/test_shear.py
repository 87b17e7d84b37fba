"""Shear runs end at real MS packings: force balance on every grain and on the plate, the stress carried
across a horizontal plane, the virial stress ratio; determinism by seed; dt independence; caps."""

import functools

import numpy as np
import pytest

from grainshear.engine.integrate import Simulation
from grainshear.model.geometry import get_geometry
from grainshear.params import ShearParams
from grainshear.protocols import prepare_packing, run_once, shear_to_ms


@functools.cache
def sheared(dim, L, sigma, seed):
    params = ShearParams(dim=dim, L=L, sigma=sigma)
    prep = prepare_packing(params, seed)
    assert prep.converged
    res = shear_to_ms(prep.packing, params, seed=seed)
    assert res.status == "ms"
    return params, res


def engine_at(packing, params):
    return Simulation(packing, get_geometry("shear").engine_config(params, packing, driven=True))


def pairs(sim):
    for i in range(sim.N):
        for k in range(sim.nb_start[i], sim.nb_start[i + 1]):
            yield i, int(sim.nb_j[k]), sim.nb_img[k]


def pair_force(sim, i, j, img):
    """(r_ij, force on i from j) of a listed pair, zero force if not in contact."""
    r = sim.x[i] - sim.x[j]
    r[0] -= img[0] * sim.L
    if sim.dim == 3:
        r[2] -= img[1] * sim.L
    d = np.sqrt(r @ r)
    dij = 0.5 * (sim.diam[i] + sim.diam[j])
    if d >= dij:
        return r, np.zeros_like(r)
    return r, sim.config.K * (dij / d - 1.0) * r / d


CASES = [(2, 7, 0.1, 1), (2, 8, 0.05, 2), (3, 4, 0.08, 1)]


@pytest.mark.parametrize(("dim", "L", "sigma", "seed"), CASES)
def test_final_packing_is_force_balanced(dim, L, sigma, seed):
    params, res = sheared(dim, L, sigma, seed)
    sim = engine_at(res.final, params)
    F_tol = params.F_tol
    # every grain: |net force| below F_tol, as the stopping rule demands (re-evaluated from the saved file,
    # so this also checks that the packing round-trips)
    assert np.sqrt((sim.grain_forces**2).sum(axis=1)).max() < F_tol
    # plate: contact force of the grains = -F_ext to F_tol (the rule tests the total)
    F_ext = sim.plate_ext
    assert np.abs(sim.plate_contact_force + F_ext).max() < F_tol
    # floor: the grains push it with +F_ext; every grain's residual adds up, so N F_tol
    assert np.abs(sim.floor_contact_force - F_ext).max() < sim.N * F_tol
    assert np.abs(F_ext[1]) == pytest.approx(L ** (dim - 1))


@pytest.mark.parametrize(("dim", "L", "sigma", "seed"), CASES)
def test_contacts_across_a_plane_carry_tau_and_p(dim, L, sigma, seed):
    params, res = sheared(dim, L, sigma, seed)
    sim = engine_at(res.final, params)
    y_mid = 0.5 * sim.plate_pos[1]
    total = np.zeros(dim)
    n_cross = 0
    for i, j, img in pairs(sim):
        if j >= sim.N:
            continue
        yi, yj = sim.x[i, 1], sim.x[j, 1]
        if (yi - y_mid) * (yj - y_mid) < 0:
            _, f_on_i = pair_force(sim, i, j, img)
            # force from the part above onto the part below
            total += -f_on_i if yi > y_mid else f_on_i
            n_cross += 1
    A = L ** (dim - 1)
    assert n_cross >= L  # the plane really cuts the packing
    expect = np.zeros(dim)
    expect[0], expect[1] = sigma * A, -A
    # the grains above the plane are each balanced to F_tol: the sum over them is exact to N F_tol
    assert np.abs(total - expect).max() < sim.N * params.F_tol


@pytest.mark.parametrize(("dim", "L", "sigma", "seed"), CASES)
def test_virial_stress_ratio_is_minus_sigma(dim, L, sigma, seed):
    params, res = sheared(dim, L, sigma, seed)
    sim = engine_at(res.final, params)
    s = np.zeros((dim, dim))
    for i, j, img in pairs(sim):
        if j >= sim.N:
            continue
        r, f = pair_force(sim, i, j, img)
        s += np.outer(r, f)
    V = L ** (dim - 1) * (sim.plate_pos[1] - 1.0)
    s /= V
    # grain-grain contacts only: the half layers next to the walls are missing, an O(1/L) effect (the
    # height is ~L): sigma_yy = p = 1 and sigma_xy/sigma_yy = -Sigma to within a few / L
    assert s[1, 1] == pytest.approx(1.0, abs=2.0 / L)
    assert s[0, 1] / s[1, 1] == pytest.approx(-sigma, abs=2.0 * sigma / L)
    assert s[0, 1] == pytest.approx(s[1, 0], abs=1e-6)  # torque balance at MS


def test_same_seed_same_bits_different_seed_different_packing():
    params = ShearParams(dim=2, L=6, sigma=0.1)
    a = run_once(params, 11)
    b = run_once(params, 11)
    c = run_once(params, 12)
    assert a.final.equals(b.final) and a.initial.equals(b.initial)
    assert a.gamma_ms == b.gamma_ms and a.steps == b.steps
    assert not np.array_equal(a.initial.pos, c.initial.pos)


def test_dt_halved_same_gamma_ms():
    p1 = ShearParams(dim=2, L=7, sigma=0.1)
    p2 = p1.replace(dt_factor=0.05)
    prep = prepare_packing(p1, 1)
    g1 = shear_to_ms(prep.packing, p1).gamma_ms
    g2 = shear_to_ms(prep.packing, p2).gamma_ms
    # the spec measured < 1e-8 at L = 10; the issue asks 1e-6 relative on a small case
    assert g2 == pytest.approx(g1, rel=1e-6)


def test_a_preparation_with_its_own_dt_and_finish_is_that_preparation_bit_for_bit():
    """prepare_dt_factor and prepare_finish: the preparation is the one dt_factor and finish would give, and
    the drive keeps its own (here the fast drive on the spec's preparation)."""
    spec = ShearParams(dim=2, L=6, sigma=0.1)
    mixed = spec.replace(dt_factor=0.4, finish="fire", prepare_dt_factor=0.1, prepare_finish="damped")
    a, b = prepare_packing(spec, 5), prepare_packing(mixed, 5)
    assert a.packing.equals(b.packing) and a.steps == b.steps
    fast = run_once(mixed, 5)
    assert fast.initial.equals(a.packing)
    assert fast.steps == shear_to_ms(a.packing, spec.replace(dt_factor=0.4, finish="fire")).steps
    assert fast.steps < shear_to_ms(a.packing, spec).steps  # the larger time step took fewer steps


def test_strain_cap_censors_with_strain_so_far():
    params, res = sheared(2, 7, 0.1, 1)
    assert not res.censored and res.converged
    capped = shear_to_ms(res.initial, params.replace(strain_cap=0.5 * res.gamma_ms))
    assert capped.censored and capped.status == "strain_cap" and not capped.converged
    assert 0.5 * res.gamma_ms <= capped.gamma_ms < res.gamma_ms


def test_step_caps_censor_and_flag_unconverged_preparation():
    params, res = sheared(2, 7, 0.1, 1)
    short = shear_to_ms(res.initial, params.replace(max_steps_shear=res.steps // 2))
    assert short.censored and short.status == "step_cap" and short.steps == res.steps // 2
    prep = prepare_packing(params.replace(max_steps_prepare=1000), 1)
    assert not prep.converged and prep.steps == 1000
    r = run_once(params.replace(max_steps_prepare=1000), 1)
    assert r.status == "prepare_cap" and not r.censored  # no observation: counted apart, not censored


def test_result_fields_and_phi(small_packing):
    _params, res = sheared(2, 7, 0.1, 1)
    d = res.to_dict()
    for key in ("gamma_ms", "censored", "steps", "wall_seconds", "plate_initial", "plate_final", "phi_ms"):
        assert key in d
    assert d["plate_initial"][1] == res.initial.plate_pos[1]
    assert 0.75 < res.phi_ms < 0.9  # 2D bidisperse MS packings near jamming, with walls


def test_3d_small_box_L3_runs():
    params = ShearParams(dim=3, L=3, sigma=0.1)
    r = run_once(params, 4)
    assert r.status in ("ms", "strain_cap")
    assert r.final.pos.shape == (27, 3)


def test_numerical_blow_up_raises_naming_the_step():
    from grainshear.errors import PhysicsWarning, SimulationError

    # Gamma = 0 and dt ten times the spec's: the compression overshoots until two grains overlap by more than
    # half a diameter (or the plate passes a grain); the engine must stop and say when, not return garbage
    with pytest.warns(PhysicsWarning):
        params = ShearParams(dim=2, L=6, dt_factor=1.0, Gamma=0.0, kappa=1000.0)
    with pytest.raises(SimulationError, match=r"at step \d+"):
        prepare_packing(params, 3)
