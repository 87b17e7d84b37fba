"""The work a sweep hands to Dask workers: pure functions from parameters to plain rows (and packings).

Workers return rows and Packing objects to the client, which alone writes the store and the npz files (so a
cluster needs no shared file system); the one exception is ``DIR/checkpoints``, where, when they see it,
workers save checkpoints (``checkpoint_every``) and batched tasks keep their finished values (:mod:`.kept`).
A run that raises, numerically (:class:`~grainshear.errors.SimulationError`) or through a bug, returns a
``failed`` row with its message and traceback instead of raising, so that the sweep goes on. Units: those of
:mod:`grainshear.units`.
"""

from __future__ import annotations

import importlib
import importlib.util
import logging
import os
import time
import traceback
import warnings
from typing import Any

from .._version import __version__
from ..errors import PhysicsWarning
from ..status import RunStatus
from . import layout

logger = logging.getLogger(__name__)


def _worker_address() -> str | None:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):  # not inside a Dask worker (e.g. called directly)
        return None


def _build_params(d: dict):
    from ..params import params_from_dict

    with warnings.catch_warnings():  # the client warned once when it read the study
        warnings.simplefilter("ignore", PhysicsWarning)
        return params_from_dict(d)


def _measure_function():
    """``grainshear.measure.measure_packing``, or None while that module does not exist."""
    if importlib.util.find_spec("grainshear.measure") is None:
        return None
    return getattr(importlib.import_module("grainshear.measure"), "measure_packing", None)


def measure_columns(packing) -> dict | None:
    """The microstructure of ``packing`` as a flat dict of floats (None without ``grainshear.measure``).

    A measurement that raises does not lose the run: the dict then holds only ``measure_error``.
    """
    fn = _measure_function()
    if fn is None:
        return None
    try:
        return {k: float(v) for k, v in fn(packing).items()}
    except Exception as exc:
        logger.warning("measure_packing failed: %s", exc, exc_info=True)
        return {"measure_error": f"{type(exc).__name__}: {exc}"}


def _error(exc: BaseException) -> tuple:
    """(message, traceback text) of ``exc``, inside its handler or after it (a batch's stored exceptions)."""
    return f"{type(exc).__name__}: {exc}", "".join(traceback.format_exception(exc))


def worker_deadline() -> float | None:
    """When this worker will be gone (seconds since the epoch), or None when nothing says.

    ``GRAINSHEAR_DEADLINE`` (seconds since the epoch, e.g. set by a job script from its walltime) wins;
    otherwise a Dask worker started with a ``lifetime`` (dask-jobqueue's ``--lifetime``) ends that long after
    its process started (the process's start is a little before the worker's, so this errs early).
    """
    text = os.environ.get("GRAINSHEAR_DEADLINE")
    if text:
        try:
            return float(text)
        except ValueError:
            logger.warning("GRAINSHEAR_DEADLINE=%r is not a number of seconds since the epoch; ignored", text)
    try:
        from distributed import get_worker

        worker = get_worker()
    except (ImportError, ValueError):  # not inside a Dask worker
        return None
    lifetime = getattr(worker, "lifetime", None)
    if not lifetime:
        return None
    import psutil  # type: ignore[import-untyped]  # a dependency of distributed

    return psutil.Process().create_time() + float(lifetime)


def checkpoint_for(ckpt: dict | None, kind: str, ident: str):
    """The :class:`~grainshear.protocols.checkpoint.Checkpoint` of a preparation (``kind`` "prep"), a run
    ("run") or a step of an incremental path ("step", ``ident`` :func:`step_ident`) under the sweep's settings
    ``ckpt`` ({"out", "every", "margin"}), or None when they are off."""
    if not ckpt:
        return None
    from ..protocols.checkpoint import Checkpoint

    return Checkpoint(
        layout.checkpoint_file(ckpt["out"], kind, ident),
        every_seconds=ckpt["every"],
        deadline=worker_deadline(),
        margin=ckpt.get("margin", 30.0),
    )


def step_ident(task_id: str, k: int) -> str:
    """The checkpoint name of step ``k`` of the incremental path ``task_id``."""
    return f"{task_id}-step{int(k)}"


