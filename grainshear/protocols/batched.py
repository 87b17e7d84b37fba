"""The driven stage of many runs of one (Sigma, L) point at once, on the batched backend
(:mod:`grainshear.engine.batched`): each run stops at its own MS test or cap, as :func:`.shear_to_ms` does.

Units: D = m = p = 1 (those of :mod:`grainshear.units`).
"""

from __future__ import annotations

import os
import time

import numpy as np

from ..engine import kernels as kn
from ..engine.friction import simulation_for
from ..errors import ParameterError, SimulationError
from ..model.geometry import get_geometry
from ..model.laws import law_code
from ..model.state import Packing
from ..status import RunStatus
from .results import PrepareResult, RunResult, identity_fields
from .shear_to_ms import check_compatible
from .stages import block_size, finisher_for

#: the settings the batched backend runs, per parameter (others are refused, never run another way)
SUPPORTED = {
    "geometry": ("shear",),
    "floor": ("frozen_lattice",),
    "finish": ("damped", "fire"),
    "protocol": ("single",),
    "friction": (0.0,),
}

_STATUS = {kn.MS_REACHED: RunStatus.MS, kn.STRAIN_CAP: RunStatus.STRAIN_CAP, kn.RAN_OUT: RunStatus.STEP_CAP}


def check_batched(params) -> None:
    """Raise ParameterError naming the parameter and the allowed values when ``params`` asks for a setting
    the batched backend does not run (a flat floor, the riverbed, the incremental protocol, frictional
    grains). The FIRE finish runs as a hand-over to the host (:mod:`grainshear.engine.batched.handover`);
    the other settings (dt_factor, kappa, Gamma, the damping mode, the force law, F_tol, the caps, the
    preparation's placement and phi0) are values of the engine configuration, run as the serial engine
    runs them."""
    for name, allowed in SUPPORTED.items():
        value = getattr(params, name, allowed[0])
        if value not in allowed:
            raise ParameterError(
                f"{name} = {value!r} is not supported by the batched backend (allowed: "
                f"{', '.join(repr(a) for a in allowed)}); use the serial backend for it"
            )


def shear_batch(
    packings: list[Packing],
    params,
    seeds: list | None = None,
    slots: int | None = None,
    device: str | None = None,
    on_done=None,
    host_workers: int | None = None,
) -> list[RunResult | SimulationError]:
    """Drive every MS packing of ``packings`` at ``params.sigma`` to its next MS packing or a cap, together.

    Parameters
    ----------
    packings : list of Packing, Sigma = 0 MS packings of one point (the same dim and L as ``params``).
    params : ShearParams; ``sigma`` is Sigma = tau/p (dimensionless); ``strain_cap`` and ``max_steps_shear``
        are the caps, applied per run exactly as the serial engine applies them.
    seeds : list of int or None, recorded in the results (default: each packing's meta).
    slots : int >= 1 or None, runs advanced at once (default: all); a finished run's slot takes the next.
    device : a Warp device ("cpu", "cuda:0") or None (a GPU when there is one, else the CPU).
    on_done : callable ``on_done(k, result)`` or None, called as each run ends (``k`` its index in
        ``packings``, ``result`` what the returned list will hold there, but with ``wall_seconds`` the batch's
        wall time so far shared out over the steps advanced so far): a caller can keep finished runs at once.
    host_workers : int >= 0 or None, threads that run the FIRE finish's host parts while the device goes on
        (None: none on the CPU device, which shares the cores, else up to 8; no effect on the numbers).

    Returns
    -------
    list, in the order of ``packings``: a RunResult per run, as :func:`.shear_to_ms` returns it
    (``wall_seconds`` is the batch's wall time shared out in proportion to each run's steps; ``extras`` has
    ``rebuilds``, ``slot_moves`` (how often the run was moved to a lower slot as others ended) and
    ``backend``; with ``finish = "fire"`` also the serial finish's ``fire_attempts``, ``fire_rejected``,
    ``fire_steps``, ``fire_last_error`` (D), and ``host_steps`` (steps run on the host: FIRE's iterations),
    and for a run handed over ``handover_step`` and ``fire_rate`` (the last attempt's tail rate, 1/time)),
    or the SimulationError of a run that failed numerically.

    Raises
    ------
    ParameterError : a setting the backend does not run (:data:`SUPPORTED`), or bad ``slots``.
    """
    from ..engine.batched.stepper import Job, default_device

    check_batched(params)
    if seeds is not None and len(seeds) != len(packings):
        raise ParameterError(f"seeds must have one entry per packing ({len(packings)}), got {len(seeds)}")
    if slots is not None and (isinstance(slots, bool) or int(slots) < 1):
        raise ParameterError(f"slots must be an integer >= 1 or None (got {slots!r})")
    if not packings:
        return []
    for p in packings:
        check_compatible(p, params)
    geom = get_geometry(params.geometry)
    strain_cap, _ = geom.caps(params)
    max_steps = int(params.max_steps_shear)
    config = batch_config(
        geom.engine_config(params, packings[0], driven=True), packings[0], max_steps, strain_cap
    )
    jobs = [Job(p, geom.engine_config(params, p, driven=True).B_i, tag=k) for k, p in enumerate(packings)]
    dev = device or default_device()
    handover = _handover(params, geom, "shear", packings[0], max_steps, float(strain_cap), dev, host_workers)

    def outcome(k: int, j, wall_share: float):
        seed = seeds[k] if seeds is not None else packings[k].meta.get("seed")
        if j.code is None or j.code < 0:
            return _error(j)
        return _result(j, params, geom, seed, wall_share, dev)

    return _run(jobs, config, slots, dev, handover, outcome, on_done)


