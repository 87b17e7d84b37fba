"""The work a sweep hands to Dask workers: pure functions from parameters to plain rows (and packings).

Workers never touch the results directory: they return rows and Packing objects to the client, which alone
writes the store and the npz files (so a cluster needs no shared file system). A run that raises, numerically
(:class:`~grainshear.errors.SimulationError`) or through a bug, returns a ``failed`` row with its message and
traceback instead of raising, so that the sweep goes on. Units: those of :mod:`grainshear.units`.
"""

from __future__ import annotations

import importlib
import importlib.util
import logging
import time
import traceback
import warnings
from typing import Any

from .._version import __version__
from ..errors import PhysicsWarning
from ..status import RunStatus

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
    return f"{type(exc).__name__}: {exc}", traceback.format_exc()


def prepare_task(prep_params: dict, seed: int, prep_id: str) -> dict:
    """Prepare the Sigma = 0 MS packing of (``prep_params``, ``seed``) on a worker.

    Returns
    -------
    dict with ``prep_id``, ``packing`` (Packing, None when the preparation raised) and ``row``: status (a
    :class:`~grainshear.status.RunStatus`: MS, PREPARE_CAP when ``max_steps_prepare`` was reached first, FAILED
    when it raised), converged, steps,
    wall_seconds, phi, measure (dict or None), error, traceback, worker, version, task_seconds.
    """
    t0 = time.perf_counter()
    packing = None
    try:
        from ..protocols import prepare_packing

        res = prepare_packing(_build_params(prep_params), seed)
        packing = res.packing
        row: dict[str, Any] = {
            "status": RunStatus.MS if res.converged else RunStatus.PREPARE_CAP,
            "converged": bool(res.converged),
            "steps": int(res.steps),
            "wall_seconds": float(res.wall_seconds),
            "phi": float(res.phi),
            "measure": measure_columns(packing),
            "error": None,
            "traceback": None,
        }
    except Exception as exc:  # noqa: BLE001 - recorded as failed, with its traceback
        message, tb = _error(exc)
        row = {"status": RunStatus.FAILED, "converged": False, "error": message, "traceback": tb}
    row.update(worker=_worker_address(), version=__version__, task_seconds=time.perf_counter() - t0)
    return {"prep_id": prep_id, "row": row, "packing": packing}


def stored_prep(payload: dict) -> dict:
    """Identity: a preparation read back from the store, handed to runs like a fresh one.

    Submitting it as a task (rather than scattering the data) lets Dask rebuild it if the worker holding it
    dies.
    """
    return payload


def run_task(prep: dict, params: dict, seed: int, task_id: str, keep_packing: bool) -> dict:
    """Drive the prepared packing ``prep`` (a :func:`prepare_task` result) at ``params`` on a worker.

    Returns
    -------
    dict with ``task_id``, ``final`` (the final Packing when ``keep_packing``, else None) and ``row``: status
    (a :class:`~grainshear.status.RunStatus`), observable, value, censored, converged,
    steps, wall_seconds, prepare_steps, prepare_seconds, phi_ms, plate_initial, plate_final, measure, error,
    traceback, worker, version, started_at, finished_at, task_seconds.
    """
    t0 = time.perf_counter()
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

            res = shear_to_ms(prep["packing"], pr, seed=seed)
            row.update(
                status=res.status,
                observable=res.observable,
                value=float(res.value),
                censored=bool(res.censored),
                converged=bool(res.converged),
                steps=int(res.steps),
                wall_seconds=float(res.wall_seconds),
                phi_ms=float(res.phi_ms),
                plate_initial=[float(v) for v in res.plate_initial],
                plate_final=[float(v) for v in res.plate_final],
                measure=measure_columns(res.final),
            )
            if keep_packing:
                final = res.final
    except Exception as exc:  # noqa: BLE001 - a run that raises is recorded as failed; the sweep goes on
        message, tb = _error(exc)
        row.update(status=RunStatus.FAILED, converged=False, error=message, traceback=tb)
    row.update(
        worker=_worker_address(),
        version=__version__,
        started_at=started,
        finished_at=time.time(),
        task_seconds=time.perf_counter() - t0,
    )
    return {"task_id": task_id, "row": row, "final": final}
