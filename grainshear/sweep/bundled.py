"""Bundled execution: several preparations and their runs handed to a worker as one task.

The client's side of :mod:`.bundles` (the serial backend's bundles of short runs, ``bundle_seconds``) and of
the batched backend (a point's preparations with all their runs, :mod:`.batched_tasks`): submitting a bundle,
taking in its rows, submitting again what it handed back near its worker's deadline, and a bundle whose
worker died: submitted again up to ``retries`` times, then what its tries kept (:mod:`.kept`) is stored and
the rest recorded as failed.
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING

from .._version import __version__
from .batched_tasks import batched_task
from .kept import read_back
from .rows import failed, failed_run, prep_identity
from .tasks import bundle_task
from .walltime import checkpoint_event

if TYPE_CHECKING:
    from .execute import Execution

logger = logging.getLogger(__name__)


def submit_bundle(ex: Execution, groups, attempt: int = 0) -> None:
    bid = str(ex.n_bundles)
    ex.n_bundles += 1
    if ex.batch:
        f = ex.client.submit(
            batched_task,
            groups,
            ex.keep,
            None,
            ex.device,
            ex.kept,
            key=ex.key("bundle", bid),
            pure=False,
        )
    else:
        f = ex.client.submit(bundle_task, groups, ex.keep, ex.ckpt, key=ex.key("bundle", bid), pure=False)
    ex.kind[f.key] = ("bundle", bid)
    ex.bundle_future[bid] = f
    ex.bundle_groups[bid] = (groups, attempt)
    for g in groups:
        if g["stored"] is None:
            ex.prep_ids_run.add(g["prep_id"])
        for _params, _seed, tid in g["runs"]:
            ex.current[tid] = f
            ex.attempts[tid] += 1
            ex.n_submitted += 1
    ex.ac.add(f)


def bundle_done(ex: Execution, bid, f, value, preps, runs, events) -> None:
    """Take in a finished bundle: its preparations' and runs' rows; submit again what it handed back."""
    ex.bundle_future.pop(bid, None)
    ex.bundle_groups.pop(bid, None)
    for pv in value["preps"]:
        if pv["prep_id"] not in ex.stored:
            preps.append(ex.prep_row(pv["prep_id"], pv))
    for rv in value["runs"]:
        if ex.current.get(rv["task_id"]) is f:
            runs.append(ex.run_row(ex.point[rv["task_id"]], rv))
    rest = value["rest"]
    if rest:
        info = value["handed_back"] or {}
        first = rest[0]
        ident, kind = (
            (first["prep_id"], "prep") if info.get("stage") == "prepare" else (first["runs"][0][2], "run")
        )
        events.append(checkpoint_event(ident, kind, "handed_back", info, ex.session))
        ex.handed_back += 1
        ex.store.mark_submitted([tid for g in rest for _p, _s, tid in g["runs"]])
        submit_bundle(ex, rest)


def bundle_lost(ex: Execution, bid, f, message, tb, preps, runs) -> None:
    """A bundle whose worker died: submitted again up to ``retries`` times, then its runs failed."""
    if ex.bundle_future.get(bid) is not f:
        return
    groups, attempt = ex.bundle_groups.pop(bid)
    del ex.bundle_future[bid]
    if attempt < ex.retries:
        logger.warning("bundle %s lost (%s); submitting it again", bid, message)
        ex.store.mark_submitted([tid for g in groups for _p, _s, tid in g["runs"]])
        submit_bundle(ex, groups, attempt + 1)
        return
    for g in groups:  # what its tries kept as it finished is stored, the rest recorded as failed
        if g["stored"] is None and g["prep_id"] not in ex.stored:
            value = kept_value(ex, "prep", g["prep_id"])
            if value is not None:
                preps.append(ex.prep_row(g["prep_id"], value))
            else:
                row = failed(message, tb, version=__version__)
                preps.append(prep_identity(ex.plan.first[g["prep_id"]], row, ex.session))
        for _params, _seed, tid in g["runs"]:
            value = kept_value(ex, "run", tid)
            if value is not None:
                runs.append(ex.run_row(ex.point[tid], value))
            else:
                runs.append(failed_run(tid, message, tb, ex.session, ex.attempts[tid]))


def kept_value(ex: Execution, kind, ident):
    """The value a lost batched task kept for a preparation or run (:func:`.kept.read_back`, read by the
    client: ``worker`` None); None when none was kept."""
    if ex.kept is None:
        return None
    return read_back(ex.kept, kind, ident, kind == "run" and ex.keep, None)
