"""Frictional grains (grainshear.engine.friction): energy, objectivity, history through rebuilds and files,
the MS test with torques, and friction 0 as the frictionless engine.

Tolerances come from the integrator: velocity Verlet conserves energy to O(dt^2), so halving dt must cut
the energy error about four times; rigid motions are exact up to round-off (1e-12 relative).
"""

import dataclasses
import functools
import itertools

import numpy as np
import pytest

from grainshear.engine.config import EngineConfig
from grainshear.engine.friction import FrictionalSimulation, simulation_for
from grainshear.engine.integrate import Simulation
from grainshear.errors import ParameterError
from grainshear.model.geometry import get_geometry
from grainshear.model.state import Packing
from grainshear.params import RiverbedParams, ShearParams, fast_settings
from grainshear.protocols import prepare_packing, shear_to_ms
from grainshear.sweep.spec import task_id

K = 1000.0


@functools.cache
def _prepared(dim: int, L: int, seed: int = 1) -> Packing:
    params = ShearParams(
        dim=dim, L=L, **fast_settings("shear", dim, preparation="fast" if dim == 2 else "fire")
    )
    return prepare_packing(params, seed).packing


def _config(packing, dt_factor=0.1, mu=10.0, B=0.0, plate_ext=None, **kw) -> EngineConfig:
    dim = packing.dim
    return EngineConfig(
        K=K, law="inverse", floor="frozen_lattice", B_i=np.full(packing.N, B), dt=dt_factor * K**-0.5,
        skin=0.2, F_tol=1e-8, v_tol=1e-8, n_check=100,
        plate_ext=np.zeros(dim) if plate_ext is None else plate_ext, plate_B=B, friction=mu, **kw,
    )  # fmt: skip


def _stirred(packing: Packing, v_scale: float, seed: int = 0) -> Packing:
    """The packing with random grain velocities and spins of size ~ v_scale."""
    rng = np.random.default_rng(seed)
    p = packing.copy()
    p.vel = v_scale * rng.standard_normal(p.vel.shape)
    p.omega = 2 * v_scale * rng.standard_normal((p.N, 1 if p.dim == 2 else 3))
    return p


def _energy(sim: FrictionalSimulation) -> float:
    """Kinetic + contact energy + the potential -F_ext . X_plate of the constant load on the plate."""
    return sim.kinetic_energy() + sim.potential_energy() - float(sim.plate_ext @ sim.plate_pos)


def _load(packing) -> np.ndarray:
    """The preparation's load on the plate: p (L D)^(d-1) downwards, so that the packing stays packed."""
    ext = np.zeros(packing.dim)
    ext[1] = -(packing.L ** (packing.dim - 1))
    return ext


