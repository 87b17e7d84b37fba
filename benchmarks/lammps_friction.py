"""The LAMMPS reference of the frictional engine: the same packings run by LAMMPS's GRANULAR package.

Writes ``tests/data/lammps-friction/<case>.npz`` (the start state and what LAMMPS computed from it) and
``README.md`` there; ``tests/engine/test_friction_lammps.py`` compares the engine to them without LAMMPS.

    python benchmarks/lammps_friction.py [--out tests/data/lammps-friction]

Needs the ``lammps`` wheel and ``mpich`` (``pip install lammps mpich``; see :mod:`lammps_side`, whose loader
this uses). The model as LAMMPS runs it, matched to ``EngineConfig(law="linear", friction=mu,
kt_ratio=r, torque_arm="lammps")`` with no drag:

- ``units lj``, ``atom_style sphere``, ``boundary p m p``, ``comm_modify vel yes``; atom types 1, 2 (small
  and large grains), 3 (plate particles), 4 (floor particles), diameters and masses set per type (``set type
  T diameter D`` then ``set type T mass m``; plate and floor particles diameter 1, mass 1);
- ``pair_style granular`` with, per type pair (D_ij the pair's contact distance),
  ``pair_coeff I J hooke K/D_ij 0.0 tangential linear_history r*K/D_ij 0.0 mu damping mass_velocity``:
  a harmonic normal force (K/D_ij) delta, which is the engine's law 1, K (1 - r/D_ij), no normal damping, a
  tangential spring r K/D_ij with no tangential damping and Coulomb coefficient mu;
- ``neighbor 0.2 bin``, ``neigh_modify delay 0 every 1 check yes`` and the plate-plate, plate-floor and
  floor-floor pairs excluded; floor particles in no integrating fix (frozen, no spin);
- drag: none, or (the ``_drag`` cases) the engine's half-implicit drag applied exactly around one-step runs
  (velocities and spins scaled by 1 - (dt/2) B/m before each step and divided by 1 + (dt/2) B/m after it, as
  ``lammps_side.LammpsShear.run_spec`` does without friction; spins at the rate rot_drag B/m);
- grains: ``fix nve/sphere`` (``disc`` in 2D: I = m D^2/8; spheres I = m D^2/10); the plate: ``fix nve`` (it
  translates, its particles never spin) and ``fix aveforce`` with F_ext / n_plate per particle (a rigid plate of
  mass n_plate); ``fix enforce2d`` in 2D; ``timestep`` the engine's dt.

LAMMPS's pair granular puts the torque arm at r_i - delta/2 while its sliding velocity uses r_i; the engine's
default uses r_i in both (so that contact forces do no work on a sticking contact beyond the spring energy),
and ``torque_arm="lammps"`` takes LAMMPS's arm for this comparison.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import lammps_side

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "..", "tests", "data", "lammps-friction")
#: (name, dim, L, seed, mu, sigma, velocity scale, steps of the trajectory, drag Gamma)
CASES = [
    ("2d_L7_mu0.5", 2, 7, 1, 0.5, 0.3, 0.05, 400, 0.0),
    ("2d_L7_mu0.05", 2, 7, 2, 0.05, 0.3, 0.05, 400, 0.0),
    ("3d_L4_mu0.5", 3, 4, 1, 0.5, 0.3, 0.05, 300, 0.0),
    ("2d_L7_mu0.3_drag", 2, 7, 3, 0.3, 0.3, 0.05, 300, 5.0),
    ("3d_L4_mu0.3_drag", 3, 4, 2, 0.3, 0.3, 0.05, 200, 5.0),
]


def start_state(dim, L, seed, mu, sigma, vscale, gamma=0.0):
    """A frictional Sigma = 0 packing of the linear law, its history dropped, stirred: (packing, config), with
    the drag B = gamma on grains and plate particles (rotations at the same rate, rot_drag 1)."""
    from grainshear.model.geometry import get_geometry
    from grainshear.params import ShearParams
    from grainshear.protocols import prepare_packing

    params = ShearParams(
        dim=dim, L=L, sigma=sigma, friction=mu, force_law="linear", placement="pushed",
        phi0=0.6 if dim == 2 else 0.45, dt_factor=0.4,
    )  # fmt: skip
    p = prepare_packing(params, seed).packing
    rng = np.random.default_rng(100 + seed)
    p.vel = vscale * rng.standard_normal(p.vel.shape)
    p.omega = 2 * vscale * rng.standard_normal((p.N, 1 if dim == 2 else 3))
    p.contacts = None
    cfg = get_geometry("shear").engine_config(params, p, driven=True)
    cfg = dataclasses.replace(
        cfg, B_i=np.full(p.N, float(gamma)), plate_B=float(gamma), torque_arm="lammps", dt=0.1 * cfg.K**-0.5
    )
    return p, cfg


class LammpsFriction:
    """One LAMMPS instance holding a packing under the frictional contact law of ``cfg``."""

    def __init__(self, packing, cfg):
        cls, reason = lammps_side.load()
        if cls is None:
            raise RuntimeError(reason)
        self.lmp = lmp = cls(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
        self.dim = dim = packing.dim
        N, n_plate, n_floor = packing.N, packing.plate_offsets.shape[0], packing.floor_pos.shape[0]
        self.N, self.n_plate = N, n_plate
        self.L = L = packing.L
        diam = packing.diam
        d_small, d_large = float(diam.min()), float(diam.max())
        types = np.concatenate([np.where(diam > d_small, 2, 1), np.full(n_plate, 3), np.full(n_floor, 4)])
        dtype = {1: d_small, 2: d_large, 3: 1.0, 4: 1.0}
        mtype = {
            1: float(packing.mass[np.argmin(diam)]),
            2: float(packing.mass[np.argmax(diam)]),
            3: 1.0,
            4: 1.0,
        }
        x = np.zeros((types.size, 3))
        v = np.zeros_like(x)
        x[:N, :dim] = packing.pos
        x[N : N + n_plate, :dim] = packing.plate_pos + packing.plate_offsets
        x[N + n_plate :, :dim] = packing.floor_pos
        v[:N, :dim] = packing.vel
        v[N : N + n_plate, :dim] = packing.plate_vel
        for k in (0, 2) if dim == 3 else (0,):
            x[:, k] = np.mod(x[:, k], L)
        ylo, yhi = float(x[:, 1].min()) - 1.0, float(x[:, 1].max()) + 1.0
        c = lmp.command
        c("units lj")
        c(f"dimension {dim}")
        c("boundary p m p")
        c("atom_style sphere")
        c("atom_modify map array")
        c("comm_modify vel yes")
        zr = "-0.5 0.5" if dim == 2 else f"0 {L!r}"
        c(f"region box block 0 {L!r} {ylo!r} {yhi!r} {zr}")
        c("create_box 4 box")
        n_all = types.size
        made = lmp.create_atoms(
            n_all, list(range(1, n_all + 1)), types.tolist(), x.ravel().tolist(), v.ravel().tolist()
        )
        if made != n_all:
            raise RuntimeError(f"LAMMPS created {made} of {n_all} atoms")
        for t in range(1, 5):
            c(f"set type {t} diameter {dtype[t]!r}")
            c(f"set type {t} mass {mtype[t]!r}")
        # spins of the grains, by atom id
        n = lmp.extract_global("nlocal")
        ids = np.array(lmp.numpy.extract_atom("id")[:n], dtype=np.int64)
        om = lmp.numpy.extract_atom("omega")
        w = np.zeros((n_all, 3))
        if dim == 2:
            w[:N, 2] = packing.omega[:, 0]
        else:
            w[:N] = packing.omega
        om[:n] = w[ids - 1]
        K, r, mu = float(cfg.K), float(cfg.kt_ratio), float(cfg.friction)
        c("pair_style granular")
        for i in range(1, 5):
            for j in range(i, 5):
                # plate-plate, plate-floor, floor-floor pairs are excluded: any coefficients
                kn = 1.0 if i >= 3 and j >= 3 else K / (0.5 * (dtype[i] + dtype[j]))
                c(
                    f"pair_coeff {i} {j} hooke {kn!r} 0.0 tangential linear_history {r * kn!r} 0.0 {mu!r} "
                    f"damping mass_velocity"
                )
        c(f"neighbor {float(cfg.skin)!r} bin")
        c("neigh_modify delay 0 every 1 check yes exclude type 3 3 exclude type 3 4 exclude type 4 4")
        c("group grains type 1 2")
        c("group plate type 3")
        c(f"timestep {float(cfg.dt)!r}")
        ext = np.zeros(3)
        ext[:dim] = np.asarray(cfg.plate_ext) / n_plate
        c("fix spin grains nve/sphere" + (" disc" if dim == 2 else ""))
        c("fix move plate nve")
        c(f"fix rigidplate plate aveforce {float(ext[0])!r} {float(ext[1])!r} {float(ext[2])!r}")
        if dim == 2:
            c("fix twod all enforce2d")
        c("thermo_style custom step")
        c("thermo 0")

    def by_id(self, name: str) -> np.ndarray:
        lmp = self.lmp
        n = lmp.extract_global("nlocal")
        ids = np.array(lmp.numpy.extract_atom("id")[:n], dtype=np.int64)
        a = np.array(lmp.numpy.extract_atom(name)[:n])
        out = np.empty_like(a)
        out[ids - 1] = a
        return out

    def run(self, steps: int, first: bool) -> None:
        self.lmp.command(f"run {int(steps)} pre {'yes' if first else 'no'} post no")

    def run_drag(self, steps: int, first: bool, cfg, packing) -> None:
        """``steps`` steps with the engine's half-implicit drag, exactly: one-step runs of plain velocity Verlet,
        velocities and spins scaled by (1 - c) before each and by 1/(1 + c) after it, c = (dt/2) B/m per atom
        (grains: B_i/m_i and, for spins, rot_drag B_i/m_i; plate particles: B_plate per unit mass; floor 0)."""
        lmp = self.lmp
        n_all = self.N + self.n_plate + packing.floor_pos.shape[0]
        c = np.zeros(n_all)
        c[: self.N] = 0.5 * cfg.dt * np.asarray(cfg.B_i) / packing.mass
        c[self.N : self.N + self.n_plate] = 0.5 * cfg.dt * cfg.plate_B
        cr = np.zeros(n_all)
        cr[: self.N] = cfg.rot_drag * c[: self.N]
        for k in range(int(steps)):
            n = lmp.extract_global("nlocal")
            ids = np.array(lmp.numpy.extract_atom("id")[:n], dtype=np.int64) - 1
            lmp.numpy.extract_atom("v")[:n] *= (1.0 - c[ids])[:, None]
            lmp.numpy.extract_atom("omega")[:n] *= (1.0 - cr[ids])[:, None]
            lmp.command(f"run 1 pre {'yes' if first and k == 0 else 'no'} post no")
            n = lmp.extract_global("nlocal")
            ids = np.array(lmp.numpy.extract_atom("id")[:n], dtype=np.int64) - 1
            lmp.numpy.extract_atom("v")[:n] /= (1.0 + c[ids])[:, None]
            lmp.numpy.extract_atom("omega")[:n] /= (1.0 + cr[ids])[:, None]

    def close(self):
        self.lmp.close()


def make_case(name, dim, L, seed, mu, sigma, vscale, steps, gamma, out):
    p, cfg = start_state(dim, L, seed, mu, sigma, vscale, gamma)
    lm = LammpsFriction(p, cfg)
    N = p.N
    rot = slice(2, 3) if dim == 2 else slice(0, 3)
    if gamma:
        lm.run_drag(1, True, cfg, p)
    else:
        lm.run(1, True)
    f1, t1 = lm.by_id("f")[:N, :dim], lm.by_id("torque")[:N, rot]
    if gamma:
        lm.run_drag(steps - 1, False, cfg, p)
    else:
        lm.run(steps - 1, False)
    xn, vn, wn = lm.by_id("x")[:N, :dim], lm.by_id("v")[:N, :dim], lm.by_id("omega")[:N, rot]
    plate_x = lm.by_id("x")[N, :dim] - p.plate_offsets[0]
    lm.close()
    settings = {
        "case": name, "dim": dim, "L": L, "seed": seed, "mu": mu, "sigma": sigma, "kt_ratio": cfg.kt_ratio,
        "K": cfg.K, "dt": cfg.dt, "steps": steps, "velocity_scale": vscale, "law": "linear",
        "torque_arm": "lammps", "drag": gamma, "rot_drag": cfg.rot_drag, "plate_ext": list(map(float, cfg.plate_ext)),
        "lammps_version": lammps_side.version(),
    }  # fmt: skip
    p.meta = dict(p.meta, lammps_friction=settings)
    path = os.path.join(out, name + ".npz")
    p.to_npz(os.path.join(out, name + ".packing.npz"))
    np.savez(path, f1=f1, t1=t1, xn=xn, vn=vn, wn=wn, plate_x=plate_x, settings=json.dumps(settings))
    return settings


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=OUT)
    a = ap.parse_args(argv)
    os.makedirs(a.out, exist_ok=True)
    for case in CASES:
        s = make_case(*case, a.out)
        print(json.dumps(s))
    return 0


if __name__ == "__main__":
    sys.exit(main())
