"""The FIRE finish on the batched backend (the hand-over of engine/batched/handover.py) and the batched
preparation (prepare_batch), against the serial engine.

What is exact and what is round-off: the damped part runs on the device as in the damped-only tests
(test_batched.py: the same steps, values to round-off), and the residual records are the serial ones
computed on the device's forces, so a replica is handed over at the record step where the serial run
starts FIRE, with the same attempt counts. FIRE itself is not robust to round-off in its iteration count:
its adaptive step (P > 0 or not, each iteration) and its stop at max |F| < F_tol turn a 1e-16 difference of
the hand-over state into a few iterations more or fewer, and the end point moves within the minimum's
F_tol-sized neighbourhood. The serial engine shows the same on its own (the same packing with its grains
listed in reverse order, which only reorders the floating-point sums: see
``test_round_off_alone_moves_the_serial_fire_end``). So after a hand-over the step counts differ by FIRE's
iterations, and the end points are compared with the model's bound: on the tail of rate lambda the damped
dynamics' end point is |F| / (B lambda) away along the slow mode (overdamped: v = F / B), so two end points
with max |F| < F_tol each, |F|_2 < sqrt(N + 1) F_tol, lie within 2 sqrt(N + 1) F_tol / (B lambda) of each
other.
"""

import os

import numpy as np
import pytest
from scipy import stats

from grainshear import units
from grainshear.engine import fire as fk
from grainshear.engine.integrate import Simulation
from grainshear.model.geometry import get_geometry
from grainshear.model.state import Packing
from grainshear.params import PREPARATIONS, ShearParams, fast_settings
from grainshear.protocols import prepare_packing, shear_to_ms
from grainshear.protocols.batched import check_batched, prepare_batch, shear_batch
from tests.conftest import DATA

pytest.importorskip("warp")

FAST2 = fast_settings("shear", 2, preparation="fast")  # the FIRE finish in the preparation too
FAST3 = fast_settings("shear", 3, preparation="fire")


@pytest.fixture(scope="module")
def fast_2d():
    """Sigma = 0 MS packings of 2D L = 5 from the fast preparation (seeds 1-4)."""
    params = ShearParams(dim=2, L=5, **FAST2)
    return [prepare_packing(params, seed).packing for seed in (1, 2, 3, 4)]


def _end_bound(res, params) -> float:
    """2 sqrt(N + 1) F_tol / (B lambda) (D): how far apart two FIRE end points of one tail may lie."""
    lam = res.extras["fire_rate"]
    return 2.0 * np.sqrt(res.final.N + 1) * params.F_tol / (units.drag_coefficient(params.Gamma) * lam)


def _agree(b, s, params):
    """A batched run ``b`` against the serial run ``s``: exact where the damped dynamics decides, within the
    FIRE end point's bound where FIRE does."""
    assert b.status == s.status
    for key in ("fire_attempts", "fire_rejected"):
        assert b.extras[key] == s.extras[key], key
    if b.extras["fire_attempts"] == 0:  # the damped dynamics reached MS (or a cap) on the device
        assert b.extras["host_steps"] == 0 and "handover_step" not in b.extras
        assert b.steps == s.steps
        assert b.gamma_ms == pytest.approx(s.gamma_ms, rel=1e-9)
        return
    # the host runs FIRE's iterations only: a rejected attempt gives the damped dynamics back to the device
    assert b.extras["host_steps"] == b.extras["fire_steps"]
    assert b.steps - b.extras["handover_step"] >= b.extras["host_steps"]
    if b.extras["fire_rejected"] == 0:
        # the serial run handed over to FIRE at the same record step, and FIRE's steps are the rest
        assert b.extras["handover_step"] == s.steps - s.extras["fire_steps"]
        assert b.steps == b.extras["handover_step"] + b.extras["host_steps"]
    if b.status == "ms":
        bound = _end_bound(b, params)
        assert np.abs(b.final.plate_pos - s.final.plate_pos).max() < bound
        assert np.abs(b.final.pos - s.final.pos).max() < bound
        h = 0.5 * (b.initial.plate_pos[1] + b.final.plate_pos[1])
        assert abs(b.gamma_ms - s.gamma_ms) < 2.0 * bound / h