def _passed_on(prep: dict) -> dict:
    """The value of a task that depends on a handed-back preparation: handed back with it, nothing done."""
    return {"handed_back": prep["handed_back"], "row": None, "final": None}


def _handed_back(kind_key: str, ident: str, exc) -> dict:
    """The value of a task handed back near its worker's deadline. The worker is not closed here: closing it
    at once can lose this very value (Dask drops a retiring worker's results that no other worker can take,
    before the client has fetched them); its own lifetime closes it within the margin, and a task it gets
    meanwhile hands itself back after one block."""
    return {
        kind_key: ident,
        "handed_back": {"stage": exc.stage, "step": exc.step, "worker": _worker_address()},
        "row": None,
        "packing": None,
        "final": None,
    }


def prepare_task(prep_params: dict, seed: int, prep_id: str, ckpt: dict | None = None) -> dict:
    """Prepare the Sigma = 0 MS packing of (``prep_params``, ``seed``) on a worker.

    With ``ckpt`` (the sweep's checkpoint settings) the preparation saves its state as they ask and continues
    from a saved one; near the worker's deadline it saves and returns ``handed_back`` (no row, no packing).

    Returns
    -------
    dict with ``prep_id``, ``packing`` (Packing, None when the preparation raised) and ``row``: status (a
    :class:`~grainshear.status.RunStatus`: MS, PREPARE_CAP when ``max_steps_prepare`` was reached first, FAILED
    when it raised), converged, steps,
    wall_seconds, phi, measure (dict or None), error, traceback, worker, version, task_seconds.
    """
    t0, c0 = time.perf_counter(), time.process_time()
    packing = None
    from ..protocols.checkpoint import HandBack

    try:
        from ..protocols import prepare_packing

        res = prepare_packing(
            _build_params(prep_params), seed, checkpoint=checkpoint_for(ckpt, "prep", prep_id)
        )
        packing = res.packing
        row: dict[str, Any] = _prep_columns(res, res.resumed_from)
    except HandBack as exc:
        return _handed_back("prep_id", prep_id, exc)
    except Exception as exc:  # noqa: BLE001 - recorded as failed, with its traceback
        message, tb = _error(exc)
        row = {"status": RunStatus.FAILED, "converged": False, "error": message, "traceback": tb}
    row.update(
        worker=_worker_address(),
        version=__version__,
        task_seconds=time.perf_counter() - t0,
        cpu_seconds=time.process_time() - c0,
    )
    return {"prep_id": prep_id, "row": row, "packing": packing}


def _prep_columns(res, resumed_from) -> dict:
    """The row columns of a finished preparation ``res`` (a PrepareResult)."""
    return {
        "status": RunStatus.MS if res.converged else RunStatus.PREPARE_CAP,
        "converged": bool(res.converged),
        "steps": int(res.steps),
        "wall_seconds": float(res.wall_seconds),
        "phi": float(res.phi),
        "measure": measure_columns(res.packing),
        "error": None,
        "traceback": None,
        "resumed_from": resumed_from,
    }


def _run_columns(res, resumed_from) -> dict:
    """The row columns of a finished driven run ``res`` (a RunResult)."""
    return {
        "status": res.status,
        "observable": res.observable,
        "value": float(res.value),
        "censored": bool(res.censored),
        "converged": bool(res.converged),
        "steps": int(res.steps),
        "wall_seconds": float(res.wall_seconds),
        "phi_ms": float(res.phi_ms),
        "plate_initial": [float(v) for v in res.plate_initial],
        "plate_final": [float(v) for v in res.plate_final],
        "measure": measure_columns(res.final),
        "resumed_from": resumed_from,
    }


def stored_prep(payload: dict) -> dict:
    """Identity: a preparation read back from the store, handed to runs like a fresh one.

    Submitting it as a task (rather than scattering the data) lets Dask rebuild it if the worker holding it
    dies.
    """
    return payload


