"""The work a sweep hands to Dask workers: pure functions from parameters to plain rows (and packings).

Workers return rows and Packing objects to the client, which alone writes the store and the npz files (so a
cluster needs no shared file system); the one exception is ``DIR/checkpoints``, where, when they see it,
workers save checkpoints (``checkpoint_every``, :mod:`.walltime`) and batched tasks keep their finished
values (:mod:`.kept`, :mod:`.batched_tasks`). A run that raises, numerically
(:class:`~grainshear.errors.SimulationError`) or through a bug, returns a ``failed`` row with its message and
traceback instead of raising, so that the sweep goes on. A row's columns come from its result
(:func:`.rows.to_row`). Units: those of :mod:`grainshear.units`.
"""

from __future__ import annotations

import time
import warnings
from typing import Any

from ..errors import PhysicsWarning
from ..model.geometry import get_geometry
from ..params import params_from_dict
from ..protocols import prepare_packing, shear_to_ms
from ..protocols.checkpoint import HandBack
from ..protocols.incremental import shear_step
from ..status import RunStatus
from .rows import error, failed, measure_columns, plate_of, run_start, stamp, to_row
from .walltime import checkpoint_for, handed_back, passed_on, step_ident

__all__ = [
    "build_params",
    "bundle_task",
    "measure_columns",
    "prepare_task",
    "run_task",
    "step_task",
    "stored_prep",
]


def build_params(d: dict):
    """The parameters object (ShearParams or RiverbedParams) of a task's parameter dict, without warning
    again of what the client warned of once when it read the study."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicsWarning)
        return params_from_dict(d)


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
    try:
        res = prepare_packing(
            build_params(prep_params), seed, checkpoint=checkpoint_for(ckpt, "prep", prep_id)
        )
        packing = res.packing
        row: dict[str, Any] = to_row(res)
    except HandBack as exc:
        return handed_back("prep_id", prep_id, exc)
    except Exception as exc:  # noqa: BLE001 - recorded as failed, with its traceback
        row = failed(*error(exc))
    return {"prep_id": prep_id, "row": stamp(row, t0, c0), "packing": packing}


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
    if prep.get("handed_back"):  # the preparation was handed back: so is this run
        return {"task_id": task_id, **passed_on(prep)}
    t0, c0 = time.perf_counter(), time.process_time()
    started = time.time()
    final = None
    p = prep["row"]
    row = run_start(p)
    try:
        pr = build_params(params)
        observable = get_geometry(pr.geometry).observable
        if p["status"] == RunStatus.FAILED:
            row.update(failed(f"preparation failed: {p['error']}", p["traceback"]), observable=observable)
        elif p["status"] == RunStatus.PREPARE_CAP:
            # recorded, never dropped: the preparation never reached MS (not censored: counted apart)
            plate = plate_of(prep["packing"])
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
            res = shear_to_ms(prep["packing"], pr, seed=seed, checkpoint=checkpoint_for(ckpt, "run", task_id))
            row.update(to_row(res))
            if keep_packing:
                final = res.final
    except HandBack as exc:
        return handed_back("task_id", task_id, exc)
    except Exception as exc:  # noqa: BLE001 - a run that raises is recorded as failed; the sweep goes on
        row.update(failed(*error(exc)))
    return {"task_id": task_id, "row": stamp(row, t0, c0, started=started, ended=True), "final": final}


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
    t0, c0 = time.perf_counter(), time.process_time()
    if prep.get("handed_back"):  # the preparation was handed back: so is this step
        return {"task_id": task_id, "k": int(k), **passed_on(prep)}
    if prep["row"]["status"] != RunStatus.MS:  # failed or prepare_cap: the path is one run row, no step
        out = run_task(prep, params, seed, task_id, False)
        return {"task_id": task_id, "k": int(k), "row": None, "final": None, "run": out["row"]}
    final = None
    row: dict[str, Any] = {"error": None, "traceback": None, "measure": None}
    try:
        pr = build_params(params)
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
        row.update({k: getattr(step, k) for k in ("status", "delta_value", "value", "steps", "wall_seconds")})
        row.update(
            phi_ms=step.phi_ms,
            plate_final=plate_of(final),
            measure=measure_columns(final),
            resumed_from=res.resumed_from,
        )
    except HandBack as exc:
        value = handed_back("task_id", task_id, exc)
        value["handed_back"]["k"] = int(k)  # the event names the step
        return {"k": int(k), **value}
    except Exception as exc:  # noqa: BLE001 - a step that raises ends its path as failed; the sweep goes on
        message, tb = error(exc)
        row.update(status=RunStatus.FAILED, error=message, traceback=tb)
    return {
        "task_id": task_id,
        "k": int(k),
        "row": stamp(row, t0, c0, ended=True),
        "final": final,
        "run": None,
        "prepare_steps": prep["row"].get("steps"),
        "prepare_seconds": prep["row"].get("wall_seconds"),
        "plate_initial": plate_of(prep["packing"]),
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