def test_the_residual_of_a_record_is_that_of_the_check_kernel():
    """The grains' part of the record (residual_kernel on the device's forces) is the check kernel's
    sqrt(max |F|^2) to the bit: the square root is monotonic and both sum the same squares in the same
    order (x, y, then z = +0.0)."""
    from grainshear.engine.batched.scheduler import run_jobs
    from grainshear.engine.batched.stepper import Job

    params = ShearParams(dim=2, L=5, sigma=0.1, **FAST2)
    packing = prepare_packing(params, 1).packing
    geom = get_geometry("shear")
    seen = []

    class Probe:
        """A hand-over that takes the run off the device after 40 segments (and gives it back as ended)."""

        def __init__(self):
            self.ended = []

        def __call__(self, eng, r, job):
            st = eng.status()
            F = eng.forces(r)
            grains = fk.residual_kernel(F, eng.N, 0, eng.dim, np.zeros(2), 1.0)
            seen.append((grains, float(np.sqrt(st["fmax2"][r]))))
            if len(seen) < 40:
                return False
            self.ended.append(job)
            return True

        def at_step_cap(self, eng, r, job):
            pass

        def collect(self, wait):
            out, self.ended = self.ended, []
            return out

        def close(self):
            pass

    from grainshear.protocols.batched import batch_config

    cfg = geom.engine_config(params, packing, driven=True)
    job = Job(packing, cfg.B_i)
    run_jobs([job], batch_config(cfg, packing, 10**6, 0.0), 1, "cpu", handover=Probe())
    assert len(seen) == 40
    for a, b in seen:
        assert a == b


def test_fire_finish_matches_the_serial_finish_and_refilled_slots_give_the_same_bits(fast_2d):
    params = ShearParams(dim=2, L=5, sigma=0.1, **FAST2)
    serial = [shear_to_ms(p, params) for p in fast_2d]
    seen = {}
    together = shear_batch(fast_2d, params, device="cpu", on_done=lambda k, r: seen.setdefault(k, r))
    one_slot = shear_batch(fast_2d, params, slots=1, device="cpu", host_workers=1)
    assert sorted(seen) == [0, 1, 2, 3]
    for k, r in seen.items():  # on_done hands over each run as it ends, the host's runs included
        assert (r.status, r.steps, r.gamma_ms, r.extras["host_steps"]) == (
            together[k].status,
            together[k].steps,
            together[k].gamma_ms,
            together[k].extras["host_steps"],
        )
    assert sum("handover_step" in r.extras for r in together) >= 2  # FIRE ran on the host
    assert any(r.extras["fire_attempts"] == 0 for r in together)  # and one run ended on the device
    for s, a, b in zip(serial, together, one_slot, strict=True):
        _agree(a, s, params)
        assert (a.gamma_ms, a.steps, a.extras["host_steps"]) == (b.gamma_ms, b.steps, b.extras["host_steps"])
        assert np.array_equal(a.final.pos, b.final.pos)


@pytest.mark.parametrize(("L", "sigma", "seed"), [(6, 0.05, 3), (7, 0.12, 2)])
def test_fire_finish_2d_points(L, sigma, seed):
    params = ShearParams(dim=2, L=L, sigma=sigma, **FAST2)
    packing = prepare_packing(params, seed).packing
    (b,) = shear_batch([packing], params, device="cpu")
    _agree(b, shear_to_ms(packing, params), params)


def test_fire_finish_3d():
    params = ShearParams(dim=3, L=3, sigma=0.1, **FAST3)
    packings = [prepare_packing(params, seed).packing for seed in (1, 2)]
    serial = [shear_to_ms(p, params) for p in packings]
    for s, b in zip(serial, shear_batch(packings, params, device="cpu"), strict=True):
        _agree(b, s, params)


def test_fire_finish_on_the_lammps_crosscheck_packing():
    packing = Packing.from_npz(os.path.join(DATA, "lammps-crosscheck", "2d_L7_seed1.npz"))
    for sigma in (0.05, 0.10):
        params = ShearParams(dim=2, L=7, sigma=sigma, **FAST2)
        (b,) = shear_batch([packing], params, device="cpu")
        _agree(b, shear_to_ms(packing, params), params)


