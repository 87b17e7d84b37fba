"""The LAMMPS side of the engine benchmark: the same state, the same model, timed by LAMMPS.

Optional: it needs the ``lammps`` wheel (PyPI) and, for that wheel's ``liblammps.so``, an MPI library
``libmpi.so.12``, which ``pip install mpich`` puts under the Python prefix's ``lib/``. Nothing here installs
anything: without them :func:`load` returns the reason and the benchmark records ``"lammps": null``.

The model as LAMMPS runs it (the simple-shear spec, docs/model.md, set up as in the LAMMPS
cross-check of the reference data):

- atom types 1 (small grains), 2 (large grains), 3 (plate particles), 4 (floor particles); masses D^d
  (plate and floor particles: 1); ``units lj``, ``atom_style atomic``, x (and z) periodic, y shrink-wrapped
  (``boundary p m p``);
- ``pair_style table spline`` with one table per type pair: F(r) = K (D_ij/r - 1) for r < D_ij, zero beyond
  (cutoff D_ij), tabulated on NTABLE points uniform in r^2 from D_ij/2 to D_ij with the exact end derivatives
  (FPRIME), so that LAMMPS uses the file's values as they are;
- ``neighbor 0.2 bin``, ``neigh_modify delay 0 every 1 check yes`` and the plate-plate, plate-floor and
  floor-floor pairs excluded; the floor particles belong to no integrating fix (frozen);
- ``fix nve`` on grains and plate particles, ``fix viscous B`` on both (B = 5: drag -B v on every grain and on
  every plate particle, so B_plate = B n_plate), ``fix aveforce`` on the plate with F_ext / n_plate per
  particle ((Sigma, -1) in 2D, (Sigma, -1, 0) in 3D): every plate particle gets the mean contact force plus
  that, so the plate moves as one rigid body of mass n_plate that does not rotate; ``fix enforce2d`` in 2D;
- dt = dt_factor sqrt(m_small / K) from the engine's own configuration.

One difference, on purpose: ``fix viscous`` treats the drag explicitly (the force -B v(t + dt/2) enters both
half kicks), where grainshear's integrator treats it half explicitly, half implicitly. Both are second order
in dt; trajectories therefore agree to O((B dt / m)^2) per unit time, not to round-off, which is what the
cross-check numbers show. For the cost of a step it does not matter.

Timing: the CPU time of this thread (``time.thread_time()``) around ``run N pre no post no``, best of
``repeats``, the same clock and rule as grainshear's figure; one MPI rank (the Python module starts LAMMPS on
MPI_COMM_WORLD of this one process), one thread (no OPENMP suffix, OMP_NUM_THREADS=1).
"""

from __future__ import annotations

import ctypes
import os
import sys
import tempfile
import time

import numpy as np

#: table points per type pair (uniform in r^2); with FPRIME, forces agree with the exact law to ~1e-12
NTABLE = 20000

_LAMMPS = None  # the lammps class once loaded
_REASON = None  # why it could not be loaded


def load():
    """(the ``lammps.lammps`` class, None) or (None, the reason it is unavailable). Installs nothing."""
    global _LAMMPS, _REASON
    if _LAMMPS is not None or _REASON is not None:
        return _LAMMPS, _REASON
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    libdir = os.path.join(sys.prefix, "lib")
    for name in ("libmpi.so.12", "libmpi.so"):
        path = os.path.join(libdir, name)
        if os.path.exists(path):
            try:
                ctypes.CDLL(path, mode=ctypes.RTLD_GLOBAL)
            except OSError as exc:
                _REASON = f"could not load {path}: {exc}"
                return None, _REASON
            break
    try:
        from lammps import lammps
    except ImportError as exc:
        _REASON = (
            f"the lammps Python module is not importable ({exc}); install it with "
            f"`pip install lammps mpich` into this environment"
        )
        return None, _REASON
    try:
        lmp = lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
        lmp.close()
    except Exception as exc:  # noqa: BLE001 - liblammps.so present but not loadable (libmpi.so.12 missing, ...)
        _REASON = (
            f"liblammps could not start ({exc}); the PyPI wheel needs libmpi.so.12, which "
            f"`pip install mpich` provides under {libdir}"
        )
        return None, _REASON
    _LAMMPS = lammps
    return _LAMMPS, None