def run_task(
    prep: dict, params: dict, seed: int, task_id: str, keep_packing: bool, ckpt: dict | None = None
) -> dict:
    """Drive the prepared packing ``prep`` (a :func:`prepare_task` result) at ``params`` on a worker.

    With ``ckpt`` (the sweep's checkpoint settings) the driven stage saves its state as they ask and continues
    from a saved one; near the worker's deadline it saves and returns ``handed_back`` (``row`` None), as it
    does at once when ``prep`` was handed back.

    Returns
    -------
    dict with ``task_id``, ``final`` (the final Packing when ``keep_packing``, else None) and ``row``: status
    (a :class:`~grainshear.status.RunStatus`), observable, value, censored, converged,
    steps, wall_seconds, prepare_steps, prepare_seconds, phi_ms, plate_initial, plate_final, measure, error,
    traceback, worker, version, started_at, finished_at, task_seconds.
    """
    from ..protocols.checkpoint import HandBack

    if prep.get("handed_back"):  # the preparation was handed back: so is this run
        return {"task_id": task_id, **_passed_on(prep)}
    t0, c0 = time.perf_counter(), time.process_time()
    started = time.time()
    final = None
    p = prep["row"]
    row = {
        "prepare_steps": p.get("steps"),
        "prepare_seconds": p.get("wall_seconds"),
        "error": None,
        "traceback": None,
        "measure": None,
    }
    try:
        from ..model.geometry import get_geometry

        pr = _build_params(params)
        observable = get_geometry(pr.geometry).observable
        if p["status"] == RunStatus.FAILED:
            row.update(
                status=RunStatus.FAILED,
                observable=observable,
                converged=False,
                error=f"preparation failed: {p['error']}",
                traceback=p["traceback"],
            )
        elif p["status"] == RunStatus.PREPARE_CAP:
            # recorded, never dropped: the preparation never reached MS (not censored: counted apart)
            packing = prep["packing"]
            plate = [float(v) for v in packing.plate_pos] if packing.plate_offsets.shape[0] else []
            row.update(
                status=RunStatus.PREPARE_CAP,
                observable=observable,
                value=0.0,
                censored=RunStatus.PREPARE_CAP.censored,
                converged=False,
                steps=0,
                wall_seconds=0.0,
                phi_ms=p.get("phi"),
                plate_initial=plate,
                plate_final=plate,
            )
        else:
            from ..protocols import shear_to_ms

            res = shear_to_ms(prep["packing"], pr, seed=seed, checkpoint=checkpoint_for(ckpt, "run", task_id))
            row.update(_run_columns(res, res.resumed_from))
            if keep_packing:
                final = res.final
    except HandBack as exc:
        return _handed_back("task_id", task_id, exc)
    except Exception as exc:  # noqa: BLE001 - a run that raises is recorded as failed; the sweep goes on
        message, tb = _error(exc)
        row.update(status=RunStatus.FAILED, converged=False, error=message, traceback=tb)
    row.update(
        worker=_worker_address(),
        version=__version__,
        started_at=started,
        finished_at=time.time(),
        task_seconds=time.perf_counter() - t0,
        cpu_seconds=time.process_time() - c0,
    )
    return {"task_id": task_id, "row": row, "final": final}


