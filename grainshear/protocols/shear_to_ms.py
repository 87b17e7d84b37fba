"""The driven stage: from an MS packing at Sigma = 0, apply Sigma at once and run to the next MS packing.

Simple shear: tau = Sigma p on the plate; gamma_ms from the plate's displacement. Riverbed: the fluid drag at
Sigma'; delta_ms from the grains' mean displacement. Runs that reach the strain cap or the step cap are
returned ``censored`` with the value reached so far.
"""

from __future__ import annotations

import numpy as np

from ..engine.friction import simulation_for
from ..errors import ParameterError
from ..model.geometry import get_geometry
from ..model.state import Packing
from ..status import RunStatus
from .checkpoint import identity
from .prepare import prepare_packing
from .results import RunResult, identity_fields
from .stages import drain, finisher_for, iter_stage


def check_compatible(packing: Packing, params) -> None:
    """ParameterError unless ``packing`` was prepared for ``params``' geometry, dimension and L (a run
    started from a stored packing)."""
    meta_geom = packing.meta.get("geometry", "shear")
    if meta_geom != params.geometry:
        raise ParameterError(
            f"packing geometry {meta_geom!r} does not match params.geometry {params.geometry!r}"
        )
    if packing.dim != params.dim or int(round(packing.L)) != params.L:
        raise ParameterError(
            f"packing has dim={packing.dim}, L={packing.L:g}, but params have dim={params.dim}, "
            f"L={params.L}; build params with the packing's dim and L"
        )


def iter_shear(
    packing: Packing,
    params,
    seed: int | None = None,
    block_steps: int | None = None,
    prepare_steps: int = 0,
    prepare_seconds: float = 0.0,
    checkpoint=None,
):
    """Generator form of :func:`shear_to_ms`: yields Progress per block, returns a RunResult.

    ``checkpoint``: a :class:`~.checkpoint.Checkpoint`, or None (see :func:`.stages.iter_stage`).
    """
    check_compatible(packing, params)
    geom = get_geometry(params.geometry)
    sim = simulation_for(packing, geom.engine_config(params, packing, driven=True))
    plate = packing.plate_offsets.shape[0]
    strain_cap, value_cap = geom.caps(params)
    finisher = finisher_for(sim, params, "shear")
    status = yield from iter_stage(
        sim,
        geom,
        packing,
        "shear",
        params.max_steps_shear,
        strain_cap=strain_cap,
        value_cap=value_cap,
        block_steps=block_steps,
        finisher=finisher,
        checkpoint=checkpoint,
        ident=identity("shear", params.to_dict(), seed, packing) if checkpoint else "",
    )
    meta = dict(packing.meta)
    meta.update(sigma=params.sigma, stage="driven", status=status, steps=sim.step, params=params.to_dict())
    final = sim.packing(meta)
    value = float(geom.measure(packing, final))
    seed = seed if seed is not None else packing.meta.get("seed")
    return RunResult(
        **identity_fields(params, geom, seed, status, packing, final),
        value=value,
        steps=sim.step,
        wall_seconds=sim.wall_seconds,
        prepare_steps=prepare_steps,
        prepare_seconds=prepare_seconds,
        plate_initial=packing.plate_pos.copy() if plate else np.zeros(0),
        plate_final=final.plate_pos.copy() if plate else np.zeros(0),
        phi_ms=geom.packing_fraction(final),
        extras={**geom.extras(final), **(finisher.stats if finisher else {})},
        resumed_from=sim.resumed_from,
    )


def shear_to_ms(
    packing: Packing, params, seed: int | None = None, progress=None, checkpoint=None
) -> RunResult:
    """Drive an MS packing at ``params.sigma`` until the next MS packing or a cap.

    Parameters
    ----------
    packing : Packing, an MS packing at Sigma = 0 (from :func:`prepare_packing` or a file).
    params : ShearParams or RiverbedParams with the packing's dim and L; ``sigma`` is Sigma = tau/p
        (riverbed: Sigma' = B v0/(m g')), dimensionless; ``strain_cap`` (dimensionless; riverbed: a cap on
        delta_ms in D) and ``max_steps_shear`` are the caps.
    seed : int or None, recorded in the result (default: the packing's meta).
    progress : callable(Progress) or None.
    checkpoint : :class:`~grainshear.protocols.checkpoint.Checkpoint` or None: save the driven stage's state
        as it asks, and continue from a saved state of this run if its file holds one.

    Returns
    -------
    RunResult with ``gamma_ms`` (or ``delta_ms``), ``censored``, ``steps``, ``wall_seconds``, the plate's initial
    and final positions, ``phi_ms`` and both packings.
    """
    return drain(iter_shear(packing, params, seed=seed, checkpoint=checkpoint), progress)


def run_once(params, seed: int, progress=None) -> RunResult:
    """Prepare the Sigma = 0 packing of ``seed`` and drive it at ``params.sigma``: one sample of gamma_ms.

    A preparation that hits its step cap gives a result with status ``RunStatus.PREPARE_CAP`` and no driven
    stage (value 0, not censored: no observation of the driven stage, counted apart): it is recorded, never
    silently dropped.
    """
    prep = prepare_packing(params, seed, progress)
    if not prep.converged:
        return unprepared_result(params, seed, prep)
    result = drain(
        iter_shear(
            prep.packing, params, seed=seed, prepare_steps=prep.steps, prepare_seconds=prep.wall_seconds
        ),
        progress,
    )
    return result


def unprepared_result(params, seed, prep) -> RunResult:
    """The :class:`RunResult` of a run whose preparation did not reach an MS packing: status
    PREPARE_CAP, no strain (value 0, no drive steps), the preparation's steps, seconds and phi kept."""
    geom = get_geometry(params.geometry)
    p = prep.packing
    return RunResult(
        **identity_fields(params, geom, seed, RunStatus.PREPARE_CAP, p, p),
        value=0.0,
        steps=0,
        wall_seconds=0.0,
        prepare_steps=prep.steps,
        prepare_seconds=prep.wall_seconds,
        plate_initial=p.plate_pos.copy(),
        plate_final=p.plate_pos.copy(),
        phi_ms=prep.phi,
        extras=geom.extras(p),
    )
