"""The batched backend (NVIDIA Warp kernels, here on the CPU) against the serial engine and the LAMMPS
cross-check: the same integrator, MS test, caps and statuses, replica by replica.

The runs are short and not chaotic, so two implementations of the same model that differ only in the order
of floating-point sums (gathered full rows here, a sorted half list in the serial engine) agree to round-off
amplified by the run: 1e-9 relative in gamma_ms, as the LAMMPS cross-check asks, and the step counts exactly
(the MS test only runs every n_check steps, so a round-off difference cannot move the stopping step unless a
residual sits within round-off of F_tol there).
"""

import csv
import os

import numpy as np
import pytest

from grainshear.errors import ParameterError, SimulationError
from grainshear.model.state import Packing
from grainshear.params import RiverbedParams, ShearParams
from grainshear.protocols import prepare_packing, shear_to_ms
from grainshear.protocols.batched import shear_batch
from tests.conftest import DATA

pytest.importorskip("warp")

REF = os.path.join(DATA, "lammps-crosscheck")
with open(os.path.join(REF, "gamma_ms.csv"), newline="") as _fh:
    L7_ROWS = [r for r in csv.DictReader(_fh) if r["packing"] == "2d_L7_seed1"]


@pytest.fixture(scope="module")
def packings_2d():
    """Three Sigma = 0 MS packings of 2D L = 5 (seeds 1-3)."""
    params = ShearParams(dim=2, L=5)
    return [prepare_packing(params, seed).packing for seed in (1, 2, 3)]


def _agree(batched, serial):
    assert batched.status == serial.status
    assert batched.steps == serial.steps
    assert batched.gamma_ms == pytest.approx(serial.gamma_ms, rel=1e-9)


@pytest.mark.parametrize("row", L7_ROWS, ids=[r["sigma"] for r in L7_ROWS])
def test_lammps_crosscheck_2d_L7_is_reproduced(row):
    packing = Packing.from_npz(os.path.join(REF, "2d_L7_seed1.npz"))
    params = ShearParams(dim=2, L=7, sigma=float(row["sigma"]))
    (res,) = shear_batch([packing], params, device="cpu")
    assert res.status == "ms"
    assert res.steps == int(row["steps"])
    assert res.gamma_ms == pytest.approx(float(row["gamma_ms"]), rel=1e-9)
    assert res.final.N == packing.N and np.all((res.final.pos[:, 0] >= 0) & (res.final.pos[:, 0] < 7))


def test_each_replica_matches_the_serial_engine_and_refilled_or_moved_slots_give_the_same_bits(packings_2d):
    params = ShearParams(dim=2, L=5, sigma=0.1)
    serial = [shear_to_ms(p, params) for p in packings_2d]
    together = shear_batch(packings_2d, params, device="cpu")
    one_slot = shear_batch(packings_2d, params, slots=1, device="cpu")  # each run refills the one slot
    # the last runs going are moved to the lowest slots (and the launches shrink to them)
    assert sum(a.extras["slot_moves"] for a in together) >= 1
    for s, a, b in zip(serial, together, one_slot, strict=True):
        _agree(a, s)
        # a slot's arithmetic does not depend on the other slots: bit for bit the same
        assert (a.gamma_ms, a.steps) == (b.gamma_ms, b.steps)
        assert np.array_equal(a.final.pos, b.final.pos)


def test_on_done_hands_over_each_run_as_it_ends_with_the_returned_values(packings_2d):
    params = ShearParams(dim=2, L=5, sigma=0.1)
    seen: list = []
    out = shear_batch(packings_2d, params, slots=2, device="cpu", on_done=lambda k, r: seen.append((k, r)))
    assert sorted(k for k, _ in seen) == [0, 1, 2]
    for k, r in seen:
        assert (r.status, r.steps, r.gamma_ms, r.seed) == (
            out[k].status,
            out[k].steps,
            out[k].gamma_ms,
            out[k].seed,
        )
        assert np.array_equal(r.final.pos, out[k].final.pos)
        assert 0.0 < r.wall_seconds


def test_3d_replicas_match_the_serial_engine():
    params = ShearParams(dim=3, L=3, sigma=0.1)
    packings = [prepare_packing(params, seed).packing for seed in (1, 2)]
    serial = [shear_to_ms(p, params) for p in packings]
    for s, b in zip(serial, shear_batch(packings, params, device="cpu"), strict=True):
        _agree(b, s)
        assert b.phi_ms == pytest.approx(s.phi_ms, rel=1e-9)


