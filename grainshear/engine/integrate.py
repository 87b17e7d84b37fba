"""The time loop: a mutable working copy of a Packing advanced by the kernels of :mod:`.kernels`.

:class:`Simulation` owns the arrays the kernels need (grains, plate and floor particles in one position
array, the Verlet list) and converts to and from :class:`~grainshear.model.state.Packing`. Protocols
(:mod:`grainshear.protocols`) drive it block by block; it knows nothing of MS packings beyond the stopping
rule the kernel applies.
"""

from __future__ import annotations

import numpy as np

from ..errors import SimulationError
from ..model.laws import floor_code, law_code
from ..model.state import Packing
from . import kernels as kn
from .config import EngineConfig
from .kernels import containers as kc
from .kernels.neighbours import build_verlet, pair_geometry_kernel

__all__ = ["EngineConfig", "Simulation", "ERROR_TEXT", "STATE_ARRAYS"]

#: the arrays that, with ``step``, are the whole mutable state of a :class:`Simulation` between two calls of
#: ``run`` (positions and velocities in the engine's cell order, the permutation, the Verlet list and its
#: reference positions, the plate, the counters): what a checkpoint saves to continue bit for bit
STATE_ARRAYS = (
    "x",
    "v",
    "F",
    "diam",
    "mass",
    "inv_m",
    "B_i",
    "bm",
    "kc",
    "image",
    "touch",
    "perm",
    "wall_F",
    "plate_pos",
    "plate_vel",
    "plate_off",
    "plate_shift",
    "x_ref",
    "plate_ref",
    "nb_start",
    "nb_j",
    "nb_img",
    "counters",
)
#: the arrays whose length may differ from a fresh Simulation's (the Verlet list grows as needed)
_GROWING = ("nb_j", "nb_img")

ERROR_TEXT = {
    kn.ERR_NONFINITE: "a force or velocity became NaN or infinite; try a smaller dt_factor",
    kn.ERR_OVERLAP: "two particles overlap by more than half their contact distance; try a smaller dt_factor "
    "or a larger kappa",
    kn.ERR_ABOVE_PLATE: "a grain escaped through the top plate",
    kn.ERR_BELOW_FLOOR: "a grain fell through the floor",
}


