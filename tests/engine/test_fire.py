"""The FIRE finish (engine/fire.py, engine/finish.py) and the fast settings: MS at the end, the damped part
bit for bit, gamma_ms of each run unchanged against the plain damped dynamics, the rejection path."""

import numpy as np
import pytest

from grainshear.engine import kernels as kn
from grainshear.engine.finish import FireFinish
from grainshear.engine.integrate import Simulation
from grainshear.model.geometry import get_geometry
from grainshear.params import PREPARATION_FIELDS, RiverbedParams, ShearParams, fast_settings
from grainshear.protocols import prepare_packing, shear_to_ms

SIGMA = 0.12


#: hundreds of simulations in all (minutes): the slow tier, which `make test` and CI run
pytestmark = pytest.mark.slow


def _driven_sim(packing, params):
    geom = get_geometry(params.geometry)
    return Simulation(packing, geom.engine_config(params, packing, driven=True))


def _advance(sim, runner, packing, max_steps=5_000_000):
    x0, y0 = packing.plate_pos[0], packing.plate_pos[1]
    status = kn.RAN_OUT
    while status == kn.RAN_OUT and sim.step < max_steps:
        status = runner.run(20_000, x0, y0, 10.0)
    return status


@pytest.fixture(scope="module")
def fast_packings():
    """Sigma = 0 MS packings of 2D L = 8 from the fast preparation (any MS packings do for these tests)."""
    p = ShearParams(dim=2, L=8, **fast_settings("shear", 2))
    return [prepare_packing(p, seed).packing for seed in range(50)]


def test_fire_ends_at_force_balance(fast_packings):
    """FIRE from a kicked state ends where every grain force and the plate's net force are below F_tol."""
    packing = fast_packings[0]
    p = ShearParams(dim=2, L=8, sigma=SIGMA)
    sim = _driven_sim(packing, p)
    rng = np.random.default_rng(3)
    sim.v[: sim.N] = 0.05 * rng.standard_normal(sim.v[: sim.N].shape)
    finish = FireFinish(sim, switch_F=1e9, steady=False)
    assert _advance(sim, finish, packing) == kn.MS_REACHED
    assert finish.stats["fire_attempts"] == 1 and finish.stats["fire_rejected"] == 0
    sim.compute_forces()  # forces recomputed from scratch at the final positions
    assert np.abs(sim.grain_forces).max() < p.F_tol
    assert np.linalg.norm(sim.plate_contact_force + sim.plate_ext) < p.F_tol
    assert np.abs(sim.v).max() == 0.0 and np.abs(sim.plate_vel).max() == 0.0


def test_damped_part_is_run_kernel_bit_for_bit(fast_packings):
    """With a switch limit never reached, the finish is the plain damped dynamics, to the last bit."""
    packing = fast_packings[1]
    p = ShearParams(dim=2, L=8, sigma=SIGMA)
    a, b = _driven_sim(packing, p), _driven_sim(packing, p)
    assert _advance(a, a, packing) == kn.MS_REACHED
    assert _advance(b, FireFinish(b, switch_F=1e-300), packing) == kn.MS_REACHED
    assert a.step == b.step
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.plate_pos, b.plate_pos)


def test_gamma_ms_unchanged_on_50_seeds(fast_packings):
    """The issue's test: on 50 seeds every gamma_ms changes by < 1e-4 relative, the mean by < its SEM, with
    the FIRE finish (the fast settings' driven stage), and at this Sigma also with larger_dt (dt_factor 0.4)."""
    base = ShearParams(dim=2, L=8, sigma=SIGMA)
    fire = base.replace(finish="fire")
    assert fire == base.replace(
        **{k: v for k, v in fast_settings("shear", 2, larger_dt=False).items() if k not in PREPARATION_FIELDS}
    )
    both = fire.replace(dt_factor=fast_settings("shear", 2, larger_dt=True)["dt_factor"])
    values, steps = [], []
    for packing in fast_packings:
        runs = [shear_to_ms(packing, p) for p in (base, fire, both)]
        assert all(r.status == "ms" for r in runs)
        values.append([r.value for r in runs])
        steps.append([r.steps for r in runs])
    values, steps = np.asarray(values), np.asarray(steps)
    plain = values[:, 0]
    sem = plain.std(ddof=1) / np.sqrt(len(plain))
    for k in (1, 2):
        rel = np.abs(values[:, k] - plain) / np.abs(plain)
        assert rel.max() < 1e-4, rel.max()
        assert abs(values[:, k].mean() - plain.mean()) < sem
    # and they are cheaper: the median run needs fewer steps
    med = np.median(steps, axis=0)
    assert med[1] < 0.9 * med[0] and med[2] < 0.5 * med[0], med


def test_rejected_attempts_fall_back_to_the_damped_dynamics(fast_packings):
    """With a verification nothing passes, every FIRE attempt is undone and the damped dynamics ends the run
    at its own MS packing."""
    packing = fast_packings[2]
    p = ShearParams(dim=2, L=8, sigma=SIGMA)
    ref = _driven_sim(packing, p)
    _advance(ref, ref, packing)
    g_ref = ref.plate_pos[0] - packing.plate_pos[0]
    sim = _driven_sim(packing, p)
    finish = FireFinish(sim, switch_F=1e-1, verify_tol=1e-300)
    assert _advance(sim, finish, packing) == kn.MS_REACHED
    st = finish.stats
    assert st["fire_attempts"] >= 1 and st["fire_rejected"] == st["fire_attempts"]
    assert sim.step > ref.step  # the rejected FIRE iterations are counted
    assert abs((sim.plate_pos[0] - packing.plate_pos[0]) - g_ref) < 1e-6 * abs(g_ref)