def step_task(
    prep: dict, prev, params: dict, seed: int, task_id: str, k: int, sigma_k: float, ckpt: dict | None = None
) -> dict:
    """Step ``k`` of an incremental path on a worker: raise Sigma to ``sigma_k`` on ``prev`` and run to MS.

    With ``ckpt`` (the sweep's checkpoint settings) the step saves its state as they ask and continues from a
    saved one; near the worker's deadline it saves and returns ``handed_back`` (``row`` None), as a run does.

    Parameters
    ----------
    prep : the path's preparation (a :func:`prepare_task` result): its Sigma = 0 packing starts step 1 and is
        the reference of the cumulative value.
    prev : Packing or None, the end state of step k - 1 (None for k = 1: the preparation's packing).
    params : dict, the path's parameters (``protocol = "incremental"``); k : int >= 1; sigma_k : its Sigma.

    Returns
    -------
    dict with ``task_id``, ``k``, ``final`` (the step's end Packing, None when it raised or there was no
    packing), ``row`` (the step's row: status, observable, delta_value, value (cumulative), steps,
    wall_seconds, phi_ms, plate_final, measure, error, traceback, worker, version, task_seconds) and ``run``:
    None, or the path's run row (as :func:`run_task` gives it) when the preparation did not reach MS;
    prepare_steps, prepare_seconds and plate_initial of the preparation.
    """
    from ..protocols.checkpoint import HandBack

    t0, c0 = time.perf_counter(), time.process_time()
    if prep.get("handed_back"):  # the preparation was handed back: so is this step
        return {"task_id": task_id, "k": int(k), **_passed_on(prep)}
    if prep["row"]["status"] != RunStatus.MS:  # failed or prepare_cap: the path is one run row, no step
        out = run_task(prep, params, seed, task_id, False)
        return {"task_id": task_id, "k": int(k), "row": None, "final": None, "run": out["row"]}
    final = None
    row: dict[str, Any] = {"error": None, "traceback": None, "measure": None}
    try:
        from ..model.geometry import get_geometry
        from ..protocols.incremental import shear_step

        pr = _build_params(params)
        row["observable"] = get_geometry(pr.geometry).observable
        initial = prep["packing"]
        checkpoint = checkpoint_for(ckpt, "step", step_ident(task_id, k))
        step, res = shear_step(
            initial if prev is None else prev,
            initial,
            pr,
            int(k),
            float(sigma_k),
            seed=seed,
            checkpoint=checkpoint,
        )
        final = step.final
        row.update(
            status=step.status,
            delta_value=step.delta_value,
            value=step.value,
            steps=step.steps,
            wall_seconds=step.wall_seconds,
            phi_ms=step.phi_ms,
            plate_final=[float(v) for v in final.plate_pos] if final.plate_offsets.shape[0] else [],
            measure=measure_columns(final),
            resumed_from=res.resumed_from,
        )
    except HandBack as exc:
        value = _handed_back("task_id", task_id, exc)
        value["handed_back"]["k"] = int(k)  # the event names the step
        return {"k": int(k), **value}
    except Exception as exc:  # noqa: BLE001 - a step that raises ends its path as failed; the sweep goes on
        message, tb = _error(exc)
        row.update(status=RunStatus.FAILED, error=message, traceback=tb)
    row.update(
        worker=_worker_address(),
        version=__version__,
        finished_at=time.time(),
        task_seconds=time.perf_counter() - t0,
        cpu_seconds=time.process_time() - c0,
    )
    packing = prep["packing"]
    return {
        "task_id": task_id,
        "k": int(k),
        "row": row,
        "final": final,
        "run": None,
        "prepare_steps": prep["row"].get("steps"),
        "prepare_seconds": prep["row"].get("wall_seconds"),
        "plate_initial": [float(v) for v in packing.plate_pos] if packing.plate_offsets.shape[0] else [],
    }


def bundle_task(groups: list, keep_packing: bool, ckpt: dict | None = None) -> dict:
    """Prepare and run a bundle of preparations and their runs on one worker (see :mod:`.bundles`).

    Parameters
    ----------
    groups : list of dicts, each ``prep_id``, ``prep_params``, ``seed``, ``stored`` (a :func:`prepare_task`
        result read back from the store, or None to prepare it here) and ``runs``, a list of (params, seed,
        task_id) of the runs that start from it.
    keep_packing : bool, return each run's final packing; ckpt : the sweep's checkpoint settings, or None.

    Returns
    -------
    dict with ``preps`` (the :func:`prepare_task` results of the preparations made here), ``runs`` (the
    :func:`run_task` results, in order) and ``rest``: the groups not done, in the same form (non-empty only when
    a task was handed back near the worker's deadline; a preparation done here is then passed on as
    ``stored``), and ``handed_back`` (its details, or None).
    """
    out: dict[str, Any] = {"preps": [], "runs": [], "rest": [], "handed_back": None}
    for i, g in enumerate(groups):
        prep = g["stored"]
        if prep is None:
            prep = prepare_task(g["prep_params"], g["seed"], g["prep_id"], ckpt)
            if prep.get("handed_back"):
                out["rest"], out["handed_back"] = groups[i:], prep["handed_back"]
                return out
            out["preps"].append(prep)
        for j, (params, seed, task_id) in enumerate(g["runs"]):
            value = run_task(prep, params, seed, task_id, keep_packing, ckpt)
            if value.get("handed_back"):
                left = {**g, "stored": prep, "runs": g["runs"][j:]}
                out["rest"], out["handed_back"] = [left, *groups[i + 1 :]], value["handed_back"]
                return out
            out["runs"].append(value)
    return out