class Simulation:
    """Working state of one system; ``run`` advances it, ``packing`` returns a Packing snapshot.

    Parameters
    ----------
    packing : Packing, the initial state (copied; not modified).
    config : EngineConfig.
    """

    def __init__(self, packing: Packing, config: EngineConfig):
        self.config = config
        self.meta = dict(packing.meta)
        #: wall-clock seconds of the protocol stage that last drove it (set by that stage)
        self.wall_seconds = 0.0
        #: the step a checkpoint restored this simulation to (None: it was not resumed)
        self.resumed_from: int | None = None
        self.N = N = packing.N
        self.dim = dim = packing.dim
        self.L = float(packing.box[0])
        self.n_plate = packing.plate_offsets.shape[0]
        self.n_floor = packing.floor_pos.shape[0]
        n_all = N + self.n_plate + self.n_floor
        self.x = np.zeros((n_all, dim))
        self.x[:N] = packing.pos
        self.x[N + self.n_plate :] = packing.floor_pos
        self.v = packing.vel.copy()
        self.F = np.zeros((n_all, dim))
        self.diam = np.concatenate([packing.diam, np.ones(self.n_plate + self.n_floor)])
        self.mass = packing.mass.copy()
        self.inv_m = 1.0 / self.mass
        self.B_i = np.ascontiguousarray(config.B_i, dtype=np.float64)
        if self.B_i.shape != (N,):
            raise ValueError("B_i must have shape (N,)")
        # per-grain constants of the half-implicit kicks, permuted with the grains
        self.bm = self.B_i * self.inv_m
        self.kc = 1.0 / (1.0 + 0.5 * config.dt * self.bm)
        self.image = packing.image.copy()
        self.touch = np.zeros(N, dtype=np.bool_)
        #: perm[k]: original index of the grain the engine keeps in slot k (grains are sorted by cell)
        self.perm = np.arange(N, dtype=np.int64)
        self.wall_F = np.zeros(dim)
        self.plate_pos = packing.plate_pos.copy()
        self.plate_vel = packing.plate_vel.copy()
        self.plate_off = packing.plate_offsets.copy()
        self.plate_shift = np.zeros((self.n_plate, dim))
        self.plate_ext = np.ascontiguousarray(config.plate_ext, dtype=np.float64)
        self.x_ref = np.zeros((N, dim))
        self.plate_ref = np.zeros(dim)
        self.nb_start = np.zeros(N + 1, dtype=kn.NB_START_DTYPE)
        cap = max(256, (8 if dim == 2 else 24) * n_all)
        self.nb_j = np.zeros(cap, dtype=kn.NB_INDEX_DTYPE)
        self.nb_img = np.zeros((cap, 2), dtype=np.int8)
        #: the list's per-pair constants (periodic shift, D_ij), derived from the list (not part of the state)
        self.nb_geo = np.zeros((cap, dim))
        self.counters = np.zeros(4, dtype=np.int64)
        self.step = 0
        self.law = law_code(config.law)
        self.floor_kind = floor_code(config.floor)
        self.plate_check_scale = 1.0 if config.plate_check == "total" else 1.0 / max(self.n_plate, 1)
        self.rebuild()
        self.compute_forces()

    # ------------------------------------------------------------------ kernels
    def containers(self, n_check: int | None = None):
        """The kernels' containers of this simulation (:mod:`.kernels.containers`): (Grains, Bounds,
        Verlet, Model), holding its own arrays. ``n_check`` overrides the configuration's."""
        if self.nb_geo.shape != (self.nb_j.shape[0], self.dim):
            self.nb_geo = np.zeros((self.nb_j.shape[0], self.dim))
        return (
            kc.grains_of(self),
            kc.bounds_of(self),
            kc.verlet_of(self),
            kc.model_of(self, n_check),
        )

    def take_verlet(self, nb) -> None:
        """Keep the (possibly reallocated) list arrays a kernel returned."""
        self.nb_start, self.nb_j, self.nb_img, self.nb_geo = nb.start, nb.j, nb.img, nb.geo

    def rebuild(self) -> None:
        """Wrap positions and rebuild the Verlet list now (not counted in ``rebuilds``)."""
        g, _b, nb, _m = self.containers()
        kn.wrap_kernel(
            self.x, self.image, self.N, self.n_plate, self.plate_pos, self.plate_off, self.plate_shift,
            self.L, self.dim,
        )  # fmt: skip
        if self.N:
            kn.sort_kernel(g, self.N, self.L, self.dim, float(self.diam.max()) + self.config.skin)
        nb = build_verlet(self.x, self.diam, self.N, self.L, self.dim, self.config.skin, nb)
        self.take_verlet(nb)
        self.x_ref[:] = self.x[: self.N]
        self.plate_ref[:] = self.plate_pos

    def compute_forces(self, want_energy: bool = False) -> float:
        """Forces (no damping) at the current positions into ``self.F``; returns U if asked (else 0)."""
        g, b, nb, m = self.containers()
        pair_geometry_kernel(self.diam, self.N, self.L, self.dim, nb.start, nb.j, nb.img, nb.geo)
        U, bad = kn.forces_kernel(g, b, nb, m, want_energy)
        if bad:
            raise SimulationError(ERROR_TEXT[kn.ERR_OVERLAP], self.step)
        return U

    def run(
        self,
        n_steps: int,
        x0_plate: float = 0.0,
        y0_plate: float = 1.0,
        strain_cap: float = 0.0,
        check: bool = True,
    ) -> int:
        """Advance up to ``n_steps`` steps; return the kernel's status (MS_REACHED, STRAIN_CAP or RAN_OUT).

        With ``check`` False the MS rule is never applied (n_check is set beyond the run).
        Raises SimulationError on a numerical failure, naming the step.
        """
        n_check = self.config.n_check if check else np.iinfo(np.int64).max
        d = kc.drive_of(self.step, n_steps, x0_plate, y0_plate, strain_cap)
        status, done = self._advance(self.containers(n_check), d)
        self.step += int(done)
        if status < 0:
            raise SimulationError(ERROR_TEXT[status], self.step)
        return int(status)

    def _advance(self, containers, d) -> tuple[int, int]:
        """The driver of this engine over (Grains, Bounds, Verlet, Model) and a Drive: (status, steps)."""
        g, b, nb, m = containers
        status, done, nb = kn.run_kernel(g, b, nb, m, d)
        self.take_verlet(nb)
        return status, done

    # ------------------------------------------------------------------ state
    def get_state(self) -> dict[str, np.ndarray]:
        """The whole mutable state, ``{name: array}`` (:data:`STATE_ARRAYS` and ``step``), as copies."""
        out = {name: np.array(getattr(self, name), copy=True) for name in STATE_ARRAYS}
        out["step"] = np.array(self.step, dtype=np.int64)
        return out

    def set_state(self, state: dict) -> None:
        """Restore a state of :meth:`get_state` (of a Simulation of the same packing and configuration).

        Raises ValueError when an array is missing or its dtype or shape does not match this Simulation's.
        """
        for name in STATE_ARRAYS:
            if name not in state:
                raise ValueError(f"state lacks {name!r}")
            old, new = getattr(self, name), np.asarray(state[name])
            same = new.shape == old.shape or (name in _GROWING and new.shape[1:] == old.shape[1:])
            if new.dtype != old.dtype or not same:
                raise ValueError(
                    f"state array {name!r} is {new.dtype}{new.shape}, this simulation's {old.dtype}{old.shape}"
                )
        for name in STATE_ARRAYS:
            setattr(self, name, np.array(state[name], copy=True))
        self.step = int(np.asarray(state["step"]))
        _g, _b, nb, _m = self.containers()
        pair_geometry_kernel(self.diam, self.N, self.L, self.dim, nb.start, nb.j, nb.img, nb.geo)

    # ------------------------------------------------------------------ observables
    def original_order(self, a: np.ndarray) -> np.ndarray:
        """A per-grain array of the engine (sorted by cell) in the grains' original order."""
        out = np.empty_like(a)
        out[self.perm] = a
        return out

    @property
    def grain_forces(self) -> np.ndarray:
        """(N, dim) net force on each grain (contacts, boundaries, body forces; no damping), original order."""
        return self.original_order(self.F[: self.N])

    @property
    def plate_contact_force(self) -> np.ndarray:
        """(dim,) total contact force of the grains on the plate."""
        return self.F[self.N : self.N + self.n_plate].sum(axis=0)

    @property
    def floor_contact_force(self) -> np.ndarray:
        """(dim,) total force of the grains on the floor: its particles, or the flat wall (normal contact
        forces and the tangential load it takes from touching grains)."""
        if self.floor_kind == 1:
            return self.wall_F.copy()
        return self.F[self.N + self.n_plate :].sum(axis=0)

    def residual(self) -> float:
        """Largest net force on a grain or, per particle, on the plate (the quantity MS compares to F_tol)."""
        r = float(np.sqrt((self.grain_forces**2).sum(axis=1).max())) if self.N else 0.0
        if self.n_plate:
            fp = (self.plate_contact_force + self.plate_ext) * self.plate_check_scale
            r = max(r, float(np.sqrt((fp**2).sum())))
        return r

    def max_speed(self) -> float:
        s = float(np.sqrt((self.v**2).sum(axis=1).max())) if self.N else 0.0
        if self.n_plate:
            s = max(s, float(np.sqrt((self.plate_vel**2).sum())))
        return s

    def kinetic_energy(self) -> float:
        ke = 0.5 * float((self.mass[:, None] * self.v**2).sum())
        return ke + 0.5 * self.n_plate * float((self.plate_vel**2).sum())

    def potential_energy(self) -> float:
        F_saved, W_saved, T_saved = self.F.copy(), self.wall_F.copy(), self.touch.copy()
        U = self.compute_forces(want_energy=True)
        self.F[:], self.wall_F[:], self.touch[:] = F_saved, W_saved, T_saved
        return U

    @property
    def rebuilds(self) -> int:
        return int(self.counters[0])

    def packing(self, meta: dict | None = None) -> Packing:
        """A Packing snapshot of the current state (positions wrapped into [0, L))."""
        x = self.original_order(self.x[: self.N])
        image = self.original_order(self.image)
        for k in range(0, self.dim, 2):
            c = np.floor(x[:, k] / self.L)
            x[:, k] -= c * self.L
            image[:, k] += c.astype(np.int64)
            over = x[:, k] >= self.L
            x[over, k] -= self.L
            image[over, k] += 1
        box = np.zeros(self.dim)
        box[0] = self.L
        if self.dim == 3:
            box[2] = self.L
        return Packing(
            pos=x,
            vel=self.original_order(self.v),
            diam=self.original_order(self.diam[: self.N]),
            mass=self.original_order(self.mass),
            box=box,
            plate_pos=self.plate_pos.copy(),
            plate_vel=self.plate_vel.copy(),
            plate_offsets=self.plate_off.copy(),
            floor_pos=self.x[self.N + self.n_plate :].copy(),
            meta=dict(self.meta if meta is None else meta),
            image=image,
        )