def test_rejected_attempts_go_back_to_the_device(fast_2d):
    """A verification no FIRE end can pass (fire_verify 1e-12 D): every attempt is rejected, the saved state
    restored and the damped dynamics goes on, on the device, with the switch limit a tenth lower each time,
    until it reaches MS itself. The attempts are the serial ones; the end is the damped dynamics' MS state on
    the same tail, tested at check steps that FIRE's iterations shifted (so the step counts may differ),
    within the same bound."""
    params = ShearParams(dim=2, L=5, sigma=0.1, fire_verify=1e-12, **FAST2)
    serial = [shear_to_ms(p, params) for p in fast_2d[:2]]
    together = shear_batch(fast_2d[:2], params, device="cpu")
    one_slot = shear_batch(fast_2d[:2], params, slots=1, device="cpu")
    # the host parts in two threads while the device goes on: a run away on the host leaves its slot to
    # the next run, and comes back to the next free one
    threaded = shear_batch(fast_2d[:2], params, slots=1, device="cpu", host_workers=2)
    for s, a, b, c in zip(serial, together, one_slot, threaded, strict=True):
        assert a.extras["fire_rejected"] == a.extras["fire_attempts"] >= 2
        _agree(a, s, params)
        for other in (b, c):
            assert (a.gamma_ms, a.steps, a.extras["rebuilds"]) == (
                other.gamma_ms,
                other.steps,
                other.extras["rebuilds"],
            )
            assert np.array_equal(a.final.pos, other.final.pos)


def test_round_off_alone_moves_the_serial_fire_end(fast_2d):
    """The serial finish on the same packing with its grains in reverse order (only the order of the sums
    changes): FIRE starts at the same step, its iteration count may change, its end point stays within the
    bound the batched runs are held to."""
    params = ShearParams(dim=2, L=5, sigma=0.1, **FAST2)
    q = fast_2d[1]
    k = np.arange(q.N)[::-1]
    rev = Packing(
        pos=q.pos[k],
        vel=q.vel[k],
        diam=q.diam[k],
        mass=q.mass[k],
        box=q.box,
        plate_pos=q.plate_pos,
        plate_vel=q.plate_vel,
        plate_offsets=q.plate_offsets,
        floor_pos=q.floor_pos,
        meta=q.meta,
        image=q.image[k],
    )
    a, b = shear_to_ms(q, params), shear_to_ms(rev, params)
    (c,) = shear_batch([q], params, device="cpu")
    assert a.extras["fire_attempts"] == b.extras["fire_attempts"] == 1
    assert a.steps - a.extras["fire_steps"] == b.steps - b.extras["fire_steps"]
    assert a.steps != b.steps  # FIRE's iteration count is not robust to round-off
    assert np.abs(a.final.plate_pos - b.final.plate_pos).max() < _end_bound(c, params)


def test_caps_of_the_host_part_are_the_serial_caps(fast_2d):
    params = ShearParams(dim=2, L=5, sigma=0.1, **FAST2)
    (first,) = shear_batch(fast_2d[:1], params, device="cpu")
    # a step cap inside FIRE (off the n_check grid): both stop there, censored
    cap = first.extras["handover_step"] + first.extras["fire_steps"] // 2 + 7
    capped = ShearParams(dim=2, L=5, sigma=0.1, max_steps_shear=cap, **FAST2)
    (b,) = shear_batch(fast_2d[:1], capped, device="cpu")
    s = shear_to_ms(fast_2d[0], capped)
    assert b.status == s.status == "step_cap" and b.steps == s.steps == cap
    assert b.extras["host_steps"] == cap - first.extras["handover_step"]
    # the step cap at the record step of the hand-over: the attempt is counted, the stage ends there
    at = first.extras["handover_step"]
    capped = ShearParams(dim=2, L=5, sigma=0.1, max_steps_shear=at, **FAST2)
    (b,) = shear_batch(fast_2d[:1], capped, device="cpu")
    s = shear_to_ms(fast_2d[0], capped)
    assert b.status == s.status == "step_cap" and b.steps == s.steps == at
    assert b.extras["fire_attempts"] == s.extras["fire_attempts"] == 1 and b.extras["host_steps"] == 0
    assert b.gamma_ms == pytest.approx(s.gamma_ms, rel=1e-9)
    # a strain cap, reached by the damped dynamics on the device
    strained = ShearParams(dim=2, L=5, sigma=0.3, strain_cap=1e-3, **FAST2)
    for q, b in zip(fast_2d[:2], shear_batch(fast_2d[:2], strained, device="cpu"), strict=True):
        s = shear_to_ms(q, strained)
        assert b.status == s.status == "strain_cap" and b.steps == s.steps