def test_caps_censor_as_the_serial_engine_does(packings_2d):
    p = packings_2d[:2]
    # a step cap off the n_check grid: the serial engine stops at it without an MS test
    params = ShearParams(dim=2, L=5, sigma=0.1, max_steps_shear=1234)
    for s, b in zip([shear_to_ms(q, params) for q in p], shear_batch(p, params, device="cpu"), strict=True):
        assert b.status == "step_cap" and b.censored and b.steps == 1234
        _agree(b, s)
    # a strain cap reached at a check step
    params = ShearParams(dim=2, L=5, sigma=0.3, strain_cap=1e-3)
    for s, b in zip([shear_to_ms(q, params) for q in p], shear_batch(p, params, device="cpu"), strict=True):
        assert b.status == "strain_cap" and b.censored and b.gamma_ms >= 1e-3
        _agree(b, s)


@pytest.mark.parametrize(
    ("params", "name"),
    [
        (ShearParams(dim=2, L=5, sigma=0.1, floor="flat_noslip"), "floor"),
        (RiverbedParams(L=10, sigma=0.3), "geometry"),
        (ShearParams(dim=2, L=5, sigma=0.1, friction=0.3), "friction"),
    ],
)
def test_settings_it_does_not_run_are_refused_by_name(params, name, packings_2d):
    with pytest.raises(ParameterError, match=rf"^{name} = .*allowed"):
        shear_batch(packings_2d[:1], params, device="cpu")


def test_bad_slots_and_a_mismatched_packing_are_refused(packings_2d):
    params = ShearParams(dim=2, L=5, sigma=0.1)
    with pytest.raises(ParameterError, match="slots"):
        shear_batch(packings_2d, params, slots=0, device="cpu")
    with pytest.raises(ParameterError, match="L="):
        shear_batch(packings_2d, ShearParams(dim=2, L=6, sigma=0.1), device="cpu")


def test_a_numerical_failure_fails_that_replica_only(packings_2d):
    """A replica whose grains overlap by more than half a contact distance (here: one pushed onto its
    neighbour) fails with the serial engine's error; the others run on."""
    params = ShearParams(dim=2, L=5, sigma=0.1)
    bad = packings_2d[0]
    pos = bad.pos.copy()
    pos[1] = pos[0] + 0.01
    broken = Packing(**{**{k: getattr(bad, k) for k in bad.__dataclass_fields__}, "pos": pos})
    out = shear_batch([broken, packings_2d[1]], params, device="cpu")
    assert isinstance(out[0], SimulationError) and "overlap" in str(out[0])
    assert out[1].status == "ms"


def test_the_kernels_compile_for_an_h100(tmp_path):
    """The CUDA side of the one kernel source, compiled here ahead of time by NVRTC for sm_90 (an H100): the
    GPU path at least builds on a machine without a GPU (running it needs one: the test below)."""
    import warp as wp

    wp.config.quiet = True
    wp.init()
    if 90 not in (wp._src.context.runtime.nvrtc_supported_archs or ()):
        pytest.skip("this Warp build has no NVRTC for sm_90")
    import grainshear.engine.batched.kernels as bk

    out = wp.compile_aot_module(bk, arch=90, module_dir=str(tmp_path))
    assert out and all(p.suffix == ".cubin" and p.stat().st_size > 0 for p in out)


def _cuda():
    import warp as wp

    wp.config.quiet = True
    wp.init()
    return wp.get_cuda_device_count() > 0


@pytest.mark.skipif(not _cuda(), reason="no NVIDIA GPU visible to Warp on this machine")
def test_the_gpu_runs_the_same_kernels_to_the_same_results():
    packing = Packing.from_npz(os.path.join(REF, "2d_L7_seed1.npz"))
    row = L7_ROWS[0]
    params = ShearParams(dim=2, L=7, sigma=float(row["sigma"]))
    (res,) = shear_batch([packing] * 4, params, device="cuda:0")[:1]
    assert res.status == "ms" and res.steps == int(row["steps"])
    assert res.gamma_ms == pytest.approx(float(row["gamma_ms"]), rel=1e-9)
