"""Frictional grains: :class:`FrictionalSimulation`, the :class:`~.integrate.Simulation` of grains with
Coulomb friction, tangential springs and rotations (kernels in :mod:`.kernels.friction`), and
:func:`simulation_for`, which picks the engine a configuration asks for (friction 0: the frictionless one).

Units: D = m = p = 1 (simple shear). Moments of inertia I = m D^2 / 8 (2D disks) and m D^2 / 10 (3D
spheres); angular velocities in the time unit of the geometry.
"""

from __future__ import annotations

import numpy as np

from ..errors import SimulationError
from ..model.state import Packing
from . import kernels as kn
from .config import EngineConfig
from .integrate import ERROR_TEXT, Simulation
from .kernels import containers as kc
from .kernels import friction as fk
from .kernels.history import friction_rebuild_kernel, new_verlet, pair_keys_kernel
from .kernels.neighbours import pair_geometry_kernel

__all__ = ["FrictionalSimulation", "simulation_for", "inertia_factor"]

#: the frictional engine's state beyond the frictionless one's: angular velocities, 2D angles, torques and
#: each listed pair's tangential spring
FRICTION_STATE = ("omega", "theta", "T", "hist", "work")
TORQUE_ARMS = ("radius", "lammps")


def inertia_factor(dim: int) -> float:
    """I / (m D^2): 1/8 for a disk (2D), 1/10 for a sphere (3D)."""
    return 0.125 if dim == 2 else 0.1


def simulation_for(packing: Packing, config: EngineConfig) -> Simulation:
    """The engine of ``config``: :class:`FrictionalSimulation` when ``config.friction`` > 0, else the
    frictionless :class:`~.integrate.Simulation` (bit for bit the engine without friction)."""
    if config.friction > 0.0:
        return FrictionalSimulation(packing, config)
    return Simulation(packing, config)


