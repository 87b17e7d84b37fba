"""The host side of the batched backend: the arrays of R replica slots on one Warp device, advanced in
segments ending at each replica's next MS check (or step cap); :mod:`.scheduler` feeds runs through them.

All replicas of a batch have the same N, plate and floor (one (Sigma, L) point); each slot holds one run at a
time and is refilled with the next run when its run ends. The integrator, the MS test, the caps and the
statuses are those of :func:`grainshear.engine.kernels.run_kernel` and
:func:`grainshear.protocols.stages.iter_stage`, replica by replica: the same step counts on non-chaotic runs,
values equal to round-off (the summation order of the forces differs: gathered rows here, a sorted half list
there). Units are the caller's (D = m = p = 1 for shear).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: a replica's bad_step while it has had no step with an overlap (the largest int32)
NO_BAD_STEP = np.iinfo(np.int32).max


def warp_module():
    """The ``warp`` module, initialised quietly; ImportError with the fix when the extra is not installed."""
    try:
        import warp as wp
    except ImportError as exc:  # pragma: no cover - the test extra installs it
        raise ImportError(
            "the batched backend needs NVIDIA Warp: pip install 'grainshear[batched]' (or warp-lang)"
        ) from exc
    wp.config.quiet = True
    wp.init()
    return wp


def default_device() -> str:
    """ "cuda:0" when Warp sees an NVIDIA GPU, else "cpu"."""
    wp = warp_module()
    return "cuda:0" if wp.get_cuda_device_count() > 0 else "cpu"


@dataclass(frozen=True)
class BatchConfig:
    """The constants shared by every replica of a batch (units of :mod:`grainshear.units`).

    K, law (0 inverse, 1 linear), dt, skin, F_tol, v_tol, n_check, plate_ext (dim,) F_ext, plate_B,
    plate_check_scale (1: the plate's total force, 1/n_plate: per particle), max_steps (the step cap),
    strain_cap (0: none).
    """

    K: float
    law: int
    dt: float
    skin: float
    F_tol: float
    v_tol: float
    n_check: int
    plate_ext: np.ndarray
    plate_B: float
    plate_check_scale: float
    max_steps: int
    strain_cap: float


@dataclass
class Job:
    """One run: its Sigma = 0 packing (a :class:`~grainshear.model.state.Packing`), its (N,) drag B_i, and
    what the loop records: ``code`` (a run_kernel status or error code), ``steps``, ``final`` (dict of arrays),
    ``error_step``, ``moves`` (how often its state was moved to a lower slot); with the FIRE finish ``fire`` and
    ``extras`` (see :class:`.handover.FireHandover`)."""

    packing: object
    B_i: np.ndarray
    tag: object = None
    code: int | None = None
    steps: int = 0
    error_step: int = 0
    final: dict = field(default_factory=dict)
    moves: int = 0
    #: the FIRE finish's bookkeeping (:mod:`.handover`; None without it) and what the hand-over adds
    fire: np.ndarray | None = None
    extras: dict = field(default_factory=dict)
    #: (packing, step): the state the run goes on from in its next slot (None: its packing at step 0)
    resume: tuple | None = None


class BatchedShear:
    """R slots of simple shear (2D or 3D) on one Warp device.

    Parameters
    ----------
    template : Packing, any packing of the point (gives N, dim, L, plate offsets, floor).
    config : BatchConfig; slots : int >= 1, replicas advanced together; device : "cpu", "cuda:0", ...
    y_top : float, the height in D the cell grid covers (particles above share its top row: still exact).
    """

    def __init__(self, template, config: BatchConfig, slots: int, device: str, y_top: float):
        from . import kernels as bk

        self.wp = wp = warp_module()
        self.bk = bk
        self.config = c = config
        self.device = device
        self.R = R = int(slots)
        self.dim = dim = template.dim
        self.N = N = template.N
        self.L = L = float(template.box[0])
        self.n_plate = n_plate = template.plate_offsets.shape[0]
        self.n_floor = template.floor_pos.shape[0]
        if n_plate == 0:
            raise ValueError("the batched backend drives a plate: the packing has none")
        self.n_all = n_all = N + n_plate + self.n_floor
        self.nm = nm = N + n_plate
        self.h = 0.5 * c.dt
        dmax = max(float(template.diam.max()), 1.0)
        cs = dmax + c.skin
        self.ncx = max(1, int(L / cs))
        self.ncz = max(1, int(L / cs)) if dim == 3 else 1
        self.y0 = -0.5
        span = float(y_top) - self.y0
        self.ncy = max(1, int(span / cs))
        self.hx = self.ncx / L
        self.hy = self.ncy / span
        self.ncell = self.ncx * self.ncy * self.ncz
        # fixed capacities (a cell holds at most ~5 grains in 2D, ~8 in 3D; a row of a jammed packing <= 7 in 2D,
        # <= 14 in 3D, measured): a replica that outgrows one fails with OVERFLOW, never runs on with a short list
        cell_cap = 16 if dim == 2 else 24
        nb_cap = 16 if dim == 2 else 32

        def z(n, dtype):
            return wp.zeros(n, dtype=dtype, device=device)

        v3 = wp.vec3d
        self.x, self.F = z(R * n_all, v3), z(R * n_all, v3)
        self.v, self.x_ref = z(R * N, v3), z(R * N, v3)
        self.inv_m, self.bm, self.kc = z(R * N, wp.float64), z(R * N, wp.float64), z(R * N, wp.float64)
        self.diam = z(R * n_all, wp.float64)
        self.image = z(R * N, wp.vec3i)
        self.plate_pos, self.plate_vel = z(R, v3), z(R, v3)
        self.plate_ref, self.Fp = z(R, v3), z(R, v3)
        off = np.zeros((n_plate, 3))
        off[:, :dim] = template.plate_offsets
        self.plate_off = wp.array(off, dtype=v3, device=device)
        self.plate_offsets = template.plate_offsets.copy()
        self.floor_pos = template.floor_pos.copy()
        self.plate_shift = z(R * n_plate, v3)
        self.fmax2, self.vmax2 = z(R, wp.float64), z(R, wp.float64)
        names = (
            "moved",
            "step",
            "active",
            "force",
            "need",
            "nonfinite",
            "below",
            "above",
            "overflow",
            "rebuilds",
        )
        for name in names:
            setattr(self, name, z(R, wp.int32))
        self.bad_step = wp.full(R, NO_BAD_STEP, dtype=wp.int32, device=device)
        self.cell_count = z(R * self.ncell, wp.int32)
        self.cells = wp.zeros((R * self.ncell, cell_cap), dtype=wp.int32, device=device)
        self.nb = wp.zeros((R * nm, nb_cap), dtype=wp.int32, device=device)
        self.nb_n = z(R * nm, wp.int32)
        self.slot_steps = np.zeros(R, dtype=np.int64)
        self.is_active = np.zeros(R, dtype=bool)
        self.mass = np.zeros((R, N))
        self._cpu = wp.get_device(device).is_cpu
        #: the launches cover slots 0 .. R_launch - 1 (see :meth:`move` and :meth:`shrink`)
        self.R_launch = R
        #: elements of each device array that belong to one slot
        self._per_slot = dict.fromkeys(("x", "F", "diam"), n_all)
        self._per_slot.update(dict.fromkeys(("v", "x_ref", "inv_m", "bm", "kc", "image"), N))
        one = ("plate_pos", "plate_vel", "plate_ref", "Fp", "fmax2", "vmax2", "bad_step", *names)
        self._per_slot.update(dict.fromkeys(one, 1))
        self._per_slot.update({"nb": nm * nb_cap})
        self._per_slot.update({"plate_shift": n_plate, "nb_n": nm})
        self._record()

    # ----------------------------------------------------------------- launches
    def _record(self) -> None:
        """Build every launch once (``record_cmd``): a step is then a few calls with no argument packing."""
        wp, bk, c = self.wp, self.bk, self.config
        R, N, nm = self.R_launch, self.N, self.nm
        f64 = wp.float64
        bt = bk.Batch()
        bt.N, bt.n_plate, bt.n_all, bt.L = N, self.n_plate, self.n_all, f64(self.L)
        bt.h, bt.dt, bt.half_skin2 = f64(self.h), f64(c.dt), f64(0.25 * c.skin * c.skin)
        bt.skin, bt.K, bt.law = f64(c.skin), f64(c.K), int(c.law)
        pl = bk.Plate()
        pl.pos, pl.vel, pl.ref, pl.F = self.plate_pos, self.plate_vel, self.plate_ref, self.Fp
        pl.off, pl.shift, pl.B = self.plate_off, self.plate_shift, f64(c.plate_B)
        pl.ext = wp.vec3d(*[float(c.plate_ext[k]) if k < self.dim else 0.0 for k in range(3)])
        grid = bk.CellGrid()
        grid.hx, grid.hy, grid.y0 = f64(self.hx), f64(self.hy), f64(self.y0)
        grid.ncx, grid.ncy, grid.ncz = self.ncx, self.ncy, self.ncz
        pa, fl, ls = (self._arrays(kind) for kind in (bk.Particles, bk.Flags, bk.Lists))

        def rec(kernel, dim, *inputs):
            return wp.launch(kernel, dim=dim, inputs=list(inputs), device=self.device, record_cmd=True)

        def plate(mask, kick2, drift):
            return rec(bk.plate_kernel, R, mask, bt, pa, pl, fl, kick2, drift)

        def grain(kick2, drift):
            return rec(bk.grain_kernel, R * N, bt, pa, fl, kick2, drift)

        self.cmd_drift = [plate(self.active, 0, 1), grain(0, 1)]
        self.cmd_fused = [plate(self.active, 1, 1), grain(1, 1)]
        self.cmd_kick2 = [plate(self.active, 1, 0), grain(1, 0)]
        self.cmd_plate_sum = plate(self.force, 2, 0)
        self.cmd_rebuild = [
            rec(bk.rebuild_begin_kernel, R, pl, fl, ls, self.ncell),
            rec(bk.bin_kernel, R * self.n_all, bt, pa, pl, fl, ls, grid),
            rec(bk.list_kernel, R * nm, bt, pa, fl, ls, grid),
        ]
        self.cmd_forces = rec(bk.forces_kernel, R * nm, self.active, bt, pa, fl, ls)
        self.cmd_forces_fresh = rec(bk.forces_kernel, R * nm, self.force, bt, pa, fl, ls)
        self.cmd_check = rec(bk.check_kernel, R * N, bt, pa, pl, fl, 1)
        self._moved_view = self.moved.numpy() if self._cpu else None
        self._active_view = self.active.numpy() if self._cpu else None

    def _arrays(self, kind):
        """An instance of the Warp struct ``kind`` whose fields are this engine's device arrays of their names."""
        out = kind()
        for name in kind.vars:
            setattr(out, name, getattr(self, name))
        return out

    def _put(self, arr, offset: int, values) -> None:
        """Write ``values`` into ``arr[offset : offset + len(values)]`` on the device."""
        src = self.wp.array(np.ascontiguousarray(values), dtype=arr.dtype, device=self.device)
        self.wp.copy(arr, src, dest_offset=offset, src_offset=0, count=src.shape[0])

    def _get(self, arr, offset: int, count: int) -> np.ndarray:
        """A host copy of ``arr[offset : offset + count]`` (on a GPU only that part is transferred)."""
        if self._cpu:
            return arr.numpy()[offset : offset + count].copy()
        part = self.wp.empty(count, dtype=arr.dtype, device=self.device)
        self.wp.copy(part, arr, dest_offset=0, src_offset=offset, count=count)
        return part.numpy()

    @staticmethod
    def _v3(a: np.ndarray) -> np.ndarray:
        out = np.zeros((a.shape[0], 3))
        out[:, : a.shape[1]] = a
        return out

    # ----------------------------------------------------------------- slots
    def load(self, slot: int, packing, B_i: np.ndarray) -> None:
        """Put a run's Sigma = 0 packing into ``slot`` (step 0); :meth:`start` then computes its forces."""
        r, N, n_all, dim = int(slot), self.N, self.n_all, self.dim
        if packing.N != N or packing.dim != dim or float(packing.box[0]) != self.L:
            raise ValueError("every packing of a batch must have the template's N, dim and L")
        if not np.array_equal(packing.plate_offsets, self.plate_offsets):
            raise ValueError("every packing of a batch must have the same plate")
        x = np.zeros((n_all, 3))
        x[:N, :dim] = packing.pos
        x[N + self.n_plate :, :dim] = packing.floor_pos
        x[N : N + self.n_plate, :dim] = packing.plate_pos + packing.plate_offsets
        diam = np.concatenate([packing.diam, np.ones(self.n_plate + self.n_floor)])
        inv_m = 1.0 / packing.mass
        bm = np.asarray(B_i, dtype=np.float64) * inv_m
        kc = 1.0 / (1.0 + 0.5 * self.config.dt * bm)
        img = np.zeros((N, 3), dtype=np.int32)
        img[:, :dim] = packing.image
        self._put(self.x, r * n_all, x)
        self._put(self.F, r * n_all, np.zeros((n_all, 3)))
        self._put(self.v, r * N, self._v3(packing.vel))
        self._put(self.diam, r * n_all, diam)
        self._put(self.inv_m, r * N, inv_m)
        self._put(self.bm, r * N, bm)
        self._put(self.kc, r * N, kc)
        self._put(self.image, r * N, img)
        self._put(self.plate_shift, r * self.n_plate, np.zeros((self.n_plate, 3)))
        one = np.zeros((1, 3))
        for arr, val in ((self.plate_pos, packing.plate_pos), (self.plate_vel, packing.plate_vel)):
            one[0, :] = 0.0
            one[0, :dim] = val
            self._put(arr, r, one.copy())
        for arr, val in (
            (self.step, 0),
            (self.active, 1),
            (self.force, 1),
            (self.rebuilds, 0),
            (self.moved, 0),
        ):
            self._put(arr, r, np.array([val], dtype=np.int32))
        for arr in (self.nonfinite, self.below, self.above, self.overflow):
            self._put(arr, r, np.zeros(1, dtype=np.int32))
        self._put(self.bad_step, r, np.array([NO_BAD_STEP], dtype=np.int32))
        self.mass[r] = packing.mass
        self.slot_steps[r] = 0
        self.is_active[r] = True

    def load_at(self, slot: int, packing, B_i: np.ndarray, step: int) -> None:
        """:meth:`load` a run's state at its step ``step`` (a run that goes on from there, as after the FIRE
        finish's rejected attempt on the host): the MS checks and caps count from its step 0."""
        self.load(slot, packing, B_i)
        self._put(self.step, int(slot), np.array([int(step)], dtype=np.int32))
        self.slot_steps[slot] = int(step)

    def release(self, slot: int) -> None:
        """Stop advancing ``slot`` (its threads return at once from then on)."""
        self._put(self.active, int(slot), np.zeros(1, dtype=np.int32))
        self.is_active[slot] = False

    def move(self, src: int, dst: int) -> None:
        """Move the run in slot ``src`` to the free slot ``dst`` (every array of the slot, the neighbour rows
        included: it goes on bit for bit as it would have); ``src`` is released."""
        wp, src, dst = self.wp, int(src), int(dst)
        for name, per in self._per_slot.items():
            arr = getattr(self, name)
            wp.copy(arr, arr, dest_offset=dst * per, src_offset=src * per, count=per)
        self.slot_steps[dst] = self.slot_steps[src]
        self.is_active[dst] = self.is_active[src]
        self.mass[dst] = self.mass[src]
        self.release(src)

    def shrink(self, n: int) -> None:
        """Launch over the first ``n`` slots only (the others must be free): finished runs stop costing."""
        self.R_launch = max(1, min(int(n), self.R))
        self._record()

    def start(self) -> None:
        """Build the lists of the slots just loaded and compute their forces and plate force (F = F(x))."""
        for cmd in self.cmd_rebuild:
            cmd.launch()
        self.cmd_forces_fresh.launch()
        self.cmd_plate_sum.launch()
        self.force.zero_()

    def _rebuild_if_needed(self) -> None:
        if self._cpu and not self._moved_view[self.is_active].any():
            return
        for cmd in self.cmd_rebuild:
            cmd.launch()

    def advance(self, n: int) -> None:
        """Advance every active slot by ``n`` >= 1 steps and end on a full step (second half kick done),
        with the grains' part of the MS test reduced (``fmax2``, ``vmax2``, the error flags)."""
        for s in range(n):
            for cmd in self.cmd_fused if s else self.cmd_drift:
                cmd.launch()
            self._rebuild_if_needed()
            self.cmd_forces.launch()
        for cmd in self.cmd_kick2:
            cmd.launch()
        self.fmax2.zero_()
        self.vmax2.zero_()
        self.cmd_check.launch()
        self.slot_steps[self.is_active] += n

    # ----------------------------------------------------------------- reading
    def status(self) -> dict:
        """Per-slot arrays of the end of a segment (host copies)."""
        names = ("fmax2", "vmax2", "nonfinite", "below", "above", "overflow", "bad_step", "rebuilds")
        out = {name: np.array(getattr(self, name).numpy()) for name in names}
        for name in ("Fp", "plate_pos", "plate_vel"):
            out[name] = np.array(getattr(self, name).numpy())[:, : self.dim]
        return out

    def forces(self, slot: int) -> np.ndarray:
        """Slot ``slot``'s forces F = F(x) at the end of its last segment, (n_all, dim) in p D^(d-1): grains
        (no damping), then its plate and floor particles, as the serial engine's ``F`` (grains in the
        packing's order)."""
        r = int(slot)
        return np.ascontiguousarray(self._get(self.F, r * self.n_all, self.n_all)[:, : self.dim])

    def final_state(self, slot: int) -> dict:
        """Slot ``slot``'s grains and plate as plain arrays (x and z wrapped into [0, L) with images)."""
        r, N, dim, L = int(slot), self.N, self.dim, self.L
        x = self._get(self.x, r * self.n_all, N)[:, :dim].copy()
        image = self._get(self.image, r * N, N)[:, :dim].astype(np.int64)
        for k in range(0, dim, 2):
            c = np.floor(x[:, k] / L)
            x[:, k] -= c * L
            image[:, k] += c.astype(np.int64)
            over = x[:, k] >= L
            x[over, k] -= L
            image[over, k] += 1
        return {
            "pos": x,
            "vel": self._get(self.v, r * N, N)[:, :dim].copy(),
            "image": image,
            "plate_pos": self._get(self.plate_pos, r, 1)[0, :dim].copy(),
            "plate_vel": self._get(self.plate_vel, r, 1)[0, :dim].copy(),
            "rebuilds": int(self._get(self.rebuilds, r, 1)[0]),
        }
