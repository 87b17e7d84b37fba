"""The frictional engine against LAMMPS's GRANULAR package (tests/data/lammps-friction, made by
benchmarks/lammps_friction.py; LAMMPS is not needed here).

The states are stirred packings whose contacts stick and slide (mu = 0.5, 0.3 and 0.05, 2D and 3D), without
drag and (``_drag``) with the engine's half-implicit drag on translations and spins, which LAMMPS applies
exactly around one-step runs. The
contact law is matched exactly (pair granular hooke K/D_ij, linear_history k_t = kt_ratio K/D_ij, mu; the
engine's law "linear" with torque_arm "lammps"), so the first step's forces agree to round-off (1e-12 of the
largest force) and a short, non-chaotic trajectory to round-off amplified by its steps (1e-9 relative).
"""

import glob
import json
import os

import numpy as np
import pytest

from grainshear.engine.config import EngineConfig
from grainshear.engine.friction import FrictionalSimulation
from grainshear.model.state import Packing
from tests.conftest import DATA

REF = os.path.join(DATA, "lammps-friction")
CASES = sorted(
    os.path.basename(p)[: -len(".packing.npz")] for p in glob.glob(os.path.join(REF, "*.packing.npz"))
)


def _load(name, torque_arm="lammps"):
    packing = Packing.from_npz(os.path.join(REF, name + ".packing.npz"))
    with np.load(os.path.join(REF, name + ".npz")) as f:
        ref = {k: f[k] for k in f.files}
    s = json.loads(str(ref.pop("settings")))
    cfg = EngineConfig(
        K=s["K"], law=s["law"], floor="frozen_lattice", B_i=np.full(packing.N, s["drag"]), dt=s["dt"], skin=0.2,
        F_tol=1e-8, v_tol=1e-8, n_check=100, plate_ext=np.array(s["plate_ext"]), plate_B=s["drag"],
        friction=s["mu"], kt_ratio=s["kt_ratio"], rot_drag=s["rot_drag"], torque_arm=torque_arm,
    )  # fmt: skip
    return packing, cfg, ref, s


def test_reference_data_present():
    assert len(CASES) == 5 and sum("drag" in c for c in CASES) == 2


@pytest.mark.parametrize("name", CASES)
def test_first_step_forces_and_torques_match_lammps(name):
    packing, cfg, ref, _ = _load(name)
    sim = FrictionalSimulation(packing, cfg)
    sim.run(1, check=False)
    scale = np.abs(ref["f1"]).max()
    assert np.abs(sim.F[: packing.N] - ref["f1"]).max() < 1e-12 * scale
    assert np.abs(sim.T - ref["t1"]).max() < 1e-12 * scale


@pytest.mark.parametrize("name", CASES)
def test_trajectory_matches_lammps(name):
    """After 300-400 steps in which contacts slid (the frictional work is > 0), positions, velocities and
    spins agree to 1e-9 relative."""
    packing, cfg, ref, s = _load(name)
    sim = FrictionalSimulation(packing, cfg)
    sim.run(s["steps"], check=False)
    assert sim.frictional_work > 0.01
    q = sim.packing()
    dx = q.pos - ref["xn"]
    for k in (0, 2) if packing.dim == 3 else (0,):
        dx[:, k] -= packing.L * np.round(dx[:, k] / packing.L)
    assert np.abs(dx).max() < 1e-9
    assert np.abs(q.vel - ref["vn"]).max() < 1e-9 * np.abs(ref["vn"]).max()
    assert np.abs(q.omega - ref["wn"]).max() < 1e-9 * np.abs(ref["wn"]).max()


def test_torque_arm_is_what_differs():
    """With the engine's own torque arm (r_i rather than r_i - delta/2) the torques differ from LAMMPS's
    by the overlap's share, far above round-off: the comparison above can fail."""
    packing, cfg, ref, _ = _load(CASES[0], torque_arm="radius")
    sim = FrictionalSimulation(packing, cfg)
    sim.run(1, check=False)
    assert np.abs(sim.T - ref["t1"]).max() > 1e-6 * np.abs(ref["t1"]).max()
