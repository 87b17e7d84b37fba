"""Frictional grains on the flat no-slip floor: a touching grain's contact point is held at rest (it may
roll, not slide), by an impulse shared between translation and rotation that only removes kinetic energy;
a frictional bed reaches MS on it with the floor carrying the weight and the drag.

Tolerances: the constraint is exact up to round-off (1e-12 of the speeds involved); MS force balances to
N F_tol; a sliding disk (sphere) hitting the floor ends rolling at 2/3 (5/7) of its speed, exactly, since
nothing else acts along the floor.
"""

import functools

import numpy as np
import pytest

from grainshear.engine.config import EngineConfig
from grainshear.engine.friction import FrictionalSimulation, inertia_factor
from grainshear.engine.kernels import friction as fk
from grainshear.model.geometry import get_geometry
from grainshear.model.state import Packing
from grainshear.params import RiverbedParams
from grainshear.protocols import prepare_packing, shear_to_ms

RB = get_geometry("riverbed")
K = 1000.0


def _contact_point_speed(sim) -> np.ndarray:
    """(N, 1 or 2) tangential velocity of each grain's lowest point, v + w x (-a e_y): x (and z)."""
    a = 0.5 * sim.diam[: sim.N]
    if sim.dim == 2:
        return (sim.v[:, 0] + a * sim.omega[:, 0])[:, None]
    return np.stack([sim.v[:, 0] + a * sim.omega[:, 2], sim.v[:, 2] - a * sim.omega[:, 0]], axis=1)


def _lone_grain(dim: int, v0: np.ndarray) -> FrictionalSimulation:
    """One grain (D = m = 1) resting on the flat floor under gravity at its equilibrium overlap, given the
    velocity v0 and no spin."""
    box = np.zeros(dim)
    box[0] = 10.0
    if dim == 3:
        box[2] = 10.0
    pos = np.full((1, dim), 3.0)
    pos[0, 1] = 0.5 * (1.0 - 1.0 / K)  # K (1 - 2 y / D) = m g
    p = Packing(
        pos=pos, vel=v0.reshape(1, dim).copy(), diam=np.ones(1), mass=np.ones(1), box=box,
        plate_pos=np.zeros(dim), plate_vel=np.zeros(dim), plate_offsets=np.zeros((0, dim)),
        floor_pos=np.zeros((0, dim)), meta={"geometry": "riverbed"},
    )  # fmt: skip
    cfg = EngineConfig(
        K=K, law="linear", floor="flat_noslip", B_i=np.zeros(1), dt=0.1 * K**-0.5, skin=0.2, F_tol=1e-8,
        v_tol=1e-8, n_check=100, plate_ext=np.zeros(dim), plate_B=0.0, gravity=1.0, friction=0.3,
    )  # fmt: skip
    return FrictionalSimulation(p, cfg)


@pytest.mark.parametrize(("dim", "v0", "share"), [(2, [1.0, 0.0], 2 / 3), (3, [1.0, 0.0, -0.5], 5 / 7)])
def test_sliding_grain_ends_rolling(dim, v0, share):
    """A grain set sliding on the floor: the first kick brings its contact point to rest, leaving
    v = v0 / (1 + m a^2 / I) (2/3 for a disk, 5/7 for a sphere) and w = the rolling spin; from then on it
    rolls at that speed, its contact point at rest after every step and its kinetic energy constant."""
    v0 = np.array(v0)
    sim = _lone_grain(dim, v0)
    E_roll = 0.5 * share * float(v0 @ v0)  # (1/2) m v^2 (1 + m a^2 / I) share^2 = (1/2) m v0^2 share
    x0 = sim.x[0].copy()
    for _ in range(300):
        sim.run(1, check=False)
        assert sim.touch[0]
        assert np.abs(_contact_point_speed(sim)).max() < 1e-13
        tang = [0] if dim == 2 else [0, 2]
        np.testing.assert_allclose(sim.v[0, tang], share * v0[tang], rtol=0, atol=1e-12)
        assert sim.kinetic_energy() == pytest.approx(E_roll, rel=1e-9)
    # it rolled: the centre moved (about) share * v0 t along the floor
    t = 300 * sim.config.dt
    np.testing.assert_allclose(sim.x[0, tang] - x0[tang], share * v0[tang] * t, rtol=1e-3)
    assert np.abs(sim.omega).max() > 1.0  # a |w| = share |v0|