class FrictionalSimulation(Simulation):
    """A :class:`~.integrate.Simulation` with friction (``config.friction`` = mu > 0): the same arrays,
    plus ``omega`` (N, 1) in 2D or (N, 3) in 3D, ``theta`` (N,) (2D angles; zeros in 3D), the torques ``T``
    and the tangential stretch ``hist`` of every listed pair. Grains keep their order (no cell sort), so
    ``perm`` is the identity. Either floor: the frozen lattice (its particles are contact partners like any
    other) or the flat no-slip wall, on which a touching grain's contact point is held at rest (it may roll,
    not slide: :func:`.kernels.friction.flat_floor_kernel` and :func:`.kernels.friction.floor_roll_kernel`);
    simple shear, or the riverbed's body forces (gravity, the flow's drag B_i v0 y_i / H; the rotational drag
    is against the lab frame, not the flow's vorticity).
    """

    def __init__(self, packing: Packing, config: EngineConfig):
        if config.torque_arm not in TORQUE_ARMS:
            raise ValueError(f"torque_arm must be one of {TORQUE_ARMS} (got {config.torque_arm!r})")
        N, dim = packing.N, packing.dim
        self.nrot = 1 if dim == 2 else 3
        self.omega = np.zeros((N, self.nrot))
        self.theta = np.zeros(N)
        if packing.omega is not None:
            self.omega[:] = np.asarray(packing.omega, dtype=np.float64).reshape(N, self.nrot)
        if packing.theta is not None:
            self.theta[:] = packing.theta
        self.T = np.zeros((N, self.nrot))
        self.work = np.zeros(2)
        self._contacts = packing.contacts
        self.hist = np.zeros((0, dim))
        self.arm = TORQUE_ARMS.index(config.torque_arm)
        # before the first force evaluation (the flat floor's rolling constraint needs it)
        self.inv_I = 1.0 / (inertia_factor(dim) * np.asarray(packing.mass) * np.asarray(packing.diam) ** 2)
        self.br = np.zeros(N)  # set below, once the frictionless set-up has made B_i / m_i
        super().__init__(packing, config)
        self.br = config.rot_drag * self.bm

    # ------------------------------------------------------------------ kernels
    def rebuild(self) -> None:
        """Wrap positions, rebuild the Verlet list and carry every contact's tangential stretch over."""
        if self.hist.shape[0] != self.nb_j.shape[0]:
            # the first build: the old list is the packing's contacts (grain order is the packing's)
            self.hist = np.zeros((self.nb_j.shape[0], self.dim))
            self.nb_start[:] = 0
            if self._contacts is not None:
                pairs, key, xi = self._contacts
                self._load_contacts(pairs, key, xi)
        g, b, nb, _m = self.containers()
        # a Python-side rebuild is not counted in ``rebuilds`` (scratch counters)
        nb, spin = friction_rebuild_kernel(
            g, b, new_verlet(nb, np.zeros(4, dtype=np.int64)), self.spin(), self.N, self.L, self.dim,
            self.config.skin,
        )  # fmt: skip
        self.take_verlet(nb)
        self.hist = spin.hist

    def spin(self) -> kc.Spin:
        """The rotational container of the kernels (:class:`~.kernels.containers.Spin`), its own arrays."""
        return kc.Spin(self.omega, self.theta, self.T, self.inv_I, self.br, self.hist, self.work)

    def tangential(self) -> kc.Tangential:
        c = self.config
        return kc.Tangential(float(c.kt_ratio), float(c.friction), int(self.arm))

    def _load_contacts(self, pairs, key, xi) -> None:
        """Put a packing's contacts (i, j, key, xi) in as a list whose keys give back ``key``."""
        pairs = np.asarray(pairs, dtype=np.int64)
        order = np.lexsort((pairs[:, 1], pairs[:, 0]))
        pairs, key, xi = pairs[order], np.asarray(key)[order], np.asarray(xi)[order]
        n = pairs.shape[0]
        counts = np.bincount(pairs[:, 0], minlength=self.N) if n else np.zeros(self.N, dtype=np.int64)
        self.nb_start[:] = np.concatenate([[0], np.cumsum(counts)]).astype(self.nb_start.dtype)
        cap = max(self.nb_j.shape[0], n)
        self.nb_j = np.zeros(cap, dtype=kn.NB_INDEX_DTYPE)
        self.nb_img = np.zeros((cap, 2), dtype=np.int8)
        self.hist = np.zeros((cap, self.dim))
        self.nb_j[:n] = pairs[:, 1]
        self.hist[:n] = xi
        # the stored image of each pair such that pair_keys_kernel gives back its key
        jx, jz = self._image_of(pairs[:, 1])
        self.nb_img[:n, 0] = key[:, 0] - self.image[pairs[:, 0], 0] + jx
        if self.dim == 3:
            self.nb_img[:n, 1] = key[:, 1] - self.image[pairs[:, 0], 2] + jz

    def _image_of(self, j: np.ndarray):
        """(image x, image z) of particles j as the pair keys count them."""
        jx = np.zeros(j.shape, dtype=np.int64)
        jz = np.zeros(j.shape, dtype=np.int64)
        g = j < self.N
        jx[g] = self.image[j[g], 0]
        if self.dim == 3:
            jz[g] = self.image[j[g], 2]
        p = (j >= self.N) & (j < self.N + self.n_plate)
        jx[p] = np.round(self.plate_shift[j[p] - self.N, 0] / self.L).astype(np.int64)
        if self.dim == 3:
            jz[p] = np.round(self.plate_shift[j[p] - self.N, 2] / self.L).astype(np.int64)
        return jx, jz

    def compute_forces(self, want_energy: bool = False) -> float:
        """Forces and torques of the stored tangential stretches (no update) into ``F`` and ``T``; returns
        the normal plus tangential spring energy if asked (else 0)."""
        U = self.contact_energies()
        return U[0] + U[1] if want_energy else 0.0

    def contact_energies(self, update: bool = False) -> np.ndarray:
        """Evaluate the contacts now: (normal energy, spring energy, frictional work, contacts, sliding)."""
        stats = np.zeros(5)
        g, b, nb, m = self.containers()
        pair_geometry_kernel(self.diam, self.N, self.L, self.dim, nb.start, nb.j, nb.img, nb.geo)
        spin = self.spin()
        bad = fk.friction_forces_kernel(g, b, nb, spin, m, self.tangential(), update, True, stats)
        fk.body_forces_kernel(
            self.F, self.x, self.mass, self.B_i, self.N, self.config.gravity, self.config.flow_rate
        )
        if self.floor_kind == 1:
            U_wall, bad_wall = fk.flat_floor_kernel(g, spin, b, m, True)
            stats[0] += U_wall
            bad = bad or bad_wall
        if bad:
            raise SimulationError(ERROR_TEXT[kn.ERR_OVERLAP], self.step)
        return stats

    def _advance(self, containers, d) -> tuple[int, int]:
        """As :meth:`.integrate.Simulation.run`, with rotations and tangential springs
        (:func:`.kernels.friction.friction_run_kernel`); the MS test also asks |T_i| / a_i < F_tol and
        a_i |w_i| < v_tol of every grain (a_i = D_i / 2)."""
        g, b, nb, m = containers
        status, done, nb, spin = fk.friction_run_kernel(g, b, nb, self.spin(), m, self.tangential(), d)
        self.take_verlet(nb)
        self.hist = spin.hist
        return status, done

    # ------------------------------------------------------------------ state
    def get_state(self) -> dict[str, np.ndarray]:
        out = super().get_state()
        out.update({name: np.array(getattr(self, name), copy=True) for name in FRICTION_STATE})
        return out

    def set_state(self, state: dict) -> None:
        for name in FRICTION_STATE:
            if name not in state:
                raise ValueError(f"state lacks {name!r}")
        hist = np.asarray(state["hist"])
        nb_j = np.asarray(state["nb_j"])
        if hist.shape != (nb_j.shape[0], self.dim):
            raise ValueError(f"state array 'hist' is {hist.shape}, the list has {nb_j.shape[0]} pairs")
        super().set_state(state)
        for name in FRICTION_STATE:
            setattr(self, name, np.array(state[name], copy=True))

    # ------------------------------------------------------------------ observables
    def residual(self) -> float:
        """Largest net force or torque / radius on a grain, or the plate's force (the MS test's quantity)."""
        r = super().residual()
        if self.N:
            r = max(r, float((np.sqrt((self.T**2).sum(axis=1)) / (0.5 * self.diam[: self.N])).max()))
        return r

    def max_speed(self) -> float:
        s = super().max_speed()
        if self.N:
            s = max(s, float((np.sqrt((self.omega**2).sum(axis=1)) * 0.5 * self.diam[: self.N]).max()))
        return s

    def kinetic_energy(self) -> float:
        """Translational (grains and plate) plus rotational kinetic energy."""
        rot = 0.5 * float(((self.omega**2).sum(axis=1) / self.inv_I).sum())
        return super().kinetic_energy() + rot

    def potential_energy(self) -> float:
        """Normal plus tangential spring energy of the current contacts (the stretches unchanged)."""
        saved = self.F.copy(), self.T.copy(), self.hist.copy(), self.touch.copy(), self.wall_F.copy()
        U = self.contact_energies()
        self.F[:], self.T[:], self.hist[:], self.touch[:], self.wall_F[:] = saved
        return float(U[0] + U[1])

    @property
    def frictional_work(self) -> float:
        """Work done against the Coulomb limit so far (sliding contacts), in p D^d."""
        return float(self.work[0])

    def contacts(self):
        """The contacts carrying a tangential stretch: (pairs (n, 2) i < j or wall, keys (n, 2), xi (n, dim))."""
        n = int(self.nb_start[self.N])
        i = np.repeat(np.arange(self.N), np.diff(self.nb_start.astype(np.int64)))
        j = self.nb_j[:n].astype(np.int64)
        key = np.zeros((n, 2), dtype=np.int64)
        pair_keys_kernel(
            self.image, self.plate_shift, self.N, self.n_plate, self.L, self.dim, self.nb_start, self.nb_j,
            self.nb_img, key,
        )  # fmt: skip
        keep = np.any(self.hist[:n] != 0.0, axis=1)
        return np.stack([i[keep], j[keep]], axis=1), key[keep], self.hist[:n][keep].copy()

    def packing(self, meta: dict | None = None) -> Packing:
        """A Packing snapshot with the angular velocities, 2D angles and tangential stretches."""
        p = super().packing(meta)
        p.omega = self.omega.copy()
        p.theta = self.theta.copy()
        pairs, key, xi = self.contacts()
        # keys count unwrapped positions (pos + image L), which re-wrapping leaves as they are
        p.contacts = (pairs, key, xi)
        return p
