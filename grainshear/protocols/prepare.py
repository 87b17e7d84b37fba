"""Preparation of the Sigma = 0 MS packing: uniaxial compression (simple shear) or sedimentation (riverbed).

Simple shear: grains placed at random at packing fraction phi0, plate above them, pressure p alone applied
until MS (spec, "Preparation"). Units: D = m = p = 1.
"""

from __future__ import annotations

from ..engine.friction import simulation_for
from ..model.geometry import get_geometry
from ..status import RunStatus
from .checkpoint import identity
from .results import PrepareResult
from .stages import drain, finisher_for, iter_stage


def iter_prepare(params, seed: int, block_steps: int | None = None, checkpoint=None):
    """Generator form of :func:`prepare_packing`: yields Progress per block, returns a PrepareResult.

    ``checkpoint``: a :class:`~.checkpoint.Checkpoint`, or None (see :func:`.stages.iter_stage`). The
    preparation runs with ``params.preparation()`` (its own time step and finish where they are given).
    """
    params = params.preparation()
    geom = get_geometry(params.geometry)
    initial = geom.initial_packing(params, seed)
    sim = simulation_for(initial, geom.engine_config(params, initial, driven=False))
    ident = identity("prepare", _prep_identity_params(params), seed, initial) if checkpoint else ""
    status = yield from iter_stage(
        sim,
        geom,
        initial,
        "prepare",
        params.max_steps_prepare,
        block_steps=block_steps,
        finisher=finisher_for(sim, params, "prepare"),
        checkpoint=checkpoint,
        ident=ident,
    )
    meta = dict(initial.meta)
    meta.update(sigma=0.0, stage="prepared", converged=status is RunStatus.MS, steps=sim.step)
    packing = sim.packing(meta)
    return PrepareResult(
        packing=packing,
        converged=status is RunStatus.MS,
        steps=sim.step,
        wall_seconds=sim.wall_seconds,
        phi=geom.packing_fraction(packing),
        resumed_from=sim.resumed_from,
    )


def _prep_identity_params(params) -> dict:
    """The parameters that name a preparation's checkpoint: all of them but Sigma (prepared at Sigma = 0)."""
    return {k: v for k, v in params.to_dict().items() if k != "sigma"}


def prepare_packing(params, seed: int, progress=None, checkpoint=None) -> PrepareResult:
    """Prepare the Sigma = 0 MS packing of ``seed`` for ``params`` (ShearParams or RiverbedParams).

    Parameters
    ----------
    params : ShearParams or RiverbedParams (sigma is ignored: preparation is at Sigma = 0).
    seed : int >= 0; the same seed gives the same packing bit for bit.
    progress : callable(Progress) or None, called after every block.
    checkpoint : :class:`~grainshear.protocols.checkpoint.Checkpoint` or None: save the stage's state as it
        asks, and continue from a saved state of this preparation if its file holds one.

    Returns
    -------
    PrepareResult; ``converged`` is False when ``params.max_steps_prepare`` was reached first.
    """
    return drain(iter_prepare(params, seed, checkpoint=checkpoint), progress)
