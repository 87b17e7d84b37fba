"""The time loop: energy conservation without damping (error ~ dt^2), exponential decay of a damped grain,
and plate dynamics of a free plate."""

import numpy as np
import pytest

from grainshear.engine.integrate import Simulation
from tests.conftest import make_config, make_packing


def compressed_cluster(dim, L, seed):
    """Grains on a jittered lattice, slightly compressed (overlaps ~1e-2 D), with random velocities,
    between a frozen floor and a free (unforced) plate."""
    rng = np.random.default_rng(seed)
    s = np.arange(L) + 0.5
    layers = 4
    if dim == 2:
        gx, gy = np.meshgrid(s, np.arange(layers) * 0.97 + 1.0, indexing="ij")
        pos = np.column_stack([gx.ravel(), gy.ravel()])
        floor = np.column_stack([s, np.zeros(L)])
    else:
        gx, gy, gz = np.meshgrid(s, np.arange(layers) * 0.97 + 1.0, s, indexing="ij")
        pos = np.column_stack([gx.ravel(), gy.ravel(), gz.ravel()])
        a, b = np.meshgrid(s, s, indexing="ij")
        floor = np.column_stack([a.ravel(), np.zeros(L * L), b.ravel()])
    pos = pos * np.where(np.arange(dim) == 1, 1.0, 0.99) + rng.normal(0, 0.01, pos.shape)
    pos[:, 0] %= L
    if dim == 3:
        pos[:, 2] %= L
    plate = floor.copy()
    p = make_packing(pos, np.ones(len(pos)), L, plate=plate, floor=floor, vel=rng.normal(0, 0.05, pos.shape))
    p.plate_pos[1] = pos[:, 1].max() + 0.98
    return p


def energy_drift(dim, dt, law="inverse", t_total=20.0):
    p = compressed_cluster(dim, 6 if dim == 2 else 4, seed=3)
    sim = Simulation(p, make_config(p.N, dim, Gamma=0.0, dt=dt, law=law))
    E0 = sim.kinetic_energy() + sim.potential_energy()
    worst = 0.0
    n_blocks = 200
    for _ in range(n_blocks):
        sim.run(int(round(t_total / dt / n_blocks)), check=False)
        worst = max(worst, abs(sim.kinetic_energy() + sim.potential_energy() - E0))
    return worst / E0, sim


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("law", ["inverse", "linear"])
def test_energy_conserved_without_damping_and_error_scales_as_dt2(dim, law):
    dt0 = 0.1 / np.sqrt(1000.0)
    dts = np.array([dt0, dt0 / 2, dt0 / 4])
    errs = []
    for dt in dts:
        e, sim = energy_drift(dim, dt, law)
        errs.append(e)
        assert sim.rebuilds > 0  # grains moved across list rebuilds
    # velocity Verlet is symplectic: a bounded energy error of order (omega dt)^2 ~ 1e-2 at dt = 0.1/omega
    assert errs[0] < 1e-2
    # second order: the error ~ dt^2. Contact onsets (the force's kink at r = D_ij) make each error noisy
    # (single halvings give ratios 3..6), so fit the slope over three dt: 2 within +-0.5
    slope = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    assert 1.5 < slope < 2.5


@pytest.mark.parametrize("dim", [2, 3])
def test_damped_grain_decays_exponentially(dim):
    pos = np.full((1, dim), 5.0)
    v0 = np.zeros((1, dim))
    v0[0, 0] = 1.0
    v0[0, 1] = 0.3
    v0[0, -1] = -0.5
    p = make_packing(pos, [1.4], 10.0, vel=v0)
    B = 5.0
    dt = 0.1 / np.sqrt(1000.0)
    sim = Simulation(p, make_config(1, dim, Gamma=B, dt=dt))
    m = p.mass[0]
    n = 2000
    sim.run(n, check=False)
    t = n * dt
    exact = v0[0] * np.exp(-B * t / m)
    # the half-implicit step multiplies v by exactly (1 - c)/(1 + c), c = B dt/(2m) ...
    c = B * dt / (2 * m)
    assert np.allclose(sim.v[0], v0[0] * ((1 - c) / (1 + c)) ** n, rtol=1e-12, atol=0)
    # ... = exp(-2c - 2c^3/3 - ...): over n steps the relative error from exp(-B t/m) is n 2c^3/3 (9e-5 here)
    err = np.abs(sim.v[0] / exact - 1).max()
    assert err < 1.01 * n * 2 * c**3 / 3
    # and x advances by dt v_half = dt (1 - c) v_k: summed, x - x0 = v0 (m/B)(1 - c^2)(1 - q^n), q = (1-c)/(1+c),
    # which is the continuum v0 (m/B)(1 - exp(-B t/m)) to relative order c^2 (1.6e-5 here)
    disp = sim.packing().unwrapped_pos()[0] - pos[0]
    q = (1 - c) / (1 + c)
    assert np.allclose(disp, v0[0] * m / B * (1 - c**2) * (1 - q**n), rtol=1e-10)
    assert np.allclose(disp, v0[0] * m / B * (1 - np.exp(-B * t / m)), rtol=1.01 * c**2)


def test_free_plate_under_force_reaches_terminal_velocity():
    # a plate with no grains nearby, pulled by F_ext: terminal velocity F/(n B) per plate particle
    L = 5
    pos = np.array([[2.5, 1.0]])
    plate = np.column_stack([np.arange(L) + 0.5, np.zeros(L)])
    p = make_packing(pos, [1.0], L, plate=plate)
    p.plate_pos[1] = 20.0
    F_ext = np.array([0.3, -1.0]) * L
    sim = Simulation(p, make_config(1, 2, Gamma=5.0, plate_ext=F_ext))
    sim.run(20000, check=False)  # t = 63, relaxation time m/B = 0.2
    assert np.allclose(sim.plate_vel, F_ext / L / 5.0, rtol=1e-12)
