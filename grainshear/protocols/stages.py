"""One stage of a protocol: run a Simulation block by block until MS, a cap, or an error.

The generator form yields :class:`~grainshear.protocols.results.Progress` after every block, so that the
caller (CLI, notebook, Dask task) decides whether to log, record frames, checkpoint or stop.
"""

from __future__ import annotations

import time

from ..engine import kernels as kn
from ..engine.integrate import Simulation
from ..status import RunStatus
from .results import Progress


def block_size(N: int, n_check: int, requested: int | None = None) -> int:
    """Steps per block: about 0.1 s of work (2e6 grain-steps), a multiple of n_check."""
    b = requested or max(1000, min(200_000, 2_000_000 // max(N, 1)))
    return max(n_check, (b // n_check) * n_check)


def finisher_for(sim: Simulation, params, stage: str):
    """The FIRE finish of ``sim`` when ``params.finish`` is "fire" (else None): see :mod:`..engine.fire`.

    The driven stage hands over on its steady tail and verifies FIRE's end point (``fire_switch``,
    ``fire_verify``): its gamma_ms is the damped dynamics' own. The preparation hands over once the residual
    is below ``fire_switch_prepare`` and keeps FIRE's MS packing, another member of the Sigma = 0 ensemble.
    """
    if getattr(params, "finish", "damped") != "fire":
        return None
    from ..engine.finish import FireFinish

    if stage == "prepare":
        return FireFinish(sim, switch_F=params.fire_switch_prepare, steady=False)
    return FireFinish(sim, switch_F=params.fire_switch, steady=True, verify_tol=params.fire_verify)


def iter_stage(
    sim: Simulation,
    geometry,
    initial,
    stage: str,
    max_steps: int,
    strain_cap: float = 0.0,
    block_steps: int | None = None,
    value_cap: float | None = None,
    finisher=None,
    checkpoint=None,
    ident: str = "",
):
    """Advance ``sim`` until MS, a cap or ``max_steps``; yield Progress per block; return the final status.

    ``finisher`` (a :class:`~grainshear.engine.finish.FireFinish` of ``sim``, or None) advances the
    simulation instead of ``sim.run``: damped dynamics with a verified FIRE finish.

    ``strain_cap`` is applied inside the kernel (plate geometries); ``value_cap`` is checked between blocks
    on ``geometry.progress_value`` (geometries without a plate). Returns (via StopIteration.value) one of
    RunStatus.MS, STRAIN_CAP or STEP_CAP.

    ``checkpoint`` (a :class:`~.checkpoint.Checkpoint`, or None) is read first: a saved state of this stage
    of the run ``ident`` (see :func:`.checkpoint.identity`) restores ``sim`` and ``finisher``, and the stage
    goes on from its step (``sim.resumed_from``); then it saves between blocks as it asks, and raises
    :class:`~.checkpoint.HandBack` near its deadline.
    """
    b = block_size(sim.N, sim.config.n_check, block_steps)
    x0, y0 = float(initial.plate_pos[0]), float(initial.plate_pos[1]) if initial.plate_pos.size > 1 else 1.0
    start = sim.step
    elapsed0 = 0.0
    if checkpoint is not None:
        saved = checkpoint.load(stage, ident)
        if saved is not None:
            sim.set_state(saved.sim)
            if finisher is not None:
                finisher.set_state(saved.fire)
            sim.resumed_from, elapsed0 = sim.step, saved.elapsed
        checkpoint.start(sim.step)
    t0 = time.perf_counter()
    status = RunStatus.STEP_CAP
    while sim.step - start < max_steps:
        n = min(b, max_steps - (sim.step - start))
        t = time.perf_counter()
        code = (finisher or sim).run(n, x0, y0, strain_cap)
        block_seconds = time.perf_counter() - t
        rate = n / max(block_seconds, 1e-9)
        value = geometry.progress_value(initial, sim)
        if code == kn.MS_REACHED:
            status = RunStatus.MS
        elif code == kn.STRAIN_CAP or (value_cap is not None and abs(value) >= value_cap):
            status = RunStatus.STRAIN_CAP
        done = status is not RunStatus.STEP_CAP
        yield Progress(
            stage, sim.step - start, value, sim.residual(), sim.max_speed(), rate, done, sim.packing
        )
        if done:
            break
        if checkpoint is not None:
            checkpoint.after_block(
                stage, ident, sim, finisher, elapsed0 + time.perf_counter() - t0, block_seconds
            )
    sim.wall_seconds = elapsed0 + time.perf_counter() - t0
    return status


def drain(gen, progress=None):
    """Run a generator of Progress to its end, passing each item to ``progress``; return its value."""
    while True:
        try:
            item = next(gen)
        except StopIteration as stop:
            return stop.value
        if progress is not None:
            progress(item)