def batched_task(
    groups: list,
    keep_packing: bool,
    slots: int | None = None,
    device: str | None = None,
    kept: str | None = None,
) -> dict:
    """Prepare a point's preparations, then drive all their runs at once on the batched backend.

    Takes and returns what :func:`bundle_task` does (``groups``, ``keep_packing``; ``preps``, ``runs``,
    ``rest`` (always empty: the batched backend has no checkpoints inside a run to hand back), ``handed_back``
    None). The preparations run by :func:`_prepare_groups`; the runs that start from an MS preparation are
    driven together per parameter set by :func:`grainshear.protocols.batched.shear_batch` (``slots`` at a
    time, on ``device``: a GPU when there is one); the others are recorded as :func:`run_task` records them.

    ``kept`` (the sweep's :func:`.layout.kept_dir`, absolute, or None) keeps each preparation and each run as
    it ends (:mod:`.kept`), and a value already kept there is read back instead of computed: a task started
    again after its worker died, or by a re-run of a killed sweep, computes only what had not finished. A
    value read back has ``read_back`` in its row ({"worker": the worker that read it, "written_by": the one
    that computed it, "at": seconds since the epoch}); the rest of its row is as it was kept (a run's
    ``wall_seconds`` then its share of the batch's wall time until it ended).
    """
    import json

    from . import kept as kv

    worker = _worker_address()
    out: dict[str, Any] = {"preps": [], "runs": [], "rest": [], "handed_back": None}
    preps: dict[str, dict] = {}
    fresh = []
    for g in groups:
        if g["stored"] is not None:
            preps[g["prep_id"]] = g["stored"]
            continue
        value = kv.read_back(kept, "prep", g["prep_id"], False, worker)
        if value is None:
            fresh.append(g)
        else:
            preps[g["prep_id"]] = value

    def prep_done(_k: int, value: dict) -> None:
        if value["packing"] is not None:  # a preparation that raised is not kept: it is tried again
            kv.keep_value(kept, "prep", value["prep_id"], value["row"], value["packing"], worker)

    for value in _prepare_groups(fresh, prep_done, slots, device):
        preps[value["prep_id"]] = value
    out["preps"] = [preps[g["prep_id"]] for g in groups if g["stored"] is None]

    pending: dict[str, list] = {}
    by_id: dict[str, dict] = {}
    for g in groups:
        prep = preps[g["prep_id"]]
        for params, seed, task_id in g["runs"]:
            if prep["row"]["status"] != RunStatus.MS:
                by_id[task_id] = run_task(prep, params, seed, task_id, keep_packing)
                continue
            value = kv.read_back(kept, "run", task_id, keep_packing, worker)
            if value is not None:
                by_id[task_id] = value
            else:
                key = json.dumps(params, sort_keys=True, default=str)
                pending.setdefault(key, []).append((prep, params, seed, task_id))

    def run_done(value: dict) -> None:
        kv.keep_value(kept, "run", value["task_id"], value["row"], value["final"], worker)

    for runs in pending.values():
        for value in _batched_runs(runs, keep_packing, slots, device, on_done=run_done if kept else None):
            by_id[value["task_id"]] = value
    out["runs"] = [by_id[tid] for g in groups for _p, _s, tid in g["runs"]]
    return out