def prepare_batch(
    params,
    seeds: list,
    slots: int | None = None,
    device: str | None = None,
    on_done=None,
    host_workers: int | None = None,
) -> list[PrepareResult | SimulationError]:
    """The Sigma = 0 preparations of ``seeds`` at one point, together on the batched backend.

    Each is the preparation of :func:`.prepare_packing`: the initial packing of the geometry (grains placed
    at ``params.phi0`` by ``params.placement``, the plate above them), the plate's pressure p alone (the
    engine configuration of the undriven stage), until MS or ``params.max_steps_prepare``; with ``finish =
    "fire"`` FIRE takes over once the residual is below ``fire_switch_prepare`` (p D^(d-1)) and its MS packing
    is kept, on the host after the hand-over. Units: D = m = p = 1.

    Parameters
    ----------
    params : ShearParams (Sigma is ignored: preparation is at Sigma = 0).
    seeds : list of int >= 0, one preparation each.
    slots : int >= 1 or None, preparations advanced at once (default: all); device, as :func:`shear_batch`.
    on_done : callable ``on_done(k, result)`` or None, called as each ends (``k`` its index in ``seeds``,
        ``wall_seconds`` the batch's wall time so far shared out over the steps advanced so far).
    host_workers : as :func:`shear_batch`.

    Returns
    -------
    list, in the order of ``seeds``: a PrepareResult per seed, as :func:`.prepare_packing` returns it
    (``converged`` False at the step cap; ``wall_seconds`` the batch's wall time shared out in proportion to
    the steps), or the SimulationError of a preparation that failed numerically (prepare_packing raises it).

    Raises
    ------
    ParameterError : a setting the backend does not run (:data:`SUPPORTED`), or bad ``slots``.
    """
    from ..engine.batched.stepper import Job, default_device

    params = params.preparation()
    check_batched(params)
    if slots is not None and (isinstance(slots, bool) or int(slots) < 1):
        raise ParameterError(f"slots must be an integer >= 1 or None (got {slots!r})")
    if not seeds:
        return []
    geom = get_geometry(params.geometry)
    initial = [geom.initial_packing(params, int(seed)) for seed in seeds]
    max_steps = int(params.max_steps_prepare)
    config = batch_config(geom.engine_config(params, initial[0], driven=False), initial[0], max_steps, 0.0)
    jobs = [Job(p, geom.engine_config(params, p, driven=False).B_i, tag=k) for k, p in enumerate(initial)]
    dev = device or default_device()
    handover = _handover(params, geom, "prepare", initial[0], max_steps, 0.0, dev, host_workers)

    def outcome(k: int, j, wall_share: float):
        if j.code is None or j.code < 0:
            return _error(j)
        return _prepared(j, geom, wall_share)

    return _run(jobs, config, slots, dev, handover, outcome, on_done)


def batch_config(cfg, packing: Packing, max_steps: int, strain_cap: float):
    """The :class:`~grainshear.engine.batched.stepper.BatchConfig` of the serial engine configuration ``cfg``
    of ``packing``'s point, with the step cap ``max_steps`` and ``strain_cap`` (0: none). Units: D = m = p = 1.
    """
    from ..engine.batched.stepper import BatchConfig

    n_plate = packing.plate_offsets.shape[0]
    return BatchConfig(
        K=cfg.K,
        law=law_code(cfg.law),
        dt=cfg.dt,
        skin=cfg.skin,
        F_tol=cfg.F_tol,
        v_tol=cfg.v_tol,
        n_check=cfg.n_check,
        plate_ext=np.asarray(cfg.plate_ext, dtype=np.float64),
        plate_B=cfg.plate_B,
        plate_check_scale=1.0 if cfg.plate_check == "total" else 1.0 / max(n_plate, 1),
        max_steps=int(max_steps),
        strain_cap=float(strain_cap),
    )