def _energy_error(packing, dt_factor, t_end, mu):
    sim = FrictionalSimulation(
        packing, _config(packing, dt_factor=dt_factor, mu=mu, plate_ext=_load(packing))
    )
    n = int(round(t_end / sim.config.dt))
    E0 = _energy(sim)
    errs = []
    for _ in range(20):
        sim.run(n // 20, check=False)
        errs.append(abs(_energy(sim) - E0))
    return max(errs), E0, sim


@pytest.mark.parametrize(("dim", "L"), [(2, 6), (3, 4)])
def test_energy_conserved_to_dt2_when_nothing_slides(dim, L):
    """Drag off, mu = 10: no contact slides, and kinetic (translational and rotational) plus normal and
    tangential spring energy is conserved to O(dt^2): halving dt cuts the largest error about 4 times."""
    # small enough that no contact opens or slides (weak contacts would, at larger amplitudes)
    packing = _stirred(_prepared(dim, L), 2e-4 if dim == 2 else 1e-4)
    errs = []
    for f in (0.2, 0.1, 0.05):
        err, E0, sim = _energy_error(packing, f, 1.0, 10.0)
        assert sim.frictional_work == 0.0
        errs.append(err)
    assert errs[-1] < 1e-4 * E0
    for a, b in itertools.pairwise(errs):
        assert 3.0 < a / b < 5.5, errs


def test_spring_energy_is_part_of_the_balance():
    """The tangential springs hold energy during the run: leaving them out breaks the balance by far more
    than the O(dt^2) error (so the test above could fail)."""
    packing = _stirred(_prepared(2, 6), 2e-4)
    sim = FrictionalSimulation(packing, _config(packing, dt_factor=0.05, plate_ext=_load(packing)))
    E0 = _energy(sim)
    sim.run(400, check=False)
    spring = sim.contact_energies()[1]
    assert spring > 100 * abs(_energy(sim) - E0)


@pytest.mark.parametrize(("dim", "L"), [(2, 6), (3, 3)])
def test_sliding_dissipates_the_frictional_work(dim, L):
    """Drag off, mu = 0.05 and grains stirred hard enough that contacts slide: the energy lost equals the
    work against the Coulomb limit (mu F_n times the slip), to the integrator's error: halving dt cuts the
    mismatch by more than 4 (measured 7-8; 3e-3 of the work at dt_factor 0.1)."""
    packing = _stirred(_prepared(dim, L), 3e-2)
    mism = []
    for f in (0.1, 0.05):
        sim = FrictionalSimulation(packing, _config(packing, dt_factor=f, mu=0.05, plate_ext=_load(packing)))
        E0, K0 = _energy(sim), sim.kinetic_energy()
        sim.run(int(round(0.5 / sim.config.dt)), check=False)
        W = sim.frictional_work
        assert W > 0.1 * K0
        mism.append(abs(E0 - _energy(sim) - W) / W)
    assert mism[-1] < 1e-3
    assert mism[0] / mism[-1] > 4


def _free_cluster(dim: int, L: int, box: float = 16.0) -> Packing:
    """The grains of a prepared packing, without plate and floor, in the middle of a wide periodic box."""
    p = _prepared(dim, L)
    pos = p.unwrapped_pos().copy()
    pos[:, 0] += 0.5 * box - pos[:, 0].mean()
    pos[:, 1] += 0.5 * box
    if dim == 3:
        pos[:, 2] += 0.5 * box - pos[:, 2].mean()
    bx = np.zeros(dim)
    bx[0] = box
    if dim == 3:
        bx[2] = box
    return Packing(
        pos=pos, vel=p.vel, diam=p.diam, mass=p.mass, box=bx, plate_pos=np.zeros(dim), plate_vel=np.zeros(dim),
        plate_offsets=np.zeros((0, dim)), floor_pos=np.zeros((0, dim)),
    )  # fmt: skip


def _with_history(dim, L):
    """A free cluster whose contacts carry tangential stretches (stirred, run 200 steps)."""
    c = _stirred(_free_cluster(dim, L), 1e-2, seed=3)
    sim = FrictionalSimulation(c, _config(c, mu=0.3))
    sim.run(20, check=False)
    p = sim.packing()
    assert p.contacts[0].shape[0] > 10
    return p


def _rotation(dim):
    if dim == 2:
        a = 0.7
        return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    q, _ = np.linalg.qr(np.random.default_rng(5).standard_normal((3, 3)))
    return q * np.sign(np.linalg.det(q))


def _moved(p: Packing, R, shift) -> Packing:
    """The packing rotated by R about its centre of mass and translated by ``shift`` (then wrapped)."""
    q = p.copy()
    X = p.unwrapped_pos()
    c = X.mean(axis=0)
    X = (X - c) @ R.T + c + shift
    q.pos, q.image = X.copy(), np.zeros_like(p.image)
    q.vel = p.vel @ R.T
    if p.dim == 3:
        q.omega = p.omega @ R.T
    pairs, keys, xi = p.contacts
    q.contacts = (pairs, np.zeros_like(keys), xi @ R.T)
    return q


def _one_step_forces(p: Packing):
    sim = FrictionalSimulation(p, _config(p, mu=0.3))
    sim.run(1, check=False)
    return sim.F[: p.N].copy(), sim.T.copy(), np.abs(sim.F[: p.N]).max()


@pytest.mark.parametrize(("dim", "L"), [(2, 5), (3, 3)])
def test_forces_objective_under_rigid_motion_and_wrap(dim, L):
    """A rigid rotation and translation of a cluster (velocities, spins and tangential stretches rotated
    with it) rotates forces and torques with it; a translation across the periodic edge changes nothing."""
    p = _with_history(dim, L)
    F0, T0, scale = _one_step_forces(p)
    # round-off: positions of size |x| carry eps |x|, which the springs (K) turn into force errors
    tol = 50 * K * np.finfo(float).eps * np.abs(p.pos).max()
    R = _rotation(dim)
    F1, T1, _ = _one_step_forces(_moved(p, R, np.full(dim, 0.37)))
    np.testing.assert_allclose(F1, F0 @ R.T, rtol=0, atol=tol)
    np.testing.assert_allclose(T1, T0 if dim == 2 else T0 @ R.T, rtol=0, atol=tol)
    # the cluster straddling the periodic edge along x (and z): wrapped images, same forces
    shift = np.zeros(dim)
    shift[0] = 0.5 * p.L
    if dim == 3:
        shift[2] = 0.5 * p.L
    F2, T2, _ = _one_step_forces(_moved(p, np.eye(dim), shift))
    np.testing.assert_allclose(F2, F0, rtol=0, atol=tol)
    np.testing.assert_allclose(T2, T0, rtol=0, atol=tol)
    assert tol < 1e-9 * scale


def test_rotation_test_can_fail():
    """Rotating the positions but not the tangential stretches changes the forces: the check above sees it."""
    p = _with_history(2, 5)
    F0, _, scale = _one_step_forces(p)
    R = _rotation(2)
    q = _moved(p, R, np.zeros(2))
    q.contacts = (q.contacts[0], q.contacts[1], p.contacts[2])
    F1, _, _ = _one_step_forces(q)
    assert np.abs(F1 - F0 @ R.T).max() > 1e-6 * scale


def _driven(dim, L, mu=0.3, sigma=0.8):
    p = _prepared(dim, L)
    params = ShearParams(dim=dim, L=L, sigma=sigma, friction=mu)
    cfg = get_geometry("shear").engine_config(params, p, driven=True)
    return p, cfg


@pytest.mark.parametrize(("dim", "L"), [(2, 6), (3, 3)])
def test_packing_file_continues_bit_for_bit(dim, L, tmp_path):
    """A frictional state saved as a packing and loaded continues exactly as the packing in memory does,
    and as the uninterrupted run to round-off (the rebuilt list sums in another order); a checkpointed
    state (get_state / set_state) continues bit for bit."""
    p, cfg = _driven(dim, L)
    a = FrictionalSimulation(p, cfg)
    a.run(3000, check=False)
    assert a.rebuilds > 0  # the history went through list rebuilds and wraps
    snap = a.packing()
    assert snap.contacts[0].shape[0] > 0
    snap.to_npz(tmp_path / "p.npz")
    back = Packing.from_npz(tmp_path / "p.npz")
    assert back.equals(snap)
    b, c = FrictionalSimulation(snap, cfg), FrictionalSimulation(back, cfg)
    d = FrictionalSimulation(p, cfg)
    d.set_state(a.get_state())
    for s in (a, b, c, d):
        s.run(2000, check=False)
    pb, pc, pa, pd = b.packing(), c.packing(), a.packing(), d.packing()
    assert pb.equals(pc)
    assert pa.equals(pd)
    np.testing.assert_allclose(pb.pos, pa.pos, rtol=0, atol=1e-9)
    np.testing.assert_allclose(pb.omega, pa.omega, rtol=0, atol=1e-9)


def test_history_lost_on_reload_would_show():
    """Reloading without the tangential stretches continues differently: the check above can fail."""
    p, cfg = _driven(2, 6)
    a = FrictionalSimulation(p, cfg)
    a.run(3000, check=False)
    snap = a.packing()
    snap.contacts = None
    b = FrictionalSimulation(snap, cfg)
    a.run(2000, check=False)
    b.run(2000, check=False)
    assert np.abs(b.packing().pos - a.packing().pos).max() > 1e-6


def test_ms_state_balances_torques():
    """A frictional run's MS packing has every grain's force and torque / radius below F_tol (the MS test
    includes torques), and reloading it gives back that balance."""
    params = ShearParams(dim=2, L=6, sigma=0.1, friction=0.3)
    prep = prepare_packing(params, 2)
    assert prep.converged
    res = shear_to_ms(prep.packing, params, 2)
    assert res.status == "ms"
    sim = FrictionalSimulation(res.final, get_geometry("shear").engine_config(params, res.final, True))
    _pairs, _keys, xi = res.final.contacts
    # tangential forces carry load (k_t |xi| up to ~1e-2 p D), yet each grain's torque is balanced
    assert (np.sqrt((xi**2).sum(axis=1)) * params.kt_ratio * K).max() > 1e-4
    assert sim.residual() < params.F_tol


def test_friction_zero_is_the_frictionless_engine():
    """friction = 0 builds the frictionless Simulation, and leaves run ids as they were (the ids of runs
    made before friction existed: the value from the commit before it)."""
    p, cfg = _driven(2, 5, mu=0.3)
    assert type(simulation_for(p, dataclasses.replace(cfg, friction=0.0))) is Simulation
    assert type(simulation_for(p, cfg)) is FrictionalSimulation
    assert task_id(ShearParams(L=5, sigma=0.1, dim=3).to_dict(), 3) == "9a152edc9823f825"
    assert task_id(ShearParams(L=5, sigma=0.1, dim=3, friction=0.0).to_dict(), 3) == "9a152edc9823f825"
    assert task_id(ShearParams(L=5, sigma=0.1, dim=3, friction=0.1).to_dict(), 3) != "9a152edc9823f825"
    # and checkpoint identities (a checkpoint written before friction existed still matches)
    from grainshear.protocols.checkpoint import identity

    p = ShearParams(L=5)
    initial = get_geometry("shear").initial_packing(p, 1)
    assert identity("shear", p.to_dict(), 1, initial) == "a43369c93e8443db97f35d023285e718"


@pytest.mark.parametrize(
    ("kw", "name"),
    [
        ({"friction": -0.1}, "friction"),
        ({"friction": float("nan")}, "friction"),
        ({"friction": 0.3, "kt_ratio": 0.0}, "kt_ratio"),
        ({"friction": 0.3, "kt_ratio": 1.5}, "kt_ratio"),
        ({"friction": 0.3, "rot_drag": -1.0}, "rot_drag"),
        ({"kt_ratio": 0.5}, "kt_ratio"),
    ],
)
def test_bad_friction_parameters_are_refused(kw, name):
    with pytest.raises(ParameterError, match=name):
        ShearParams(L=5, **kw)


def test_riverbed_friction_takes_either_floor():
    """The riverbed's default flat no-slip floor and the frozen lattice both take friction (the flat floor's
    rolling rule: tests/engine/test_friction_floor.py), with either finish (tests/engine/test_friction_fire.py)."""
    for floor in ("flat_noslip", "frozen_lattice"):
        assert RiverbedParams(L=10, friction=0.3, floor=floor).friction == 0.3
        assert RiverbedParams(L=10, friction=0.3, floor=floor, finish="fire").finish == "fire"
    assert ShearParams(L=5, friction=0.3, floor="flat_noslip").floor == "flat_noslip"


def test_riverbed_body_forces_and_ms():
    """The riverbed's body forces (gravity, the flow's drag) act on frictional grains as on frictionless ones:
    at mu = 1e-9 the forces after one step are the frictionless engine's to within mu F_n; and a frictional
    bed driven at Sigma' = 0.3 reaches MS with every torque balanced."""
    params = RiverbedParams(L=8, sigma=0.3, floor="frozen_lattice", friction=0.3)
    prep = prepare_packing(params, 1)
    assert prep.converged
    geom = get_geometry("riverbed")
    p = prep.packing.copy()
    p.contacts, p.omega = None, None
    cfg = geom.engine_config(params, p, True)
    a = FrictionalSimulation(p, dataclasses.replace(cfg, friction=1e-9))
    b = Simulation(p, dataclasses.replace(cfg, friction=0.0))
    a.run(1, check=False)
    b.run(1, check=False)
    np.testing.assert_allclose(a.grain_forces, b.grain_forces, rtol=0, atol=1e-7)
    assert np.abs(b.grain_forces).max() > 1e-3  # the flow's drag is on
    res = shear_to_ms(prep.packing, params, 1)
    assert res.status == "ms"
    sim = FrictionalSimulation(res.final, geom.engine_config(params, res.final, True))
    assert sim.residual() < params.F_tol


def test_incremental_protocol_carries_the_history():
    """Sigma raised in steps on a frictional packing: one step is the single-step run bit for bit; on a path
    of three, each step starts from the previous step's packing with its contact stretches and ends at MS
    with every grain's force and torque balanced."""
    from grainshear.protocols.incremental import incremental_to_ms, step_params

    params = ShearParams(dim=2, L=6, friction=0.3, sigma=0.3)
    prep = prepare_packing(params, 2).packing
    single = shear_to_ms(prep, params, 2)
    one = incremental_to_ms(prep, params.replace(protocol="incremental", sigma_step=0.3), 2)
    assert one.value == single.value and one.steps == single.steps
    for name in ("pos", "vel", "image", "plate_pos", "omega", "theta"):
        assert np.array_equal(getattr(one.final, name), getattr(single.final, name)), name
    for a, b in zip(one.final.contacts, single.final.contacts):
        assert np.array_equal(a, b)
    path = incremental_to_ms(prep, params.replace(protocol="incremental", sigma_step=0.1), 2)
    assert [s.sigma for s in path.increments] == [0.1, 0.2, 0.3]
    for s in path.increments:
        assert s.status == "ms" and s.final.contacts[0].shape[0] > 0
        sim = FrictionalSimulation(
            s.final, get_geometry("shear").engine_config(step_params(params, s.sigma), s.final, True)
        )
        assert sim.residual() < params.F_tol


def _contact_map(sim):
    pairs, keys, xi = sim.contacts()
    return {(int(i), int(j), int(a), int(b)): tuple(x) for (i, j), (a, b), x in zip(pairs, keys, xi)}


def test_rebuild_and_wrap_keep_every_stretch():
    """A flowing frictional run, caught when some grain has drifted across the periodic edge since the last
    list build: a rebuild now wraps it (a new image, a new list) and carries every contact's stretch by its
    key, exactly."""
    p, cfg = _driven(2, 6, sigma=2.0)
    sim = FrictionalSimulation(p, cfg)
    sim.run(500, check=False)
    for _ in range(3000):
        sim.run(2, check=False)
        out = (sim.x[: sim.N, 0] < 0) | (sim.x[: sim.N, 0] >= sim.L)
        if out.any():
            break
    assert out.any()
    before, image0 = _contact_map(sim), sim.image.copy()
    sim.rebuild()
    assert (sim.image[out, 0] != image0[out, 0]).all() and len(before) > 20
    assert _contact_map(sim) == before