def _prepare_groups(groups: list, on_done=None, slots: int | None = None, device: str | None = None) -> list:
    """The :func:`prepare_task` values of ``groups`` (a :func:`batched_task`'s groups still to prepare),
    in order, calling ``on_done(k, value)`` as the k-th ends.

    The one place where a batched task prepares: the groups of one set of preparation parameters (one point:
    all of a task's, as the runner plans them) together on the batched backend
    (:func:`~grainshear.protocols.batched.prepare_batch`, ``slots`` at a time on ``device``). A preparation
    that failed numerically is recorded as failed (and not kept: it is tried again); when the batch fails as
    a whole, every preparation of it that had not ended is.
    """
    import json

    by_params: dict[str, list[int]] = {}
    for k, g in enumerate(groups):
        by_params.setdefault(json.dumps(g["prep_params"], sort_keys=True, default=str), []).append(k)
    values: list = [None] * len(groups)
    for ks in by_params.values():
        t0 = time.perf_counter()

        def value_of(k: int, res, t0: float = t0) -> dict:
            g = groups[k]
            if isinstance(res, BaseException):
                message, tb = _error(res)
                row = {"status": RunStatus.FAILED, "converged": False, "error": message, "traceback": tb}
                packing = None
            else:
                packing = res.packing
                row = _prep_columns(res, None)
            row.update(worker=_worker_address(), version=__version__, task_seconds=time.perf_counter() - t0)
            return {"prep_id": g["prep_id"], "row": row, "packing": packing}

        def done(i: int, res, ks=ks, value_of=value_of) -> None:
            k = ks[i]
            values[k] = value_of(k, res)
            if on_done is not None:
                on_done(k, values[k])

        try:
            from ..protocols.batched import prepare_batch

            prepare_batch(
                _build_params(groups[ks[0]]["prep_params"]),
                [groups[k]["seed"] for k in ks],
                slots=slots,
                device=device,
                on_done=done,
            )
        except Exception as exc:  # noqa: BLE001 - the whole batch failed: the rest recorded as failed
            for k in ks:
                if values[k] is None:
                    values[k] = value_of(k, exc)
    return values


def _batched_runs(runs: list, keep_packing: bool, slots, device, on_done=None) -> list:
    """The :func:`run_task` values of runs with one parameter set, driven together; ``on_done(value)`` is
    called with each as its run ends (its ``finished_at`` and ``task_seconds`` then, since the batch began).

    The values returned are those, with ``wall_seconds`` the run's share of the whole batch's wall time
    (:func:`~grainshear.protocols.batched.shear_batch`). When the batch fails as a whole, the runs that had
    ended keep their values and the others are recorded as failed.
    """
    t0 = time.perf_counter()
    started = time.time()
    ended: dict[int, dict] = {}

    def finished(k: int, res) -> None:
        try:
            ended[k] = _batched_value(runs[k], res, keep_packing, started, t0)
            if on_done is not None:
                on_done(ended[k])
        except Exception as exc:  # noqa: BLE001 - never lose the batch for one value: built again at the end
            logger.warning("run %s: its value could not be taken as it ended (%s)", runs[k][3], exc)
            ended.pop(k, None)

    results: list = []
    try:
        from ..protocols.batched import shear_batch

        pr = _build_params(runs[0][1])
        results = shear_batch(
            [prep["packing"] for prep, *_ in runs],
            pr,
            seeds=[seed for _prep, _p, seed, _t in runs],
            slots=slots,
            device=device,
            on_done=finished,
        )
    except Exception as exc:  # noqa: BLE001 - the whole batch failed: each run not ended recorded as failed
        results = [exc] * len(runs)
    values = []
    for k, (run, res) in enumerate(zip(runs, results, strict=True)):
        value = ended.get(k)
        if value is None:
            value = _batched_value(run, res, keep_packing, started, t0)
        elif not isinstance(res, BaseException) and value["row"].get("wall_seconds") is not None:
            value["row"]["wall_seconds"] = float(res.wall_seconds)
        values.append(value)
    return values


def _batched_value(run: tuple, res, keep_packing: bool, started: float, t0: float) -> dict:
    """The :func:`run_task` value of one run of a batch: ``res`` its RunResult or exception."""
    prep, _params, _seed, task_id = run
    p = prep["row"]
    row: dict[str, Any] = {
        "prepare_steps": p.get("steps"),
        "prepare_seconds": p.get("wall_seconds"),
        "error": None,
        "traceback": None,
        "measure": None,
    }
    final = None
    if isinstance(res, BaseException):
        message, tb = _error(res)
        row.update(status=RunStatus.FAILED, converged=False, error=message, traceback=tb)
    else:
        row.update(_run_columns(res, None))
        if keep_packing:
            final = res.final
    row.update(
        worker=_worker_address(),
        version=__version__,
        started_at=started,
        finished_at=time.time(),
        task_seconds=time.perf_counter() - t0,
    )
    return {"task_id": task_id, "row": row, "final": final}