def _handover(params, geom, stage: str, template: Packing, max_steps: int, strain_cap: float, dev, workers):
    """The host's FIRE finish of ``stage`` ("shear" or "prepare"), or None with the damped finish."""
    if getattr(params, "finish", "damped") != "fire":
        return None
    if workers is None:
        workers = 0 if str(dev).startswith("cpu") else min(8, max(1, (os.cpu_count() or 2) - 1))
    if isinstance(workers, bool) or int(workers) < 0:
        raise ParameterError(f"host_workers must be an integer >= 0 or None (got {workers!r})")
    from ..engine.batched.handover import FireHandover

    driven = stage != "prepare"

    def serial_for(job, packing):
        sim = simulation_for(packing, geom.engine_config(params, job.packing, driven=driven))
        return sim, finisher_for(sim, params, stage)

    tsim = simulation_for(template, geom.engine_config(params, template, driven=driven))
    b = block_size(tsim.N, tsim.config.n_check)
    return FireHandover(serial_for, finisher_for(tsim, params, stage), max_steps, strain_cap, b, int(workers))


def _error(job) -> SimulationError:
    from ..engine.batched.scheduler import BATCH_ERROR_TEXT

    text = BATCH_ERROR_TEXT.get(job.code, "the run did not end") if job.code is not None else "no end"
    return SimulationError(text, job.error_step)


def _run(jobs, config, slots, dev, handover, outcome, on_done) -> list:
    from ..engine.batched.scheduler import run_jobs

    hook = None
    if on_done is not None:
        t0 = time.perf_counter()

        def hook(j, steps_so_far: int) -> None:
            share = (time.perf_counter() - t0) * j.steps / max(int(steps_so_far), 1)
            on_done(j.tag, outcome(j.tag, j, share))

    wall = run_jobs(jobs, config, slots or len(jobs), dev, on_done=hook, handover=handover)
    total = sum(j.steps for j in jobs) or 1
    return [outcome(k, j, wall * j.steps / total) for k, j in enumerate(jobs)]


def _final_packing(job, meta: dict) -> Packing:
    from ..engine.batched.handover import packing_like

    return packing_like(job.packing, job.final, meta)


def _prepared(job, geom, wall_seconds: float) -> PrepareResult:
    converged = job.code == kn.MS_REACHED
    meta = dict(job.packing.meta)
    meta.update(sigma=0.0, stage="prepared", converged=converged, steps=job.steps)
    packing = _final_packing(job, meta)
    return PrepareResult(
        packing=packing,
        converged=converged,
        steps=job.steps,
        wall_seconds=wall_seconds,
        phi=geom.packing_fraction(packing),
    )


def _fire_extras(job) -> dict:
    """The FIRE finish's statistics (as the serial stage records them), the steps run on the host, and for a
    run handed over the step of the hand-over and the last attempt's tail rate lambda (1/time)."""
    if job.fire is None:
        return {}
    from ..engine import fire as fk
    from ..engine.finish import fire_stats

    out = {**fire_stats(job.fire), "host_steps": int(job.extras.get("host_steps", 0))}
    if "handover_step" in job.extras:
        # the step FIRE first took over at, and the rate (1/time) of the tail its last attempt started on
        out.update(handover_step=int(job.extras["handover_step"]), fire_rate=float(job.fire[fk.S_LAMBDA]))
    return out


def _result(job, params, geom, seed, wall_seconds: float, device: str) -> RunResult:
    status = _STATUS[job.code]
    p0 = job.packing
    f = job.final
    meta = dict(p0.meta)
    meta.update(sigma=params.sigma, stage="driven", status=status, steps=job.steps, params=params.to_dict())
    final = _final_packing(job, meta)
    return RunResult(
        **identity_fields(params, geom, seed, status, p0, final),
        value=float(geom.measure(p0, final)),
        steps=job.steps,
        wall_seconds=wall_seconds,
        prepare_steps=0,
        prepare_seconds=0.0,
        plate_initial=p0.plate_pos.copy(),
        plate_final=final.plate_pos.copy(),
        phi_ms=geom.packing_fraction(final),
        extras={
            **geom.extras(final),
            **_fire_extras(job),
            "rebuilds": f["rebuilds"] + job.extras.get("rebuilds_before", 0),
            "slot_moves": job.moves,
            "backend": f"batched:{device}",
        },
    )
