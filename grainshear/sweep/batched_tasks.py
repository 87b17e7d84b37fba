"""The batched backend's task: a point's preparations and all their runs driven together on one worker.

:func:`batched_task` takes and returns what :func:`.tasks.bundle_task` does; its preparations run together
(:func:`~grainshear.protocols.batched.prepare_batch`) and so do the runs of each parameter set
(:func:`~grainshear.protocols.batched.shear_batch`), on a GPU when the worker has one. Each preparation and
run is kept as it ends (:mod:`.kept`), so that a task run again computes only what had not finished. Rows
come from the results as in the serial tasks (:func:`.rows.to_row`). Units: those of :mod:`grainshear.units`.
"""

from __future__ import annotations

import json
import logging
import time
from typing import Any

from ..protocols.batched import prepare_batch, shear_batch
from ..status import RunStatus
from . import kept as kv
from .rows import error, failed, run_start, stamp, to_row, worker_address
from .tasks import build_params, run_task

logger = logging.getLogger(__name__)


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
    worker = worker_address()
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
    by_params: dict[str, list[int]] = {}
    for k, g in enumerate(groups):
        by_params.setdefault(json.dumps(g["prep_params"], sort_keys=True, default=str), []).append(k)
    values: list = [None] * len(groups)
    for ks in by_params.values():
        t0 = time.perf_counter()

        def value_of(k: int, res, t0: float = t0) -> dict:
            g = groups[k]
            if isinstance(res, BaseException):
                row, packing = failed(*error(res)), None
            else:
                row, packing = to_row(res), res.packing
            return {"prep_id": g["prep_id"], "row": stamp(row, t0), "packing": packing}

        def done(i: int, res, ks=ks, value_of=value_of) -> None:
            k = ks[i]
            values[k] = value_of(k, res)
            if on_done is not None:
                on_done(k, values[k])

        try:
            prepare_batch(
                build_params(groups[ks[0]]["prep_params"]),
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
        pr = build_params(runs[0][1])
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
    row: dict[str, Any] = run_start(prep["row"])
    final = None
    if isinstance(res, BaseException):
        row.update(failed(*error(res)))
    else:
        row.update(to_row(res))
        if keep_packing:
            final = res.final
    return {"task_id": task_id, "row": stamp(row, t0, started=started, ended=True), "final": final}
