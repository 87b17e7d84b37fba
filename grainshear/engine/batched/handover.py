"""The FIRE finish of the batched backend: a hybrid hand-over, not a port of FIRE to Warp.

The device advances each replica's damped dynamics (bit for bit the integrator of run_kernel, which is
also the damped part of :func:`grainshear.engine.fire.finish_kernel`). The host keeps each replica's
residual records every ``hist_every`` steps exactly as finish_kernel does: at a record step it reads the
replica's forces and applies :func:`~grainshear.engine.fire.residual_kernel` itself to them (the MS test's
residual, the same arithmetic on the same values) and :func:`~grainshear.engine.fire.fire_record` (the
switch rule). When that rule chooses a FIRE attempt, the replica leaves its slot at that record step: a
serial :class:`~grainshear.engine.integrate.Simulation` is built from its state, a
:class:`~grainshear.engine.finish.FireFinish` takes over the bookkeeping (step count, records, switch limit,
attempts) and starts the attempt as finish_kernel would (state saved, end point predicted), and from there
on the host does what the serial run does: FIRE, the verification, the step cap, the MS state. A rejected
attempt (its saved state restored, the records restarted, the switch limit lowered) gives the run back to
the device, which goes on with the damped dynamics and the records from there. Units: those of the caller
(D = m = p = 1 for shear).
"""

from __future__ import annotations

from concurrent import futures
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from ...errors import SimulationError
from .. import fire as fk
from .. import kernels as kn
from ..integrate import ERROR_TEXT

_CODE_OF_TEXT = {text: code for code, text in ERROR_TEXT.items()}


def initial_fire_state(switch_F: float, step: int = 0) -> np.ndarray:
    """The bookkeeping of a finish that starts at ``step`` with switch limit ``switch_F`` (p D^(d-1)), as
    :class:`~grainshear.engine.finish.FireFinish` sets it up."""
    state = np.zeros(fk.FIRE_STATE_LEN)
    state[fk.S_LIMIT] = float(switch_F)
    state[fk.S_NEXT_HIST] = float(step)
    return state


