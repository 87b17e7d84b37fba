"""The driven stage of many runs of one (Sigma, L) point at once, on the batched backend
(:mod:`grainshear.engine.batched`): each run stops at its own MS test or cap, as :func:`.shear_to_ms` does.

Units: D = m = p = 1 (those of :mod:`grainshear.units`).
"""

from __future__ import annotations

import time

import numpy as np

from ..engine import kernels as kn
from ..errors import ParameterError, SimulationError
from ..model.geometry import get_geometry
from ..model.laws import law_code
from ..model.state import Packing
from ..status import RunStatus
from .results import RunResult
from .shear_to_ms import _check_compatible

#: the settings the batched backend runs, per parameter (others are refused, never run another way)
SUPPORTED = {
    "geometry": ("shear",),
    "floor": ("frozen_lattice",),
    "finish": ("damped",),
    "protocol": ("single",),
    "friction": (0.0,),
}

_STATUS = {kn.MS_REACHED: RunStatus.MS, kn.STRAIN_CAP: RunStatus.STRAIN_CAP, kn.RAN_OUT: RunStatus.STEP_CAP}


def check_batched(params) -> None:
    """Raise ParameterError naming the parameter and the allowed values when ``params`` asks for a setting
    the batched backend does not run (a flat floor, the FIRE finish, the riverbed, the incremental protocol,
    frictional grains)."""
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

    Returns
    -------
    list, in the order of ``packings``: a RunResult per run, as :func:`.shear_to_ms` returns it
    (``wall_seconds`` is the batch's wall time shared out in proportion to each run's steps; ``extras`` has
    ``rebuilds``, ``slot_moves`` (how often the run was moved to a lower slot as others ended) and ``backend``), or the SimulationError of a run that failed numerically.

    Raises
    ------
    ParameterError : a setting the backend does not run (:data:`SUPPORTED`), or bad ``slots``.
    """
    from ..engine.batched.stepper import BATCH_ERROR_TEXT, BatchConfig, Job, default_device, run_jobs

    check_batched(params)
    if seeds is not None and len(seeds) != len(packings):
        raise ParameterError(f"seeds must have one entry per packing ({len(packings)}), got {len(seeds)}")
    if slots is not None and (isinstance(slots, bool) or int(slots) < 1):
        raise ParameterError(f"slots must be an integer >= 1 or None (got {slots!r})")
    if not packings:
        return []
    for p in packings:
        _check_compatible(p, params)
    geom = get_geometry(params.geometry)
    cfg0 = geom.engine_config(params, packings[0], driven=True)
    n_plate = packings[0].plate_offsets.shape[0]
    strain_cap, _ = geom.caps(params)
    config = BatchConfig(
        K=cfg0.K,
        law=law_code(cfg0.law),
        dt=cfg0.dt,
        skin=cfg0.skin,
        F_tol=cfg0.F_tol,
        v_tol=cfg0.v_tol,
        n_check=cfg0.n_check,
        plate_ext=np.asarray(cfg0.plate_ext, dtype=np.float64),
        plate_B=cfg0.plate_B,
        plate_check_scale=1.0 if cfg0.plate_check == "total" else 1.0 / max(n_plate, 1),
        max_steps=int(params.max_steps_shear),
        strain_cap=float(strain_cap),
    )
    jobs = [Job(p, geom.engine_config(params, p, driven=True).B_i, tag=k) for k, p in enumerate(packings)]
    dev = device or default_device()

    def outcome(k: int, j, wall_share: float):
        seed = seeds[k] if seeds is not None else packings[k].meta.get("seed")
        if j.code is None or j.code < 0:
            text = BATCH_ERROR_TEXT.get(j.code, "the run did not end") if j.code is not None else "no end"
            return SimulationError(text, j.error_step)
        return _result(j, params, geom, seed, wall_share, dev)

    hook = None
    if on_done is not None:
        t0 = time.perf_counter()

        def hook(j, steps_so_far: int) -> None:
            share = (time.perf_counter() - t0) * j.steps / max(int(steps_so_far), 1)
            on_done(j.tag, outcome(j.tag, j, share))

    wall = run_jobs(jobs, config, slots or len(jobs), dev, on_done=hook)
    total = sum(j.steps for j in jobs) or 1
    return [outcome(k, j, wall * j.steps / total) for k, j in enumerate(jobs)]


def _result(job, params, geom, seed, wall_seconds: float, device: str) -> RunResult:
    status = _STATUS[job.code]
    p0 = job.packing
    f = job.final
    meta = dict(p0.meta)
    meta.update(sigma=params.sigma, stage="driven", status=status, steps=job.steps, params=params.to_dict())
    final = Packing(
        pos=f["pos"],
        vel=f["vel"],
        diam=p0.diam.copy(),
        mass=p0.mass.copy(),
        box=p0.box.copy(),
        plate_pos=f["plate_pos"],
        plate_vel=f["plate_vel"],
        plate_offsets=p0.plate_offsets.copy(),
        floor_pos=p0.floor_pos.copy(),
        meta=meta,
        image=f["image"],
    )
    return RunResult(
        geometry=params.geometry,
        dim=params.dim,
        L=params.L,
        sigma=params.sigma,
        seed=seed,
        observable=geom.observable,
        value=float(geom.measure(p0, final)),
        censored=status.censored,
        converged=status is RunStatus.MS,
        status=status,
        steps=job.steps,
        wall_seconds=wall_seconds,
        prepare_steps=0,
        prepare_seconds=0.0,
        plate_initial=p0.plate_pos.copy(),
        plate_final=final.plate_pos.copy(),
        phi_ms=geom.packing_fraction(final),
        params=params.to_dict(),
        initial=p0,
        final=final,
        extras={
            **geom.extras(final),
            "rebuilds": f["rebuilds"],
            "slot_moves": job.moves,
            "backend": f"batched:{device}",
        },
    )
