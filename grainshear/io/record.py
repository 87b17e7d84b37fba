"""Recording a driven run: frames (packings every k steps or every delta-gamma) and a log CSV per block.

:func:`record_run` drives the run (as :func:`~grainshear.protocols.shear_to_ms`) and writes the run
directory laid out in :mod:`grainshear.io.runs` (which reads it back). It lives in the I/O layer, above the
protocols it drives. Strains are dimensionless (riverbed:
displacements in D), forces in p D^(d-1).
"""

from __future__ import annotations

import math
import os
import time

import numpy as np

from ..errors import ParameterError
from ..model.state import Packing
from ..protocols.results import RunResult
from ..protocols.shear_to_ms import iter_shear
from .runs import (
    FRAME_COLUMNS,
    FRAME_INDEX,
    FRAME_RUNNING,
    FRAMES_DIR,
    LOG_COLUMNS,
    LOG_NAME,
    CsvWriter,
    value_name,
)

#: Steps per block when frames are taken by strain: fine enough to place frames within ~1e-3 of strain
#: (about 2e6 steps per unit strain at kappa = 1000), coarse enough that the Python overhead stays ~1%.
STRAIN_BLOCK_CHECKS = 10


def _positive_number(name, val, integer=False):
    if val is None:
        return None
    ok = isinstance(val, (int, np.integer)) if integer else isinstance(val, (int, float, np.number))
    if isinstance(val, bool) or not ok or not math.isfinite(float(val)) or not val > 0:
        kind = "a positive integer" if integer else "a positive number"
        raise ParameterError(f"{name} must be {kind} (got {val!r})")
    return int(val) if integer else float(val)