class FireHandover:
    """The host's part of the FIRE finish for the jobs of :func:`.scheduler.run_jobs` (its ``handover``).

    Parameters
    ----------
    serial_for : callable ``serial_for(job, packing) -> (sim, finish)``: the serial Simulation of ``packing``
        (the replica's state at the hand-over, step 0) with the engine configuration of ``job``'s run, and
        its FireFinish as the serial stage makes it (same switch limit, steady rule, tolerances).
    template : a FireFinish of the same stage (gives hist_every, the switch limit, steady, dt_max).
    max_steps : int, the stage's step cap (steps, FIRE iterations included); ``strain_cap`` : float (0: none).
    block_steps : int, steps per call of the host finish (any value gives the same run: it is resumable).
    workers : int >= 0, threads that run the host parts while the device goes on (0: in the caller's
        thread, the device waiting). A run's numbers do not depend on it (the host part of one run touches
        only that run's arrays; finish_kernel releases the GIL, and Warp's CPU launches do too).

    Each job gets ``fire`` (its bookkeeping, FIRE_STATE_LEN floats) and, when handed over, ``extras``
    ``host_steps`` (steps run on the host, every attempt's FIRE iterations) and ``handover_step`` (the
    first). An attempt the verification rejects gives the run back to the device: ``job.resume`` holds the
    restored state and its step, and the run goes on in a slot from there (its bookkeeping as the serial
    finish has it after the rejection); ``extras["rebuilds_before"]`` counts the list builds so far.
    """

    def __init__(
        self, serial_for, template, max_steps: int, strain_cap: float, block_steps: int, workers: int = 0
    ):
        self.serial_for = serial_for
        self.workers = max(0, int(workers))
        self._pool = None
        self._running: list = []  # (future, job) of the host parts in the worker threads
        self._ready: list = []  # jobs whose host part ran in the caller's thread
        self.hist_every = int(template.hist_every)
        self.switch_F = float(template.switch_F)
        self.steady = bool(template.steady)
        self.dt = float(template.sim.config.dt)
        self.dt_max = float(template.dt_max)
        self.max_steps = int(max_steps)
        self.strain_cap = float(strain_cap)
        self.block_steps = int(block_steps)

    def state_of(self, job) -> np.ndarray:
        """``job``'s bookkeeping (made at its step 0 on first use)."""
        if job.fire is None:
            job.fire = initial_fire_state(self.switch_F, 0)
        return job.fire

    def __call__(self, eng, r: int, job) -> bool:
        """At the end of a segment of slot ``r`` (which goes on by :func:`.scheduler.decide`): record the
        residual if this is a record step, and when FIRE takes over here, read the replica's state and run the
        attempt on the host (now, or in a worker thread), which fills ``job`` (code, steps, final, extras; or
        ``resume``). Returns whether the run left its slot; :meth:`collect` gives it back."""
        step = int(eng.slot_steps[r])
        lam = self.record(eng, r, job)
        if lam < 0.0:
            return False
        f = eng.final_state(r)
        if self.workers:
            if self._pool is None:
                self._pool = ThreadPoolExecutor(self.workers, thread_name_prefix="fire-host")
            self._running.append((self._pool.submit(self._finish_on_host, job, f, step, lam), job))
        else:
            self._finish_on_host(job, f, step, lam)
            self._ready.append(job)
        return True

    def record(self, eng, r: int, job) -> float:
        """The residual record of slot ``r``'s run if its step is a record step (else -1.0): the serial
        residual of the device's forces, and :func:`~grainshear.engine.fire.fire_record`'s answer (-1.0, or
        the rate lambda of the attempt it chose, 1/time)."""
        step = int(eng.slot_steps[r])
        state = self.state_of(job)
        if step % eng.config.n_check != 0 or step < state[fk.S_NEXT_HIST]:
            return -1.0
        c = eng.config
        F = eng.forces(r)
        r2 = fk.residual_kernel(F, eng.N, eng.n_plate, eng.dim, c.plate_ext, c.plate_check_scale)
        return float(fk.fire_record(state, r2, step, self.hist_every, self.dt, self.dt_max, self.steady))

    def at_step_cap(self, eng, r: int, job) -> None:
        """Slot ``r``'s run ends at the step cap on the device: the serial finish still makes the record of
        that step (an attempt it chooses there is counted, and ends at once with the stage)."""
        self.record(eng, r, job)

    def collect(self, wait: bool = False) -> list:
        """The jobs whose host part has ended since the last call (finished, or with ``job.resume`` set to
        go on on the device); with ``wait``, block until one has when one is still running. Re-raises an
        unexpected error of a worker thread."""
        if wait and self._running and not self._ready:
            futures.wait([fut for fut, _ in self._running], return_when=futures.FIRST_COMPLETED)
        out, self._ready = self._ready, []
        still = []
        for fut, job in self._running:
            if fut.done():
                fut.result()
                out.append(job)
            else:
                still.append((fut, job))
        self._running = still
        return out

    def close(self) -> None:
        """Wait for the worker threads and stop them (a later hand-over starts them again)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
        self._running = []

    def _finish_on_host(self, job, f: dict, step: int, lam: float) -> None:
        p0 = job.packing
        x0, y0 = float(p0.plate_pos[0]), float(p0.plate_pos[1])
        sim, finish = None, None
        try:
            sim, finish = self.serial_for(job, packing_like(p0, f))
            sim.step = step
            finish.begin_attempt(job.fire, lam)
            code = host_attempt(finish, self.max_steps, x0, y0, self.strain_cap, self.block_steps)
            error_step = 0
        except SimulationError as exc:
            text = str(exc).split(" (at step ")[0]
            code, error_step = _CODE_OF_TEXT.get(text, kn.ERR_NONFINITE), int(exc.step or step)
        if finish is None:  # the serial engine refused the replica's state (an overlap at its first forces)
            job.code, job.steps, job.error_step = code, step, error_step
            return
        job.fire = finish.state.copy()
        job.extras["host_steps"] = job.extras.get("host_steps", 0) + int(sim.step) - step
        job.extras.setdefault("handover_step", step)
        rebuilds = f["rebuilds"] + sim.rebuilds
        if code == fk.FIRE_REJECTED:
            # the attempt's saved state is restored: the damped dynamics goes on, on the device again
            job.resume = (sim.packing(dict(p0.meta)), int(sim.step))
            job.extras["rebuilds_before"] = job.extras.get("rebuilds_before", 0) + rebuilds
            return
        job.code, job.steps, job.error_step = code, int(sim.step), error_step
        if code >= 0:
            end = sim.packing()
            job.final = {
                "pos": end.pos,
                "vel": end.vel,
                "image": end.image,
                "plate_pos": end.plate_pos,
                "plate_vel": end.plate_vel,
                "rebuilds": rebuilds,
            }


def packing_like(p0, f: dict, meta: dict | None = None):
    """A packing of ``p0``'s grains, plate and floor in the state ``f`` (a
    :meth:`~.stepper.BatchedShear.final_state` dict), with ``meta`` (default: a copy of ``p0``'s)."""
    return type(p0)(
        pos=f["pos"],
        vel=f["vel"],
        diam=p0.diam.copy(),
        mass=p0.mass.copy(),
        box=p0.box.copy(),
        plate_pos=f["plate_pos"],
        plate_vel=f["plate_vel"],
        plate_offsets=p0.plate_offsets.copy(),
        floor_pos=p0.floor_pos.copy(),
        meta=dict(p0.meta) if meta is None else meta,
        image=f["image"],
    )


def host_attempt(finish, max_steps: int, x0: float, y0: float, strain_cap: float, block_steps: int) -> int:
    """Advance ``finish`` (a FireFinish in a FIRE attempt) as :func:`grainshear.protocols.stages.iter_stage`
    does (a stage that started at step 0, capped at ``max_steps`` steps; ``x0``, ``y0`` the plate's initial
    position in D, ``strain_cap`` dimensionless, 0 for none) until the attempt ends: MS_REACHED
    (accepted), RAN_OUT (the step cap), or FIRE_REJECTED (the saved state restored; the damped dynamics goes
    on from there, unless the step cap is reached there: then RAN_OUT). Raises SimulationError as
    FireFinish.run."""
    sim = finish.sim
    while sim.step < max_steps:
        code = finish.run(min(block_steps, max_steps - sim.step), x0, y0, strain_cap, hand_back=True)
        if code == kn.MS_REACHED or code == kn.STRAIN_CAP:
            return code
        if code == fk.FIRE_REJECTED:
            return fk.FIRE_REJECTED if sim.step < max_steps else kn.RAN_OUT
    return kn.RAN_OUT