@pytest.mark.parametrize("dim", [2, 3])
def test_contact_point_impulse_only_removes_kinetic_energy(dim):
    """floor_roll_kernel on random velocities and spins: every touching grain's contact point ends at rest,
    the others are left as they were, and the kinetic energy falls by exactly sum u^2 / (2 (1/m + a^2/I))
    (never rises)."""
    rng = np.random.default_rng(dim)
    N = 50
    nrot = 1 if dim == 2 else 3
    diam = rng.choice([1.0, 1.4], N)
    mass = diam**dim
    inv_m, inv_I = 1.0 / mass, 1.0 / (inertia_factor(dim) * mass * diam**2)
    v = rng.standard_normal((N, dim))
    w = 3.0 * rng.standard_normal((N, nrot))
    touch = rng.random(N) < 0.5
    v_in, w_in = v.copy(), w.copy()

    def ke(v, w):
        return 0.5 * float((mass[:, None] * v**2).sum() + ((w**2).sum(axis=1) / inv_I).sum())

    class _S:  # what _contact_point_speed reads
        pass

    s = _S()
    s.N, s.dim, s.diam, s.v, s.omega = N, dim, diam, v_in, w_in
    u = _contact_point_speed(s)
    loss = 0.5 * ((u**2).sum(axis=1) / (inv_m + 0.25 * diam**2 * inv_I))[touch].sum()
    fk.floor_roll_kernel(v, w, diam, inv_m, inv_I, touch, N, dim)
    s.v, s.omega = v, w
    assert np.abs(_contact_point_speed(s)[touch]).max() < 1e-14 * np.abs(u).max() * 10
    assert np.array_equal(v[~touch], v_in[~touch]) and np.array_equal(w[~touch], w_in[~touch])
    assert loss > 1.0
    assert ke(v, w) == pytest.approx(ke(v_in, w_in) - loss, rel=1e-13)


@functools.cache
def _bed(L: int = 8, seed: int = 1, mu: float = 0.3):
    params = RiverbedParams(L=L, friction=mu)
    prep = prepare_packing(params, seed)
    assert prep.converged
    return params, prep.packing


def test_frictional_bed_reaches_ms_on_the_flat_floor():
    """A bed sedimented with mu = 0.3 on the flat floor and driven at Sigma' = 0.3 reaches MS with every
    grain's force and torque balanced; the floor holds the weight and takes the whole drag (to N F_tol), the
    tangential part through the rolling constraint of the grains touching it."""
    params, bed = _bed()
    params = params.replace(sigma=0.3)
    res = shear_to_ms(bed, params, 1)
    assert res.status == "ms" and res.delta_ms > 0
    sim = FrictionalSimulation(res.final, RB.engine_config(params, res.final, True))
    assert sim.residual() < params.F_tol
    N, tol = sim.N, sim.N * params.F_tol
    drag = (params.Gamma * (params.sigma / params.Gamma) * sim.x[:N, 1] / params.H).sum()  # B v0 y_i / H
    assert drag > 1.0
    assert sim.floor_contact_force[0] == pytest.approx(drag, abs=tol)
    assert sim.floor_contact_force[1] == pytest.approx(-res.final.mass.sum(), abs=tol)
    assert sim.touch.sum() >= 3


def test_grains_on_the_floor_roll_but_never_slide():
    """A frictional bed flowing well above onset (Sigma' = 1): after every step the contact point of every
    grain touching the floor is at rest (to round-off), while some of those grains roll."""
    params, bed = _bed()
    sim = FrictionalSimulation(bed, RB.engine_config(params.replace(sigma=1.0), bed, True))
    rolling = 0.0
    for _ in range(600):
        sim.run(1, check=False)
        t = sim.touch
        if t.any():
            scale = np.abs(sim.v[t]).max() + 1e-3
            assert np.abs(_contact_point_speed(sim)[t]).max() < 1e-13 * scale
            rolling = max(rolling, float((0.5 * sim.diam[: sim.N][t] * np.abs(sim.omega[t, 0])).max()))
    assert rolling > 1e-3  # touching grains do turn (and so translate): roll, not stuck
    assert np.abs(sim.v[~sim.touch, 0]).max() > 1e-2  # the bed flows


def test_measured_wall_force_balances_torques_and_takes_the_drag():
    """measure_packing of the frictional MS bed: the flat wall's tangential forces (those the rolling
    constraint exerts) leave every grain's contact torque balanced (torque_residual < F_tol) and add up to
    the bed's drag, which the engine's floor reaction also carries (to N F_tol)."""
    from grainshear.measure import measure_packing
    from grainshear.measure.contacts import find_contacts

    params, bed = _bed()
    params = params.replace(sigma=0.3)
    res = shear_to_ms(bed, params, 1)
    m = measure_packing(res.final)
    assert m["torque_residual"] < params.F_tol
    c = find_contacts(res.final)
    assert c.floor.n >= 3 and np.abs(c.floor.tangential_force).max() > 1e-3
    sim = FrictionalSimulation(res.final, RB.engine_config(params, res.final, True))
    # the wall's force on the grains is minus the grains' force on it
    assert -c.floor.force[:, 0].sum() == pytest.approx(sim.floor_contact_force[0], abs=sim.N * params.F_tol)
