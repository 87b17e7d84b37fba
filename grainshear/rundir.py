"""One run into a directory: prepare a packing (or take one), drive it to the next MS packing, write the files.

What ``grainshear run`` does, as two calls a notebook can make: :func:`run_to_dir` (a fresh run) and
:func:`resume_run` (a checkpointed run that was killed). The run directory holds::

    initial.npz     the Sigma = 0 MS packing (prepared, or the one given)
    final.npz       the driven run's end state (none with ``prepare_only``)
    steps/          step_K.npz of each step of the incremental protocol
    result.json     the parameters, the seed, the preparation's and the run's numbers
    frames/, frames.csv, log.csv    with frames or a log (see :func:`grainshear.io.record.record_run`)

Every input is checked (:class:`~grainshear.errors.ParameterError` naming it and its allowed values) before
anything is computed or written; every file is written atomically (complete or absent).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from pathlib import Path
from typing import Any

from .atomic import check_writable_dir, check_writable_file, remove_temporaries, write_text
from .errors import ParameterError
from .params import params_from_dict

#: the file of a checkpointed run's settings, read by :func:`resume_run`
RUN_FILE = "checkpoint-run.json"
#: the checkpointed run's files, deleted once the run is finished and stored
CHECKPOINT_FILES = ("checkpoint-shear.npz", "checkpoint-prepare.npz", "prepare.json", RUN_FILE)


@dataclasses.dataclass(frozen=True, eq=False)
class RunRecord:
    """What :func:`run_to_dir` did.

    Attributes
    ----------
    record : dict, the contents of ``result.json``: ``params``, ``seed``, the preparation's numbers
        (``prepare_converged``, ``prepare_steps``, ``prepare_seconds``, ``phi_0``; absent for a given packing)
        and the run's (``gamma_ms`` or ``delta_ms``, ``status``, ``steps``, ...; absent with ``prepare_only``).
    result : RunResult, IncrementalResult or None (``prepare_only``, or a preparation that did not converge).
    packing : Packing, the Sigma = 0 packing that was driven. Units D = m = p = 1.
    out : str or None, the run directory.
    """

    record: dict
    result: Any
    packing: Any
    out: str | None

    @property
    def prepare_failed(self) -> bool:
        """True when this call prepared a packing and the preparation did not reach MS (exit status 1)."""
        return self.record.get("prepare_converged") is False


def _check(params, out, seed, packing, prepare_only, checkpoint_every, every_steps, every_strain, log):
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ParameterError(f"seed must be a non-negative integer (got {seed!r})")
    if out is not None:
        check_writable_dir(out, "--out")
    if every_steps is not None and (isinstance(every_steps, bool) or not every_steps >= 1):
        raise ParameterError(
            f"--frames-every-steps must be a positive integer, a multiple of n_check (got {every_steps})"
        )
    if every_strain is not None and not (every_strain > 0 and math.isfinite(every_strain)):
        raise ParameterError(f"--frames-every-strain must be a finite number > 0 (got {every_strain})")
    if log is not None:
        check_writable_file(log, "--log")
    recording = every_steps is not None or every_strain is not None
    if recording and out is None:
        raise ParameterError("--frames-every-steps/--frames-every-strain need --out (the run directory)")
    if recording and prepare_only:
        raise ParameterError("frames are recorded in the driven stage: drop --prepare-only")
    if params.protocol == "incremental" and (recording or log is not None):
        raise ParameterError(
            "--frames-every-steps/--frames-every-strain/--log record a single-step run; "
            "drop them, or use --protocol single"
        )
    if checkpoint_every is None:
        return
    if not checkpoint_every > 0:
        raise ParameterError(f"--checkpoint-every must be a number of seconds > 0 (got {checkpoint_every})")
    if out is None:
        raise ParameterError("--checkpoint-every needs --out (the directory of the checkpoints)")
    if params.protocol == "incremental" or log is not None or recording:
        raise ParameterError(
            "--checkpoint-every checkpoints a single run without frames or log: drop --protocol incremental, "
            "--frames-every-steps, --frames-every-strain and --log"
        )


def run_to_dir(
    params,
    out=None,
    *,
    seed: int = 0,
    packing=None,
    packing_path=None,
    prepare_only: bool = False,
    checkpoint_every: float | None = None,
    frames_every_steps: int | None = None,
    frames_every_strain: float | None = None,
    log=None,
    progress=None,
    announce=None,
) -> RunRecord:
    """Prepare a packing at Sigma = 0 (or take ``packing``) and drive it at ``params.sigma`` to the next MS
    packing, writing the run directory ``out``.

    Parameters
    ----------
    params : ShearParams or RiverbedParams (dimensionless; units D = m = p = 1, riverbed D = m = g' = 1).
        ``params.protocol`` "incremental" raises Sigma in steps of ``params.sigma_step`` up to
        ``params.sigma`` (:func:`grainshear.protocols.incremental.incremental_to_ms`).
    out : path or None, the run directory (created); None writes nothing.
    seed : int >= 0, seed of the random initial placement and of the run.
    packing : Packing or None, a Sigma = 0 MS packing to drive instead of preparing one (its dim and L are
        the params'); ``packing_path``: the file it was read from, recorded for :func:`resume_run`.
    prepare_only : bool, stop after the preparation (not with ``packing``: there is nothing to prepare).
    checkpoint_every : float > 0 or None, save the running stage's state every so many seconds into ``out``
        (a single run without frames or log), so that :func:`resume_run` continues it after a kill.
    frames_every_steps, frames_every_strain, log : record frames into ``out/frames`` and a log CSV of the
        driven stage (a single run; see :func:`grainshear.io.record.record_run`).
    progress : callable(Progress) or None, given the engine's progress.
    announce : callable(str) or None, told once, after the checks, when the engine is about to be compiled
        (the first run of a checkout: :func:`grainshear.compiled.compile_notice`).

    Returns
    -------
    RunRecord, whose ``record`` is what ``out/result.json`` holds.

    Raises
    ------
    ParameterError
        Bad input, before anything is computed or written.
    """
    if prepare_only and packing is not None:
        raise ParameterError(
            "--prepare-only prepares a packing, and --from gives one: there is nothing to prepare "
            "(drop --prepare-only to drive the packing, or --from to prepare a new one)"
        )
    _check(
        params,
        out,
        seed,
        packing,
        prepare_only,
        checkpoint_every,
        frames_every_steps,
        frames_every_strain,
        log,
    )
    out = None if out is None else os.fspath(out)
    _announce(announce)
    if checkpoint_every is not None:
        assert out is not None
        os.makedirs(out, exist_ok=True)
        settings = {
            "params": params.to_dict(),
            "seed": seed,
            "from": os.path.abspath(packing_path) if packing is not None and packing_path else None,
            "prepare_only": bool(prepare_only),
            "checkpoint_every": float(checkpoint_every),
        }
        write_text(os.path.join(out, RUN_FILE), json.dumps(settings, indent=1))
    return _drive(
        params,
        out,
        seed=seed,
        packing=packing,
        prepare_only=prepare_only,
        every=checkpoint_every,
        every_steps=frames_every_steps,
        every_strain=frames_every_strain,
        log=log,
        progress=progress,
        prep_info={},
    )


def read_run_settings(out) -> tuple[dict, Any]:
    """The settings (a dict) and the parameters of the checkpointed run in ``out``, or ParameterError."""
    path = os.path.join(os.fspath(out), RUN_FILE)
    if not os.path.isfile(path):
        raise ParameterError(
            f"--resume: {os.fspath(out)!r} holds no run to resume (no {RUN_FILE}: it was not started with "
            "--checkpoint-every, or it has finished)"
        )
    try:
        settings = json.loads(Path(path).read_text())
        params = params_from_dict(settings["params"])
        for key in ("seed", "prepare_only", "checkpoint_every", "from"):
            settings[key]  # a missing key is a damaged file
    except Exception as exc:  # any damage to the settings file is bad input
        raise ParameterError(f"--resume: cannot read {path} ({type(exc).__name__}: {exc})") from exc
    return settings, params


def _announce(announce) -> None:
    if announce is not None:
        from .compiled import compile_notice

        notice = compile_notice()
        if notice:
            announce(notice)


def resume_run(out, *, progress=None, announce=None) -> RunRecord:
    """Continue the run that :func:`run_to_dir` started in ``out`` with ``checkpoint_every`` and that was
    killed, from its last checkpoint, with the settings it was started with: it ends with the same
    gamma_ms, steps and bits as an uninterrupted run. ``progress`` and ``announce`` as :func:`run_to_dir`
    takes them. Returns a RunRecord as :func:`run_to_dir`."""
    from .io import load_packing

    out = os.fspath(out)
    settings, params = read_run_settings(out)
    _announce(announce)
    source = settings["from"]
    prep_info: dict = {}
    if source is None and os.path.isfile(os.path.join(out, "prepare.json")):  # the preparation had ended
        source = os.path.join(out, "initial.npz")
    packing = None
    if source is not None:
        packing = load_packing(source)
        if os.path.isfile(os.path.join(out, "prepare.json")):
            prep_info = json.loads(Path(out, "prepare.json").read_text())
    return _drive(
        params,
        out,
        seed=settings["seed"],
        packing=packing,
        prepare_only=settings["prepare_only"],
        every=settings["checkpoint_every"],
        every_steps=None,
        every_strain=None,
        log=None,
        progress=progress,
        prep_info=prep_info,
    )


def _drive(
    params, out, *, seed, packing, prepare_only, every, every_steps, every_strain, log, progress, prep_info
) -> RunRecord:
    from .protocols import prepare_packing, shear_to_ms
    from .protocols.checkpoint import Checkpoint

    recording = every_steps is not None or every_strain is not None
    incremental = params.protocol == "incremental"

    def checkpoint(stage):
        return None if every is None else Checkpoint(os.path.join(out, f"checkpoint-{stage}.npz"), every)

    prep = None
    if packing is None:
        prep = prepare_packing(params, seed, progress, checkpoint=checkpoint("prepare"))
        packing = prep.packing
        prep_info = dict(
            prepare_converged=prep.converged,
            prepare_steps=prep.steps,
            prepare_seconds=prep.wall_seconds,
            phi_0=prep.phi,
            prepare_resumed_from=prep.resumed_from,
        )
        if every is not None:  # the preparation is safe: a resumed run starts from it
            packing.to_npz(os.path.join(out, "initial.npz"))
            write_text(os.path.join(out, "prepare.json"), json.dumps(prep_info, indent=1))
            checkpoint("prepare").clear()
    record: dict = {"params": params.to_dict(), "seed": seed, **prep_info}
    result = None
    drive = not prepare_only and (prep is None or prep.converged)
    if drive and incremental:
        from .protocols.incremental import incremental_to_ms

        result = incremental_to_ms(packing, params, seed=seed, progress=progress)
        if prep is not None:
            result = dataclasses.replace(result, prepare_steps=prep.steps, prepare_seconds=prep.wall_seconds)
    elif drive:
        if recording or log is not None:
            from .io.record import record_run

            if out is not None:
                os.makedirs(out, exist_ok=True)
            result = record_run(
                packing,
                params,
                out if recording else None,
                every_steps=every_steps,
                every_strain=every_strain,
                progress=progress,
                log=log,
                seed=seed,
            )
        else:
            result = shear_to_ms(
                packing, params, seed=seed, progress=progress, checkpoint=checkpoint("shear")
            )
        if prep_info:
            result = dataclasses.replace(
                result, prepare_steps=prep_info["prepare_steps"], prepare_seconds=prep_info["prepare_seconds"]
            )
    if result is not None:
        record.update(result.to_dict())
    if out is not None:
        _write(out, packing, result, record, checkpointed=every is not None)
    return RunRecord(record=record, result=result, packing=packing, out=out)


def _write(out, packing, result, record, *, checkpointed: bool) -> None:
    os.makedirs(out, exist_ok=True)
    packing.to_npz(os.path.join(out, "initial.npz"))
    if result is not None:
        result.final.to_npz(os.path.join(out, "final.npz"))
    for step in getattr(result, "increments", ()):
        os.makedirs(os.path.join(out, "steps"), exist_ok=True)
        step.final.to_npz(os.path.join(out, "steps", f"step_{step.k:04d}.npz"))
    write_text(os.path.join(out, "result.json"), json.dumps(record, indent=1, default=float))
    if checkpointed:  # the run is finished and stored: its checkpoints go
        for name in CHECKPOINT_FILES:
            path = os.path.join(out, name)
            if os.path.exists(path):
                os.remove(path)
            remove_temporaries(path)  # of a save killed mid-write


__all__ = ["CHECKPOINT_FILES", "RUN_FILE", "RunRecord", "read_run_settings", "resume_run", "run_to_dir"]
