"""The batched backend's scheduler: runs (:class:`.stepper.Job`) fed through the R replica slots of a
:class:`.stepper.BatchedShear`, each slot refilled as its run ends, and the end of a replica's segment decided
the way :func:`grainshear.engine.kernels.run_kernel` and :func:`grainshear.protocols.stages.iter_stage` decide
it (:func:`decide`). Units are the caller's (D = m = p = 1 for shear).
"""

from __future__ import annotations

import time

import numpy as np

from .. import kernels as kn
from ..integrate import ERROR_TEXT
from .stepper import NO_BAD_STEP, BatchConfig, BatchedShear, Job


def decide(cfg: BatchConfig, st: dict, r: int, step: int, x0: float, y0: float) -> tuple[int | None, int]:
    """The end of a segment for slot ``r`` at its step ``step``: (code, step of the event), code None when it
    goes on. Follows run_kernel (errors, then MS, then the strain cap at check steps) and iter_stage (the
    step cap)."""
    if st["overflow"][r]:
        return OVERFLOW, step
    if st["bad_step"][r] < NO_BAD_STEP:
        return kn.ERR_OVERLAP, int(st["bad_step"][r])
    if step % cfg.n_check == 0:
        if st["nonfinite"][r]:
            return kn.ERR_NONFINITE, step
        if st["below"][r]:
            return kn.ERR_BELOW_FLOOR, step
        if st["above"][r]:
            return kn.ERR_ABOVE_PLATE, step
        fp = (st["Fp"][r] + cfg.plate_ext) * cfg.plate_check_scale
        fp2 = float(np.dot(fp, fp))
        wp2 = float(np.dot(st["plate_vel"][r], st["plate_vel"][r]))
        if not (fp2 < 1e300 and wp2 < 1e300):
            return kn.ERR_NONFINITE, step
        F_tol2, v_tol2 = cfg.F_tol * cfg.F_tol, cfg.v_tol * cfg.v_tol
        plate_ok = fp2 < F_tol2 and wp2 < v_tol2
        if plate_ok and st["fmax2"][r] < F_tol2 and st["vmax2"][r] < v_tol2:
            return kn.MS_REACHED, step
        if cfg.strain_cap > 0.0:
            pp = st["plate_pos"][r]
            gamma = (pp[0] - x0) / (0.5 * (y0 + pp[1]))
            if abs(gamma) >= cfg.strain_cap:
                return kn.STRAIN_CAP, step
    if step >= cfg.max_steps:
        return kn.RAN_OUT, step
    return None, step


#: a replica's cells or neighbour row outgrew the fixed capacity (the run is failed, never continued wrong)
OVERFLOW = -10
BATCH_ERROR_TEXT = {
    **ERROR_TEXT,
    OVERFLOW: "a cell or neighbour row of the batched backend outgrew its fixed capacity (a much denser "
    "packing than a jammed one); run it with the serial backend",
}


def run_jobs(
    jobs: list[Job], config: BatchConfig, slots: int, device: str, on_done=None, handover=None
) -> float:
    """Drive every job to its end, ``slots`` at a time (a finished slot takes the next job); returns the
    wall seconds. Each job gets ``code`` (MS_REACHED, STRAIN_CAP, RAN_OUT for the step cap, or an error code
    of :data:`BATCH_ERROR_TEXT`), ``steps`` and ``final``; ``on_done(job, steps_so_far)`` is called as each one
    ends (``steps_so_far``: the steps of every run advanced until then, its own included).

    ``handover`` (a :class:`.handover.FireHandover`, or None): called as ``handover(eng, r, job)`` at the end
    of each segment of a run that goes on; when it returns True the run left its slot for the host (the
    slot takes the next job). ``handover.collect(wait)`` then gives it back, finished (``job`` filled) or to
    go on from ``job.resume`` (it takes the next free slot, before the jobs not started yet). A run that
    reaches the step cap on the device is shown to ``handover.at_step_cap(eng, r, job)`` first."""
    t0 = time.perf_counter()
    if not jobs:
        return 0.0
    slots = max(1, min(int(slots), len(jobs)))
    y_top = max(float(j.packing.plate_pos[1]) for j in jobs) + 2.0
    eng = BatchedShear(jobs[0].packing, config, slots, device, y_top)
    queue = list(range(len(jobs)))
    held: dict[int, int] = {}
    steps_so_far = 0
    ref = {}

    def fill(r):
        if queue:
            k = queue.pop(0)
            j = jobs[k]
            if j.resume is None:
                eng.load(r, j.packing, j.B_i)
            else:
                eng.load_at(r, j.resume[0], j.B_i, j.resume[1])
                j.resume = None
            held[r] = k
            ref[r] = (float(j.packing.plate_pos[0]), float(j.packing.plate_pos[1]))
            return True
        return False

    away: dict[int, tuple[int, int]] = {}  # id(job): (its index, its host steps before), runs on the host

    def collect(wait: bool) -> None:
        nonlocal steps_so_far
        for j in handover.collect(wait):
            k, host0 = away.pop(id(j))
            steps_so_far += j.extras.get("host_steps", 0) - host0  # the host's steps
            if j.resume is not None:
                queue.insert(0, k)  # back from the host: it takes the next free slot
            elif on_done is not None:
                on_done(j, steps_so_far)

    def fill_free() -> bool:
        filled = False
        while queue:
            free = [r for r in range(eng.R) if r not in held]
            if not free:
                break
            if free[0] >= eng.R_launch:
                eng.shrink(free[0] + 1)
            filled = fill(free[0]) or filled
        return filled

    for r in range(slots):
        fill(r)
    eng.start()
    try:
        while held or queue or away:
            if not held:  # nothing on the device: wait for a run on the host
                collect(wait=True)
                if fill_free():
                    eng.start()
                continue
            act = np.array(sorted(held))
            steps = eng.slot_steps[act]
            n = int(np.min(np.minimum(config.n_check - steps % config.n_check, config.max_steps - steps)))
            eng.advance(max(1, n))
            steps_so_far += max(1, n) * len(held)
            st = eng.status()
            refilled = False
            for r in list(held):
                code, at = decide(config, st, r, int(eng.slot_steps[r]), *ref[r])
                j = jobs[held[r]]
                if code is None:
                    host0 = j.extras.get("host_steps", 0)
                    if handover is None or not handover(eng, r, j):
                        continue
                    away[id(j)] = (held.pop(r), host0)
                else:
                    j.code, j.steps, j.error_step = code, int(eng.slot_steps[r]), at
                    if code >= 0:
                        j.final = eng.final_state(r)
                    if code == kn.RAN_OUT and handover is not None:
                        handover.at_step_cap(eng, r, j)
                    held.pop(r)
                    if on_done is not None:
                        on_done(j, steps_so_far)
                if fill(r):
                    refilled = True
                else:
                    eng.release(r)
            if handover is not None:
                collect(wait=False)
                refilled = fill_free() or refilled
            if not queue and held and len(held) <= eng.R_launch // 2:
                _compact(eng, held, ref, jobs)
            if refilled:
                eng.start()
    finally:
        if handover is not None:
            handover.close()
    return time.perf_counter() - t0


def _compact(eng: BatchedShear, held: dict, ref: dict, jobs: list) -> None:
    """Move the runs still going into the lowest slots and launch over those only."""
    n = len(held)
    free = [r for r in range(n) if r not in held]
    movers = sorted(r for r in held if r >= n)
    for src, dst in zip(movers, free, strict=True):
        eng.move(src, dst)
        held[dst] = held.pop(src)
        ref[dst] = ref.pop(src)
        jobs[held[dst]].moves += 1
    eng.shrink(n)
