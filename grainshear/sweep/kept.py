"""The finished values of a batched task, kept as files until the client has stored their rows.

A batched task (:func:`.tasks.batched_task`) prepares many packings and drives all their runs, and returns
them together at its end. So that a worker killed mid-task, or a killed sweep, loses only the values that had
not finished, the task keeps each preparation and each run as it ends, in the sweep's
``DIR/checkpoints/batched/`` (:func:`.layout.kept_dir`)::

    <kind>-<id>.json   the value's row (the dict the task returns) and its meta: format, kind ("prep" or
                       "run"), id (the prep_id or task_id), version, the writer's pid, host and worker, the
                       time, and whether a packing goes with it
    <kind>-<id>.npz    that packing (a preparation's Sigma = 0 packing; a run's final one with
                       ``keep_packings``), :meth:`~grainshear.model.state.Packing.to_npz`: no pickle

each written atomically (:mod:`grainshear.atomic`), the packing first, so that the JSON file is the value's
commit. A task started again (Dask re-running it after its worker died, a re-run of a killed sweep, or a task
submitted again after a ``KilledWorker``) reads the values kept there and computes only the others; the client
deletes a value's files once its row is committed, and at the end of a sweep those of every stored row.

Always on with the batched backend (two small files per finished value at most). The client makes the folder;
a worker keeps values only where it sees it (on a cluster whose workers do not share DIR's file system nothing
is kept, and a lost task is run whole, as before). A write that fails is logged and the task goes on; a file
that cannot be read, or that holds another value, is ignored and the value is computed again.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import socket
import time

from .._version import __version__
from ..atomic import write_text
from ..errors import ParameterError
from ..model.state import Packing
from ..status import RunStatus

logger = logging.getLogger(__name__)

#: version of the files' layout
FORMAT = 1
#: the kinds of kept values: a preparation (id a prep_id) or a run (id a task_id)
KINDS = ("prep", "run")


def _paths(folder: str, kind: str, ident: str) -> tuple[str, str]:
    if kind not in KINDS:
        raise ParameterError(f"kind must be one of {', '.join(repr(k) for k in KINDS)} (got {kind!r})")
    stem = os.path.join(os.fspath(folder), f"{kind}-{ident}")
    return stem + ".json", stem + ".npz"


def _plain(v):
    """JSON for the odd value of a row (a numpy scalar); anything else is a bug in the row."""
    if hasattr(v, "item"):
        return v.item()
    raise TypeError(f"not a plain value: {v!r}")


def keep_value(folder, kind: str, ident: str, row: dict, packing=None, worker: str | None = None) -> bool:
    """Keep a finished value: ``row`` (a dict of plain values) and its ``packing`` (or None), as
    ``folder/<kind>-<ident>.json`` (and ``.npz``). Returns whether it was kept: False when ``folder`` is None
    or not there (the worker does not see the sweep's directory), or when writing failed (logged)."""
    if folder is None or not os.path.isdir(folder):
        return False
    text_path, npz_path = _paths(folder, kind, ident)
    meta = {
        "format": FORMAT,
        "kind": kind,
        "id": ident,
        "version": __version__,
        "pid": os.getpid(),
        "host": socket.gethostname(),
        "worker": worker,
        "at": time.time(),
        "packing": packing is not None,
    }
    try:
        text = json.dumps({"meta": meta, "row": row}, default=_plain)  # NaN kept as NaN: read back as it was
        if packing is not None:
            packing.to_npz(npz_path)  # atomic, before the JSON that commits the value
        write_text(text_path, text)
    except Exception as exc:  # noqa: BLE001 - a value not kept is computed again if the task is lost
        logger.warning("could not keep %s %s in %s (%s): it is not kept", kind, ident, folder, exc)
        return False
    return True


def read_value(folder, kind: str, ident: str, want_packing: bool = False) -> dict | None:
    """The value kept for (``kind``, ``ident``) in ``folder``: {"row", "packing", "meta"} (``packing`` a
    Packing or None), or None when none is kept, when it cannot be read or is another value's, or when
    ``want_packing`` and it was kept without its packing (then it must be computed again)."""
    if folder is None:
        return None
    text_path, npz_path = _paths(folder, kind, ident)
    if not os.path.exists(text_path):
        return None
    try:
        with open(text_path, encoding="utf-8") as fh:
            data = json.load(fh)
        meta, row = data["meta"], data["row"]
        if meta.get("format") != FORMAT or meta.get("kind") != kind or meta.get("id") != ident:
            logger.warning(
                "%s holds another value (%s %s); ignored", text_path, meta.get("kind"), meta.get("id")
            )
            return None
        if want_packing and not meta.get("packing"):
            return None
        packing = None
        if meta.get("packing"):
            packing = Packing.from_npz(npz_path)
        if row.get("status") is not None:
            row["status"] = RunStatus(row["status"])
    except Exception as exc:  # noqa: BLE001 - unreadable: the value is computed again
        logger.warning("kept %s %s unreadable (%s); computing it again", kind, ident, exc)
        return None
    return {"row": row, "packing": packing, "meta": meta}


def read_back(folder, kind: str, ident: str, want_packing: bool, worker) -> dict | None:
    """The value kept for (``kind``, ``ident``) shaped as its task returns it ("prep": {"prep_id", "row",
    "packing"}; "run": {"task_id", "row", "final"}, ``final`` only with ``want_packing``), its row marked
    ``read_back`` = {"worker": ``worker`` (the reader; None: the client), "written_by", "at"}; None when
    :func:`read_value` finds none."""
    value = read_value(folder, kind, ident, want_packing=want_packing)
    if value is None:
        return None
    logger.info("%s %s read back from %s: not computed again", kind, ident, folder)
    row = value["row"]
    row["read_back"] = {"worker": worker, "written_by": value["meta"].get("worker"), "at": time.time()}
    if kind == "prep":
        return {"prep_id": ident, "row": row, "packing": value["packing"]}
    return {"task_id": ident, "row": row, "final": value["packing"] if want_packing else None}


def remove_value(folder, kind: str, ident: str) -> None:
    """Delete the files of a kept value (the JSON first: never a value without its packing)."""
    if folder is None:
        return
    for path in _paths(folder, kind, ident):
        with contextlib.suppress(FileNotFoundError):
            os.remove(path)


def remove_stored_values(folder, preps, runs, prune: bool = False) -> int:
    """Delete the kept values whose rows are stored (``preps``: stored prep_ids, ``runs``: task_ids with a
    row), and with ``prune`` the folder when it is left empty. Returns the number of files deleted."""
    if folder is None or not os.path.isdir(folder):
        return 0
    done = {"prep": set(preps), "run": set(runs)}
    n = 0
    for name in os.listdir(folder):
        stem, dot, ext = name.rpartition(".")
        kind, _, ident = stem.partition("-")
        if dot and ext in ("json", "npz") and ident in done.get(kind, ()):
            with contextlib.suppress(FileNotFoundError):
                os.remove(os.path.join(folder, name))
                n += 1
    if prune:
        with contextlib.suppress(OSError):
            os.rmdir(folder)  # only when empty: the values of unfinished runs stay for the next sweep
    return n