def test_fire_finish_same_bits_for_same_seed(fast_packings):
    p = ShearParams(dim=2, L=8, sigma=SIGMA, finish="fire")
    a = shear_to_ms(fast_packings[3], p)
    b = shear_to_ms(fast_packings[3], p)
    assert a.steps == b.steps
    np.testing.assert_array_equal(a.final.pos, b.final.pos)


@pytest.mark.parametrize(
    "params", [ShearParams(dim=3, L=4, sigma=0.1), RiverbedParams(L=10, sigma=0.3)], ids=["3d", "riverbed"]
)
def test_fast_settings_in_3d_and_riverbed(params):
    """3D simple shear and the riverbed (gravity, fluid drag, no-slip flat floor): the FIRE finish gives the
    same value to 1e-4 in fewer steps."""
    fast = params.replace(
        **{
            k: v
            for k, v in fast_settings(params.geometry, params.dim, larger_dt=False).items()
            if k not in PREPARATION_FIELDS
        }
    )
    for seed in (1, 2, 3):
        packing = prepare_packing(params.replace(**fast_settings(params.geometry, params.dim)), seed).packing
        r0 = shear_to_ms(packing, params)
        r1 = shear_to_ms(packing, fast)
        assert r0.status == r1.status == "ms"
        assert abs(r1.value - r0.value) < 1e-4 * abs(r0.value)
        assert r1.steps < r0.steps


@pytest.mark.parametrize(
    ("dim", "L"), [(2, 6), pytest.param(3, 4, marks=pytest.mark.slow)], ids=["2d-L6", "3d-L4"]
)
def test_fast_preparation_keeps_the_sigma0_ensemble(dim, L):
    """phi_ms, z (rattlers removed) and the fabric anisotropy of the Sigma = 0 ensemble, the spec's
    preparation against the fast one (pushed placement, FIRE), agree within 3.3 standard errors of their
    difference (40 seeds; the three quantities together fail by chance about once in 350); the fast one
    needs at most a third of the steps."""
    from grainshear.measure import measure_packing

    plain = ShearParams(dim=dim, L=L)
    fast = plain.replace(**fast_settings("shear", dim, preparation="fast"))
    assert fast.placement == "pushed"
    rows = {"plain": [], "fast": []}
    for seed in range(40):
        for name, p in (("plain", plain), ("fast", fast)):
            r = prepare_packing(p, seed)
            assert r.converged
            m = measure_packing(r.packing)
            rows[name].append((m["phi_ms"], m["z_nr"], m["Sigma_i_fabric"], r.steps))
    a, b = np.asarray(rows["plain"]), np.asarray(rows["fast"])
    for k in (0, 1, 2):
        se = np.hypot(a[:, k].std(ddof=1), b[:, k].std(ddof=1)) / np.sqrt(len(a))
        assert abs(a[:, k].mean() - b[:, k].mean()) < 3.3 * se, k
    assert np.median(b[:, 3]) < np.median(a[:, 3]) / 3


def test_fast_preparation_keeps_the_riverbed_bed():
    """The sedimented bed (packing fraction, height) is the same with the fast settings (2D L = 20, 30
    seeds, within three standard errors) in fewer steps; a denser start (phi0 0.45) would make it denser, so
    the riverbed keeps phi0 = 0.3."""
    plain = RiverbedParams(L=20)
    fast = plain.replace(**fast_settings("riverbed", 2, preparation="fire"))
    assert fast.phi0 == plain.phi0
    rows = {"plain": [], "fast": []}
    geom = get_geometry("riverbed")
    for seed in range(30):
        for name, p in (("plain", plain), ("fast", fast)):
            r = prepare_packing(p, seed)
            assert r.converged
            rows[name].append((r.phi, geom.bed_height(r.packing), r.steps))
    a, b = np.asarray(rows["plain"]), np.asarray(rows["fast"])
    for k in (0, 1):
        se = np.hypot(a[:, k].std(ddof=1), b[:, k].std(ddof=1)) / np.sqrt(len(a))
        assert abs(a[:, k].mean() - b[:, k].mean()) < 3 * se
    assert np.median(b[:, 2]) < 0.9 * np.median(a[:, 2])


def test_contacts_above_F_tol_are_the_same_after_either_finish(fast_packings):
    """The damped and the fast ends of a run differ only by contacts carrying a few F_tol at most: counted
    with min_force = 100 F_tol, z and the fabric tensor are the same (to round-off) run by run."""
    from grainshear.measure import measure_packing

    base = ShearParams(dim=2, L=8, sigma=SIGMA)
    fast = base.replace(
        **{k: v for k, v in fast_settings("shear", 2, larger_dt=False).items() if k not in PREPARATION_FIELDS}
    )
    for packing in fast_packings[:8]:
        a = measure_packing(shear_to_ms(packing, base).final, min_force=100 * base.F_tol)
        b = measure_packing(shear_to_ms(packing, fast).final, min_force=100 * base.F_tol)
        assert a["n_contacts"] == b["n_contacts"]
        for key in ("z", "R_xy", "R_yy", "fabric_ratio_xy"):
            assert abs(a[key] - b[key]) < 1e-6, key
