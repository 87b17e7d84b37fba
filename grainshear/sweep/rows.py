"""The rows a sweep stores, written once: what each result type puts in its row, and the columns the client adds.

A worker's task turns its result into the columns of a row with :func:`to_row` (a
:class:`~grainshear.protocols.results.PrepareResult` or :class:`~grainshear.protocols.results.RunResult`), or
with :func:`failed` when it raised, and stamps it with :func:`stamp` (worker, version, timings); the client
adds the identity columns (:func:`prep_identity`, :func:`run_identity`, :func:`step_identity`) before the
store (:class:`.store.Store`) writes it. The columns are those of :data:`.store.RESULT_COLUMNS`,
:data:`.store.PREP_COLUMNS` and :data:`.store.INCREMENT_COLUMNS`; units those of :mod:`grainshear.units`
(steps, seconds, strains dimensionless, the riverbed's displacement in D).
"""

from __future__ import annotations

import importlib
import importlib.util
import logging
import time
import traceback
from functools import singledispatch
from typing import Any

from .._version import __version__
from ..protocols.results import PrepareResult, RunResult
from ..status import RunStatus
from .store import from_json, to_json

logger = logging.getLogger(__name__)


def worker_address() -> str | None:
    """The address of the Dask worker running this task, or None outside a worker."""
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):  # not inside a Dask worker (e.g. called directly)
        return None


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


def error(exc: BaseException) -> tuple:
    """(message, traceback text) of ``exc``, inside its handler or after it (a batch's stored exceptions)."""
    return f"{type(exc).__name__}: {exc}", "".join(traceback.format_exception(exc))


def plate_of(packing) -> list:
    """The plate's reference point of ``packing`` as a list of floats (empty without a plate)."""
    return [float(v) for v in packing.plate_pos] if packing.plate_offsets.shape[0] else []


@singledispatch
def to_row(res) -> dict:
    """The row columns of a finished result: a preparation's (PrepareResult) or a driven run's (RunResult).

    A preparation: status (MS, or PREPARE_CAP when ``max_steps_prepare`` came first), converged, steps,
    wall_seconds, phi, measure (of its packing), error, traceback, resumed_from. A run: status, observable,
    value, censored, converged, steps, wall_seconds, phi_ms, plate_initial, plate_final, measure (of its final
    packing), resumed_from.
    """
    raise TypeError(f"no row for a {type(res).__name__}")


@to_row.register
def _prep_row(res: PrepareResult) -> dict:
    return {
        "status": RunStatus.MS if res.converged else RunStatus.PREPARE_CAP,
        "converged": bool(res.converged),
        "steps": int(res.steps),
        "wall_seconds": float(res.wall_seconds),
        "phi": float(res.phi),
        "measure": measure_columns(res.packing),
        "error": None,
        "traceback": None,
        "resumed_from": res.resumed_from,
    }


@to_row.register
def _run_row(res: RunResult) -> dict:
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
        "resumed_from": res.resumed_from,
    }


def failed(message: str, tb: str, **more) -> dict:
    """The columns of a preparation or run recorded as failed (``more``: columns to add, e.g. version)."""
    return {"status": RunStatus.FAILED, "converged": False, "error": message, "traceback": tb, **more}


def run_start(prep_row: dict) -> dict:
    """The first columns of a run's row: its preparation's steps and wall seconds, no error yet."""
    return {
        "prepare_steps": prep_row.get("steps"),
        "prepare_seconds": prep_row.get("wall_seconds"),
        "error": None,
        "traceback": None,
        "measure": None,
    }


def stamp(row: dict, t0: float, c0: float | None = None, started: float | None = None, ended: bool = False):
    """Add who computed ``row`` and when: worker, version, started_at (when ``started`` is given),
    finished_at (when ``ended``), task_seconds (wall seconds since ``t0``, a ``time.perf_counter``) and
    cpu_seconds (CPU seconds since ``c0``, a ``time.process_time``, when given). Returns ``row``."""
    row.update(worker=worker_address(), version=__version__)
    if started is not None:
        row["started_at"] = started
    if ended:
        row["finished_at"] = time.time()
    row["task_seconds"] = time.perf_counter() - t0
    if c0 is not None:
        row["cpu_seconds"] = time.process_time() - c0
    return row


# ----------------------------------------------------------------- the client's columns
def prep_identity(p, row: dict, session: int) -> dict:
    """``row`` of the preparation of statepoint ``p`` with its identity (prep_id, geometry, dim, L, seed,
    params), its session and when it was stored, its measure as JSON text."""
    row.update(
        prep_id=p.prep_id,
        geometry=p.geometry,
        dim=p.dim,
        L=p.L,
        seed=p.seed,
        params=to_json(p.prep_params),
        session=session,
        finished_at=time.time(),
    )
    row["measure"] = to_json(row.get("measure"))
    return row


def run_identity(task_id: str, row: dict, session: int, attempts: int) -> dict:
    """``row`` of run ``task_id`` as the store takes it: its JSON columns as text, session and attempts."""
    for k in ("measure", "plate_initial", "plate_final"):
        row[k] = to_json(row.get(k))
    row.update(task_id=task_id, session=session, attempts=attempts)
    row.setdefault("finished_at", time.time())
    return row


def failed_run(task_id: str, message: str, tb: str, session: int, attempts: int) -> dict:
    """The stored row of a run recorded as failed by the client (its task was lost, or its preparation)."""
    return {
        "task_id": task_id,
        **failed(message, tb, version=__version__),
        "session": session,
        "attempts": attempts,
        "finished_at": time.time(),
    }


def step_identity(row: dict, task_id: str, k: int, sigma: float, session: int) -> dict:
    """``row`` of step ``k`` (at ``sigma``) of the incremental path ``task_id`` as the store takes it."""
    for name in ("plate_final", "measure"):
        row[name] = to_json(row.get(name))
    row.update(task_id=task_id, k=k, sigma=sigma, session=session)
    return row


def path_row(done: list, last: dict, value: dict) -> dict:
    """The run row of an incremental path that ended at step row ``last`` (after the MS steps ``done``;
    ``value`` the last step's task value, with the preparation's columns)."""
    status = RunStatus(last["status"])
    rows = [*done, last]
    row: dict[str, Any] = {
        "status": status,
        "observable": last.get("observable"),
        "value": last.get("value"),
        "censored": status.censored if status is not RunStatus.FAILED else None,
        "converged": status is RunStatus.MS,
        "steps": sum(r.get("steps") or 0 for r in rows),
        "wall_seconds": sum(r.get("wall_seconds") or 0.0 for r in rows),
        "task_seconds": sum(r.get("task_seconds") or 0.0 for r in rows),
        "prepare_steps": value.get("prepare_steps"),
        "prepare_seconds": value.get("prepare_seconds"),
        "phi_ms": last.get("phi_ms"),
        "plate_initial": value.get("plate_initial"),
        "plate_final": from_json(last["plate_final"]) if isinstance(last.get("plate_final"), str) else None,
        "measure": from_json(last["measure"]) if isinstance(last.get("measure"), str) else None,
        "error": last.get("error"),
        "traceback": last.get("traceback"),
        "worker": last.get("worker"),
        "version": last.get("version"),
        "finished_at": last.get("finished_at"),
    }
    return row