def version() -> str | None:
    cls, _ = load()
    if cls is None:
        return None
    lmp = cls(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    try:
        return str(lmp.version())
    finally:
        lmp.close()


def unsupported(config, packing) -> str | None:
    """Why this configuration is outside what the LAMMPS side sets up (None: supported)."""
    if packing.plate_offsets.shape[0] == 0 or packing.floor_pos.shape[0] == 0:
        return "only the simple-shear geometry (frozen-lattice floor and a plate) is set up in LAMMPS"
    if config.law != "inverse":
        return f"contact law {config.law!r}: only 'inverse' is tabulated"
    if config.floor != "frozen_lattice":
        return f"floor {config.floor!r}: only 'frozen_lattice' is set up"
    if config.gravity != 0.0 or config.flow_rate != 0.0:
        return "body forces (riverbed) are not set up"
    if not np.allclose(config.B_i, config.B_i[0], rtol=0, atol=0) or config.B_i[0] != config.plate_B:
        return "only a uniform drag B_i = B_plate = B is set up (fix viscous)"
    if len(np.unique(packing.diam)) > 2:
        return "more than two grain diameters"
    return None


def _key(D: float) -> str:
    return "D" + f"{D:.12g}".replace(".", "_")


def _write_table(path: str, key: str, K: float, D: float, n: int) -> None:
    lo, hi = 0.5 * D, D
    rsq = np.linspace(lo * lo, hi * hi, n)
    r = np.sqrt(rsq)
    r[0], r[-1] = lo, hi
    f = K * (D / r - 1.0)
    e = K * (D * np.log(D / r) - (D - r))  # U(r) = int_r^D F, zero at contact
    fplo, fphi = -K * D / lo**2, -K * D / hi**2  # dF/dr at the ends
    with open(path, "a") as fh:
        fh.write(f"\n{key}\nN {n} RSQ {lo:.17g} {hi:.17g} FPRIME {fplo:.17g} {fphi:.17g}\n\n")
        fh.writelines(f"{i + 1} {r[i]:.17g} {e[i]:.17g} {f[i]:.17g}\n" for i in range(n))


class LammpsShear:
    """One LAMMPS instance holding ``packing`` under the model of ``config`` (an EngineConfig)."""

    def __init__(self, packing, config, ntable: int = NTABLE):
        cls, reason = load()
        if cls is None:
            raise RuntimeError(reason)
        why = unsupported(config, packing)
        if why:
            raise ValueError(why)
        self.tmp = tempfile.TemporaryDirectory(prefix="grainshear-lammps-")
        self.lmp = lmp = cls(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
        self.dim = dim = packing.dim
        self.N = N = packing.N
        self.n_plate = n_plate = packing.plate_offsets.shape[0]
        self.n_floor = n_floor = packing.floor_pos.shape[0]
        self.L = L = float(packing.box[0])
        diam = packing.diam
        d_small, d_large = float(diam.min()), float(diam.max())
        m_large = float(packing.mass[np.argmax(diam)])
        gtype = np.where(diam > d_small, 2, 1)
        types = np.concatenate([gtype, np.full(n_plate, 3), np.full(n_floor, 4)]).astype(int)
        dtype = {1: d_small, 2: d_large, 3: 1.0, 4: 1.0}
        x = np.zeros((N + n_plate + n_floor, 3))
        v = np.zeros_like(x)
        x[:N, :dim] = packing.pos
        x[N : N + n_plate, :dim] = packing.plate_pos + packing.plate_offsets
        x[N + n_plate :, :dim] = packing.floor_pos
        v[:N, :dim] = packing.vel
        v[N : N + n_plate, :dim] = packing.plate_vel
        for k in (0, 2) if dim == 3 else (0,):
            x[:, k] = np.mod(x[:, k], L)
            x[x[:, k] >= L, k] -= L
        self.x0 = x.copy()
        ylo, yhi = float(x[:, 1].min()) - 1.0, float(x[:, 1].max()) + 1.0
        c = lmp.command
        c("units lj")
        c(f"dimension {dim}")
        c("boundary p m p")
        c("atom_style atomic")
        c("atom_modify map array")
        zr = "-0.5 0.5" if dim == 2 else f"0 {L!r}"
        c(f"region box block 0 {L!r} {ylo!r} {yhi!r} {zr}")
        c("create_box 4 box")
        self.m_type = {1: float(packing.mass[np.argmin(diam)]), 2: m_large, 3: 1.0, 4: 1.0}
        for t, m in self.m_type.items():
            c(f"mass {t} {m!r}")
        n_all = x.shape[0]
        made = lmp.create_atoms(
            n_all, list(range(1, n_all + 1)), types.tolist(), x.ravel().tolist(), v.ravel().tolist()
        )
        if made != n_all:
            raise RuntimeError(f"LAMMPS created {made} of {n_all} atoms")
        table = os.path.join(self.tmp.name, "contact.table")
        keys = {}
        for i in range(1, 5):
            for j in range(i, 5):
                D = 0.5 * (dtype[i] + dtype[j])
                key = _key(D)
                if key not in keys:
                    _write_table(table, key, config.K, D, ntable)
                    keys[key] = D
        c(f"pair_style table spline {ntable}")
        for i in range(1, 5):
            for j in range(i, 5):
                D = 0.5 * (dtype[i] + dtype[j])
                c(f"pair_coeff {i} {j} {table} {_key(D)} {D!r}")
        c(f"neighbor {float(config.skin)!r} bin")
        c("neigh_modify delay 0 every 1 check yes exclude type 3 3 exclude type 3 4 exclude type 4 4")
        c("group grains type 1 2")
        c("group plate type 3")
        c("group floor type 4")
        c("group mobile union grains plate")
        c(f"timestep {float(config.dt)!r}")
        c("thermo_style custom step")
        c("thermo 0")
        self.config = config
        self.fixed = False

    # ------------------------------------------------------------------ state
    def _sorted(self, name: str) -> np.ndarray:
        lmp = self.lmp
        n = lmp.extract_global("nlocal")
        ids = np.array(lmp.numpy.extract_atom("id")[:n], dtype=np.int64)
        a = np.array(lmp.numpy.extract_atom(name)[:n])
        out = np.empty_like(a)
        out[ids - 1] = a
        return out

    def forces(self) -> np.ndarray:
        """(n_all, 3) per-atom forces by atom id (grains, plate, floor), as LAMMPS last computed them."""
        return self._sorted("f")

    def positions(self) -> np.ndarray:
        """(n_all, 3) positions by atom id, wrapped into the box (compare them by minimum image)."""
        return self._sorted("x")

    def velocities(self) -> np.ndarray:
        return self._sorted("v")

    # ------------------------------------------------------------------ running
    def pair_forces(self) -> np.ndarray:
        """Forces from the pair style alone at the current positions (``run 0`` before any fix)."""
        if self.fixed:
            raise RuntimeError("pair_forces is for the state before the fixes are defined")
        self.lmp.command("run 0 post no")
        return self.forces()

    def add_fixes(self, drag: str = "viscous") -> None:
        """Define the integrating fixes. ``drag``: "viscous" (``fix viscous``, the timed setup) or "spec" (no
        drag fix: :meth:`run_spec` applies the spec's half-explicit, half-implicit drag between one-step
        runs)."""
        if self.fixed:
            if drag != self.fixed:
                raise RuntimeError(f"fixes already defined with drag {self.fixed!r}")
            return
        c, cfg, dim = self.lmp.command, self.config, self.dim
        ext = np.zeros(3)
        ext[:dim] = np.asarray(cfg.plate_ext) / self.n_plate
        c("fix integrate mobile nve")
        if drag == "viscous":
            c(f"fix drag mobile viscous {float(cfg.B_i[0])!r}")
        elif drag != "spec":
            raise ValueError(drag)
        c(f"fix rigidplate plate aveforce {float(ext[0])!r} {float(ext[1])!r} {float(ext[2])!r}")
        if dim == 2:
            c("fix twod all enforce2d")
        self.fixed = drag

    def run(self, steps: int, pre: bool = True) -> float:
        """Advance ``steps`` steps with ``fix viscous``; returns the CPU seconds of this thread it took."""
        self.add_fixes("viscous")
        t = time.thread_time()
        self.lmp.command(f"run {int(steps)} pre {'yes' if pre else 'no'} post no")
        return time.thread_time() - t

    def run_spec(self, steps: int) -> None:
        """Advance ``steps`` steps with the spec's integrator, exactly: one-step runs of plain velocity Verlet
        (pair forces and the plate's fix aveforce only), the velocities scaled by (1 - c) before each and by
        1/(1 + c) after it, c = (B/m) dt / 2 per atom type. Slow (a Python round trip per step): for
        checks."""
        self.add_fixes("spec")
        cfg = self.config
        c = np.zeros(5)
        c[1] = float(cfg.B_i[0]) / self.m_type[1]
        c[2] = float(cfg.B_i[0]) / self.m_type[2]
        c[3] = float(cfg.plate_B) / self.m_type[3]
        c *= 0.5 * float(cfg.dt)
        lmp = self.lmp
        for k in range(int(steps)):
            n = lmp.extract_global("nlocal")
            t = lmp.numpy.extract_atom("type")[:n]
            lmp.numpy.extract_atom("v")[:n] *= (1.0 - c[t])[:, None]
            lmp.command(f"run 1 pre {'yes' if k == 0 else 'no'} post no")
            n = lmp.extract_global("nlocal")
            t = lmp.numpy.extract_atom("type")[:n]
            lmp.numpy.extract_atom("v")[:n] /= (1.0 + c[t])[:, None]

    def timed(self, steps: int, repeats: int = 9) -> tuple[float, float]:
        """(best CPU seconds of this thread, wall seconds of that repeat) for ``steps`` steps."""
        best, wall = np.inf, np.inf
        for _ in range(repeats):
            w = time.perf_counter()
            t = self.run(steps, pre=False)
            w = time.perf_counter() - w
            if t < best:
                best, wall = t, w
        return best, wall

    def close(self) -> None:
        self.lmp.close()
        self.tmp.cleanup()


def _compare(packing, config, steps: int, drag: str, perturb: float = 0.0, seed: int = 0) -> dict:
    from grainshear.engine.integrate import Simulation

    dim, N = packing.dim, packing.N
    if perturb:
        rng = np.random.default_rng(seed)
        packing = packing.copy()
        packing.pos = packing.pos + rng.uniform(-perturb, perturb, packing.pos.shape)
        packing.pos[:, 0] %= packing.L
        if dim == 3:
            packing.pos[:, 2] %= packing.L
    sim = Simulation(packing, config)
    lm = LammpsShear(packing, config)
    try:
        F_l = lm.pair_forces()
        F_g = sim.grain_forces
        dF = float(np.abs(F_l[:N, :dim] - F_g).max())
        plate_g = sim.plate_contact_force
        dP = float(np.abs(F_l[N : N + lm.n_plate, :dim].sum(axis=0) - plate_g).max())
        out = {
            "force_max_abs_diff": dF,
            "grain_force_max": float(np.abs(F_g).max()),
            "plate_force_abs_diff": dP,
            "plate_force": float(np.abs(plate_g).max()),
        }
        if not steps:
            return out
        x0 = lm.positions()
        if drag == "spec":
            lm.run_spec(steps)
        else:
            lm.run(steps)
        sim.run(steps, check=False)
        xl = lm.positions()
        periodic = (0, 2) if dim == 3 else (0,)

        def min_image(d):
            for k in periodic:
                d[..., k] -= lm.L * np.round(d[..., k] / lm.L)
            return d

        dx = np.abs(min_image(xl[:N, :dim] - sim.packing().pos)).max()
        disp = np.abs(min_image(xl[:N, :dim] - x0[:N, :dim])).max()
        # the plate: LAMMPS's plate particle 0 less its offset, against the engine's plate reference point
        dplate = np.abs(min_image((xl[N, :dim] - packing.plate_offsets[0] - sim.plate_pos)[None, :])[0])
        plate_dx = abs(float(sim.plate_pos[0] - packing.plate_pos[0]))
        out.update(
            {
                "steps": steps,
                "drag": drag,
                "pos_max_abs_diff": float(dx),
                "grain_max_displacement": float(disp),
                "pos_rel_diff": float(dx / max(disp, 1e-300)),
                "plate_y_abs_diff": float(dplate[1]),
                "plate_y_rel_diff": float(dplate[1] / sim.plate_pos[1]),
                "plate_x_displacement": plate_dx,
                "plate_x_abs_diff": float(dplate[0]),
                "plate_x_rel_diff": float(dplate[0] / max(plate_dx, 1e-300)),
            }
        )
        return out
    finally:
        lm.close()


def crosscheck(packing, config, steps: int = 100, perturb: float = 0.02) -> dict:
    """The same state in both engines. Three comparisons:

    - ``spec``: pair forces at step 0 (per grain, and the plate's total contact force), then ``steps`` steps
      with LAMMPS integrating the spec's scheme exactly (:meth:`LammpsShear.run_spec`): positions should agree
      to round-off;
    - ``viscous``: the same steps with ``fix viscous`` (the setup that is timed): positions differ by the drag
      discretisation, O(B dt / m) relative to the displacement (the explicit drag lags by dt/2 in one of the
      two half kicks);
    - ``perturbed``: step-0 forces with every grain displaced by up to ``perturb`` D, so that net forces are
      O(K perturb) rather than O(F_tol) of a jammed packing.
    Forces in p D^(d-1), lengths in D.
    """
    return {
        "spec": _compare(packing, config, steps, "spec"),
        "viscous": _compare(packing, config, steps, "viscous"),
        "perturbed": _compare(packing, config, 0, "spec", perturb=perturb),
    }


def lammps_case(packing, config, steps: int, warmup: int, repeats: int = 9) -> dict:
    """ns per grain-step of LAMMPS on ``packing``: ``warmup`` steps, then the best of ``repeats`` runs of
    ``steps`` steps (thread CPU time of the ``run`` command), as the grainshear figure is taken."""
    lm = LammpsShear(packing, config)
    try:
        lm.run(warmup)
        best, wall = lm.timed(steps, repeats)
        return {
            "ns_per_grain_step": best / (steps * packing.N) * 1e9,
            "steps": steps,
            "seconds": wall,
            "timer": f"time.thread_time() around `run N pre no post no`, best of {repeats}",
        }
    finally:
        lm.close()
