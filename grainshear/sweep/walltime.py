"""Walltime-aware execution: checkpoints on the workers, and tasks handed back before their worker is gone.

With ``checkpoint_every`` a task saves its state every so many seconds under ``out/checkpoints``
(:func:`checkpoint_for`) and, a margin before its worker's deadline (:func:`worker_deadline`: a batch job's
walltime, or a Dask worker's ``lifetime``), saves and returns a *handed back* value (:func:`handed_back`)
instead of a row; the client submits it again (:func:`resubmit_handed_back`) and the next worker continues from the
checkpoint, bit for bit. The client records each hand-back, each resumption and each value read back from
a batched task's kept values as a row of the store's ``checkpoints`` table (:func:`checkpoint_event`).
"""

from __future__ import annotations

import logging
import os
import time
from typing import TYPE_CHECKING

from ..protocols.checkpoint import Checkpoint
from . import layout
from .rows import worker_address

if TYPE_CHECKING:
    from .execute import Execution

logger = logging.getLogger(__name__)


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
    return Checkpoint(
        layout.checkpoint_file(ckpt["out"], kind, ident),
        every_seconds=ckpt["every"],
        deadline=worker_deadline(),
        margin=ckpt.get("margin", 30.0),
    )


def step_ident(task_id: str, k: int) -> str:
    """The checkpoint name of step ``k`` of the incremental path ``task_id``."""
    return f"{task_id}-step{int(k)}"


def passed_on(prep: dict) -> dict:
    """The value of a task that depends on a handed-back preparation: handed back with it, nothing done."""
    return {"handed_back": prep["handed_back"], "row": None, "final": None}


def handed_back(kind_key: str, ident: str, exc) -> dict:
    """The value of a task handed back near its worker's deadline. The worker is not closed here: closing it
    at once can lose this very value (Dask drops a retiring worker's results that no other worker can take,
    before the client has fetched them); its own lifetime closes it within the margin, and a task it gets
    meanwhile hands itself back after one block."""
    return {
        kind_key: ident,
        "handed_back": {"stage": exc.stage, "step": exc.step, "worker": worker_address()},
        "row": None,
        "packing": None,
        "final": None,
    }


def checkpoint_event(ident, kind, event, info, session) -> dict:
    """A row of the store's ``checkpoints`` table (``info``: the task's stage, step and worker)."""
    return {
        "id": ident,
        "kind": kind,
        "event": event,
        "stage": info.get("stage"),
        "step": info.get("step"),
        "worker": info.get("worker"),
        "session": session,
        "at": time.time(),
    }


def resubmit_handed_back(ex: Execution, f, kind, ident, info, events) -> None:
    """A task saved its checkpoint near its worker's deadline: submit it again (not an attempt lost).

    A run handed back because its preparation was (Dask computed a lost preparation again, and that was
    handed back) gets its preparation submitted again too: read back from the store when it is there.
    """
    if kind == "run" and info.get("stage") == "prepare":
        if ex.current.get(ident) is not f:
            return
        kind, ident = "prep", ex.point[ident].prep_id
        if ident not in ex.stored:
            payload = ex.plan.stored_payload(ex.store.preps().get(ident))
            if payload is not None:
                ex.stored[ident] = payload
    elif kind == "prep" and ex.prep_future.get(ident) is not f:
        return
    if kind == "prep":
        ex.resubmit_prep(ident)
    else:
        if ex.current.get(ident) is not f:  # superseded (its preparation was handed back)
            return
        ex.store.mark_submitted([ident])
        ex.submit_run(ex.point[ident])
    ex.handed_back += 1
    if info.get("k") is not None:  # a step of an incremental path: named as its checkpoint is
        kind, ident = "step", step_ident(ident, info["k"])
    events.append(checkpoint_event(ident, kind, "handed_back", info, ex.session))


def resumed_events(ex: Execution, preps, runs, steps) -> list:
    """A ``resumed`` checkpoint event for each finished row that continued from a checkpoint (a step of
    an incremental path: the event's id is its checkpoint's name, :func:`step_ident`), and a
    ``read_back`` event for each row of a batched task read back from its kept value (:mod:`.kept`):
    ``stage`` "prepare" or "shear", ``step`` its last step (nothing was computed again), ``worker`` the
    one that read it (None: the client)."""
    out = []
    for kind, rows in (("prep", preps), ("run", runs), ("step", steps)):
        for row in rows:
            stage = "prepare" if kind == "prep" else "shear"
            back = row.get("read_back")
            if back is not None:
                ex.read_back += 1
                if kind == "prep":  # not computed by this try
                    ex.prep_ids_run.discard(row["prep_id"])
                info = {"stage": stage, "step": row.get("steps"), "worker": back.get("worker")}
                ident = row["prep_id"] if kind == "prep" else row["task_id"]
                out.append(checkpoint_event(ident, kind, "read_back", info, ex.session))
            if row.get("resumed_from") is not None:
                info = {"stage": stage, "step": int(row["resumed_from"]), "worker": row.get("worker")}
                if kind == "prep":
                    ident = row["prep_id"]
                else:
                    ident = row["task_id"] if kind == "run" else step_ident(row["task_id"], row["k"])
                out.append(checkpoint_event(ident, kind, "resumed", info, ex.session))
    return out