def record_run(
    packing: Packing,
    params,
    out_dir=None,
    every_steps: int | None = None,
    every_strain: float | None = None,
    progress=None,
    *,
    log=None,
    seed: int | None = None,
    block_steps: int | None = None,
) -> RunResult:
    """Drive ``packing`` at ``params.sigma`` to the next MS packing (as :func:`~grainshear.protocols.shear_to_ms`),
    recording frames and a log.

    Parameters
    ----------
    packing : Packing, an MS packing at Sigma = 0.
    params : ShearParams or RiverbedParams with the packing's dim and L.
    out_dir : path or None, the run directory: frames go to ``out_dir/frames/``, their index to
        ``out_dir/frames.csv`` and the log to ``out_dir/log.csv`` (unless ``log`` names another file).
        Created if missing.
    every_steps : int or None, take a frame every this many steps; a positive multiple of
        ``params.n_check`` (blocks end only at MS checks, so that recording does not change the run).
    every_strain : float or None, take a frame each time the strain (riverbed: the mean displacement, in
        D) passes another multiple of this, dimensionless. Frames land at the first block end past each
        multiple (blocks of ``block_steps``, default 10 n_check steps when taking frames by strain).
    progress : callable(Progress) or None, called after every block (as in ``shear_to_ms``).
    log : path or None, the log CSV (default ``out_dir/log.csv`` when ``out_dir`` is given, else none).
        One row per block: stage, step, strain (or displacement), residual (largest net force, p D^(d-1)),
        max_speed (sqrt(p D / m)), steps_per_second, wall_seconds since the start.
    seed : int or None, recorded in the result.
    block_steps : int or None, steps per block (default: the engine's ~0.1 s blocks, or as above).

    Returns
    -------
    RunResult, equal to what ``shear_to_ms`` returns for this packing and params: blocks end only at MS
    checks, so the trajectory, the step count and gamma_ms do not depend on the recording.

    Raises
    ------
    ParameterError
        For frames asked without ``out_dir``, an every_steps that is not a multiple of n_check, a
        non-positive every_strain, an ``out_dir`` that is a file, or a packing that does not match params.

    Notes
    -----
    Frame 0 is the initial packing (step 0), and the final state is always the last frame. Each frame is
    a Packing file whose meta carries the run's params and ``frame``, ``step``, the strain and the residual.
    """
    every_steps = _positive_number("every_steps", every_steps, integer=True)
    every_strain = _positive_number("every_strain", every_strain)
    block_steps = _positive_number("block_steps", block_steps, integer=True)
    n_check = int(params.n_check)
    if every_steps is not None and every_steps % n_check:
        lo = max(n_check, every_steps // n_check * n_check)
        raise ParameterError(
            f"every_steps must be a multiple of n_check = {n_check} (got {every_steps}); "
            f"try {lo} or {lo + n_check}"
        )
    want_frames = every_steps is not None or every_strain is not None
    if want_frames and out_dir is None:
        raise ParameterError("frames (every_steps / every_strain) need an out_dir to be written to")
    if out_dir is not None and os.path.exists(out_dir) and not os.path.isdir(out_dir):
        raise ParameterError(f"out_dir {os.fspath(out_dir)!r} exists and is not a directory")
    if every_steps is not None:
        block = every_steps
    elif block_steps is not None:
        block = block_steps
    elif every_strain is not None:
        block = STRAIN_BLOCK_CHECKS * n_check
    else:
        block = None
    vname = value_name(params.geometry)
    gen = iter_shear(packing, params, seed=seed, block_steps=block)
    t0 = time.perf_counter()
    # the first block runs before any file is made: iter_shear checks the packing against params there
    result = None
    try:
        pr = next(gen)
    except StopIteration as stop:  # a run with no steps to take
        pr, result = None, stop.value
    if out_dir is not None:
        os.makedirs(out_dir, exist_ok=True)
    if log is None and out_dir is not None:
        log = os.path.join(out_dir, LOG_NAME)
    log_w = CsvWriter(log, [c.format(value=vname) for c in LOG_COLUMNS]) if log is not None else None
    idx_w = None
    frames_dir = None
    if want_frames:
        frames_dir = os.path.join(out_dir, FRAMES_DIR)
        os.makedirs(frames_dir, exist_ok=True)
        for old in os.listdir(frames_dir):  # a rerun into the same directory replaces the old frames
            if old.startswith("frame_") and old.endswith(".npz"):
                os.remove(os.path.join(frames_dir, old))
        idx_w = CsvWriter(os.path.join(out_dir, FRAME_INDEX), [c.format(value=vname) for c in FRAME_COLUMNS])
    n_frames = 0
    base_meta = dict(packing.meta)
    base_meta.update(sigma=params.sigma, params=params.to_dict())
    last_frame = [None, None]

    def save_frame(snap: Packing, step, value, residual, max_speed):
        nonlocal n_frames
        name = f"frame_{n_frames:06d}.npz"
        meta = dict(base_meta)
        meta.update(
            stage="frame",
            frame=n_frames,
            step=int(step),
            residual=float(residual),
            status=FRAME_RUNNING,
            value_name=vname,
        )
        meta[vname] = float(value)
        snap.meta = meta
        snap.to_npz(os.path.join(frames_dir, name))
        last_frame[:] = [snap, name]
        idx_w.row(
            [
                n_frames,
                int(step),
                repr(float(value)),
                repr(float(residual)),
                repr(float(max_speed)),
                f"{FRAMES_DIR}/{name}",
            ]
        )
        n_frames += 1

    last_step = 0
    next_strain = every_strain
    try:
        if want_frames:
            save_frame(packing.copy(), 0, 0.0, math.nan, float(np.sqrt((packing.vel**2).sum(axis=1)).max()))
        while pr is not None:
            if log_w is not None:
                log_w.row(
                    [
                        pr.stage,
                        pr.step,
                        repr(float(pr.value)),
                        repr(float(pr.residual)),
                        repr(float(pr.max_speed)),
                        repr(float(pr.steps_per_second)),
                        repr(time.perf_counter() - t0),
                    ]
                )
            if want_frames:
                take = pr.done or every_steps is not None
                if every_strain is not None and abs(pr.value) >= next_strain:
                    take = True
                    next_strain = (math.floor(abs(pr.value) / every_strain) + 1) * every_strain
                if take and pr.step != last_step:
                    save_frame(pr.snapshot(), pr.step, pr.value, pr.residual, pr.max_speed)
                    last_step = pr.step
            if progress is not None:
                progress(pr)
            try:
                pr = next(gen)
            except StopIteration as stop:
                pr, result = None, stop.value
    finally:
        for w in (log_w, idx_w):
            if w is not None:
                w.close()
    if want_frames and n_frames > 1:  # the last frame is the final state: record how the run ended
        snap, name = last_frame
        snap.meta["status"] = str(result.status)
        snap.to_npz(os.path.join(frames_dir, name))
    return result
