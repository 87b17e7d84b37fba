"""Preparation of the Sigma = 0 MS packing: uniaxial compression (simple shear) or sedimentation (riverbed).

Simple shear: grains placed at random at packing fraction phi0, plate above them, pressure p alone applied
until MS (spec, "Preparation"). Units: D = m = p = 1.
"""

from __future__ import annotations

from ..engine.integrate import Simulation
from ..model.geometry import get_geometry
from ..status import RunStatus
from .results import PrepareResult
from .stages import drain, finisher_for, iter_stage


def iter_prepare(params, seed: int, block_steps: int | None = None):
    """Generator form of :func:`prepare_packing`: yields Progress per block, returns a PrepareResult."""
    geom = get_geometry(params.geometry)
    initial = geom.initial_packing(params, seed)
    sim = Simulation(initial, geom.engine_config(params, initial, driven=False))
    status = yield from iter_stage(
        sim,
        geom,
        initial,
        "prepare",
        params.max_steps_prepare,
        block_steps=block_steps,
        finisher=finisher_for(sim, params, "prepare"),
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
    )


def prepare_packing(params, seed: int, progress=None) -> PrepareResult:
    """Prepare the Sigma = 0 MS packing of ``seed`` for ``params`` (ShearParams or RiverbedParams).

    Parameters
    ----------
    params : ShearParams or RiverbedParams (sigma is ignored: preparation is at Sigma = 0).
    seed : int >= 0; the same seed gives the same packing bit for bit.
    progress : callable(Progress) or None, called after every block.

    Returns
    -------
    PrepareResult; ``converged`` is False when ``params.max_steps_prepare`` was reached first.
    """
    return drain(iter_prepare(params, seed), progress)