def test_the_fast_settings_are_accepted():
    for dim in (2, 3):
        for preparation in PREPARATIONS:
            fast = fast_settings("shear", dim, preparation=preparation)
            check_batched(ShearParams(dim=dim, L=5, sigma=0.1, **fast))


# ----------------------------------------------------------------- preparation


def _is_ms(packing, params) -> bool:
    """The packing is an MS state: at rest, every grain force and the plate's net force below F_tol (forces
    recomputed by the serial engine: they differ from the run's by round-off, 1e-16 against F_tol 1e-8)."""
    sim = Simulation(packing, get_geometry("shear").engine_config(params, packing, driven=False))
    at_rest = not np.any(packing.vel) and not np.any(packing.plate_vel)
    return at_rest and sim.residual() < params.F_tol


def _same_prepare(b, s):
    assert (b.converged, b.steps) == (s.converged, s.steps)
    assert b.phi == pytest.approx(s.phi, rel=1e-9)
    assert b.packing.meta == s.packing.meta
    np.testing.assert_allclose(b.packing.pos, s.packing.pos, rtol=0, atol=1e-9)


def test_damped_preparation_matches_prepare_packing_step_for_step():
    """The plain preparation (damped finish) from the random placement: short and not chaotic at L = 4."""
    params = ShearParams(dim=2, L=4)
    seeds = [1, 2]
    serial = [prepare_packing(params, s) for s in seeds]
    done = []
    batched = prepare_batch(params, seeds, slots=1, device="cpu", on_done=lambda k, r: done.append(k))
    assert sorted(done) == [0, 1]
    for b, s in zip(batched, serial, strict=True):
        assert b.converged
        _same_prepare(b, s)


def test_preparation_step_cap_is_the_serial_one():
    """A step cap off the n_check grid: not converged, at the cap, the state the serial engine has there."""
    params = ShearParams(dim=2, L=4, max_steps_prepare=1234)
    (b,) = prepare_batch(params, [1], device="cpu")
    s = prepare_packing(params, 1)
    assert not b.converged and b.steps == 1234
    assert b.packing.meta["converged"] is False
    _same_prepare(b, s)


def test_fast_preparation_with_fire_hands_over_where_the_serial_one_does():
    """With steady = False FIRE takes over at the first record below fire_switch_prepare, and its MS
    packing is kept. Where FIRE's iterations agree the packing agrees to round-off; where they do not,
    FIRE still ends in the same minimum (phi_ms to 1e-9; measured 30 of 30 seeds at L = 5, 29 of 30 at
    L = 6), though a rattler (no contact, no force) may stop elsewhere; the MS state holds."""
    params = ShearParams(dim=2, L=5, **FAST2)
    seeds = [0, 1, 2, 3]
    serial = [prepare_packing(params, s) for s in seeds]
    batched = prepare_batch(params, seeds, device="cpu")
    assert all(b.converged for b in batched)
    assert any(b.steps == s.steps for b, s in zip(batched, serial, strict=True))
    for b, s in zip(batched, serial, strict=True):
        if b.steps == s.steps:
            _same_prepare(b, s)
        assert b.phi == pytest.approx(s.phi, rel=1e-9)
        assert _is_ms(b.packing, params)
        assert b.packing.meta["stage"] == "prepared" and b.packing.meta["seed"] == s.packing.meta["seed"]


def test_3d_preparation():
    """3D L = 3: the damped preparation step for step; the fast one (FIRE kept as it ends) reaches MS."""
    params = ShearParams(dim=3, L=3)
    (b,) = prepare_batch(params, [1], device="cpu")
    _same_prepare(b, prepare_packing(params, 1))
    fast = ShearParams(dim=3, L=3, **FAST3)
    (b,) = prepare_batch(fast, [1], device="cpu")
    assert b.converged and _is_ms(b.packing, fast)


def test_fast_preparation_ensembles_agree():
    """Preparation from random positions is chaotic: compare the ensembles of the two backends on disjoint
    seeds (independent samples), two-sample KS on phi_ms and on the steps, each at 1 % after Bonferroni."""
    params = ShearParams(dim=2, L=6, **FAST2)
    serial = [prepare_packing(params, s) for s in range(30)]
    batched = prepare_batch(params, list(range(30, 60)), device="cpu")
    assert all(r.converged for r in serial + batched)
    for name in ("phi", "steps"):
        a = [getattr(r, name) for r in serial]
        b = [getattr(r, name) for r in batched]
        assert stats.ks_2samp(a, b).pvalue > 0.01 / 2, name
