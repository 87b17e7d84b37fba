"""The execution of a sweep on a Dask client: submit what the plan leaves, store each result as it arrives.

:class:`Execution` is the client's loop (local processes, or any Dask scheduler: :mod:`.cluster`, Slurm via
:mod:`.slurm`): it submits a task per preparation and per run (the runs depend on their preparation's
future), an incremental path one step at a time, or bundles (:mod:`.bundled`); it gathers finished tasks in
batches, writes their packings and commits their rows (one transaction a batch, preparations first), submits
again a task Dask lost (up to ``retries`` times, then records it as failed) or one handed back near its
worker's deadline (:mod:`.walltime`), and counts and reports progress (:class:`.progress.Tally`).
"""

from __future__ import annotations

import logging
import os
import shutil
import time
import traceback
import uuid
from collections import defaultdict
from dataclasses import dataclass
from typing import Any

from .._version import __version__
from ..status import RunStatus
from . import layout
from .bundled import bundle_done, bundle_lost, submit_bundle
from .kept import remove_value
from .plan import SweepPlan
from .progress import Tally
from .rows import failed, failed_run, path_row, prep_identity, run_identity, step_identity
from .tasks import prepare_task, run_task, step_task, stored_prep
from .walltime import resubmit_handed_back, resumed_events, step_ident

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class Options:
    """How a sweep executes, as :func:`.runner.run_sweep` takes it.

    retries : submissions again of a task Dask gave up on; retry_failed : run again the runs stored as
    failed; progress : callable(SweepProgress) or None; poll_interval : seconds between looks for finished
    tasks; ckpt : the checkpoint settings ({"out", "every", "margin"}) or None; bundle_seconds : the bundles'
    target in core-seconds, or None; batch : preparations per batched task, or None (the serial backend);
    device : the batched backend's device; kept : the folder of the batched tasks' kept values, or None.
    """

    retries: int = 2
    retry_failed: bool = False
    progress: Any = None
    poll_interval: float = 0.02
    ckpt: dict | None = None
    bundle_seconds: float | None = None
    batch: int | None = None
    device: str | None = None
    kept: str | None = None


class Execution:
    """The client's loop of one sweep (internal to :func:`.runner.run_sweep`).

    Parameters
    ----------
    store : the open :class:`.store.Store`; out : the results directory; session : this sweep's session.
    spec : the SweepSpec; points : its statepoints; finished : {task_id: status} stored when it began;
    todo : the statepoints to run (:func:`.plan.remaining`); options : :class:`Options`.
    """

    def __init__(self, store, out, session, spec, points, finished, todo, options: Options):
        self.store, self.out, self.session = store, out, session
        self.batch, self.device = options.batch, options.device
        self.kept = options.kept  # the folder of the batched tasks' kept values (:mod:`.kept`), or None
        self.read_back = 0
        self.spec = spec
        self.ckpt = options.ckpt
        self.bundle_seconds = options.bundle_seconds
        self.handed_back = 0
        self.n_bundles = 0
        self.bundle_future: dict[str, Any] = {}  # bundle id -> its live future
        self.bundle_groups: dict[str, tuple[list, int]] = {}  # bundle id -> its groups, and its attempt
        self.keep = spec.keep_packings
        self.todo = todo
        self.retries, self.retry_failed = int(options.retries), options.retry_failed
        self.poll = options.poll_interval
        self.token = uuid.uuid4().hex[:8]  # keeps this sweep's task keys apart on a shared scheduler
        self.tally = Tally(points, finished, todo, options.progress)
        self.n_submitted = 0
        self.n_keys = 0
        # preparations this sweep computed, each counted once (a task submitted again, or a batched one whose
        # preparation was read back from the value an earlier try kept, computed it no more than once)
        self.prep_ids_run: set[str] = set()
        self.preps_reused = 0
        self.current: dict[str, Any] = {}  # task_id -> its live run future
        self.nthreads = 1

    # ----------------------------------------------------------------- submission
    def execute(self, client) -> None:
        """Run the plan's tasks on ``client`` (a ``distributed.Client``) until every run has a row."""
        from distributed import as_completed  # distributed is loaded only by a sweep that runs

        self.client = client
        self.nthreads = max(1, sum(client.nthreads().values()))
        self.kind: dict[str, tuple[str, str]] = {}  # future key -> ("prep", prep_id) or ("run", task_id)
        self.prep_future: dict[str, Any] = {}  # prep_id -> the future its runs depend on
        self.prep_attempts: defaultdict[str, int] = defaultdict(int)
        self.run_attempts: defaultdict[str, int] = defaultdict(int)
        self.deferred: list[Any] = []  # erred run futures whose preparation's fate is not known yet
        self.ac = as_completed()
        self.plan = plan = SweepPlan(self.store, self.out, self.todo, self.retry_failed)
        self.point, self.attempts, self.paths = plan.point, plan.attempts, plan.paths
        self.stored = plan.stored  # prep_id -> payload of a preparation read back from the store
        self.preps_reused += len(plan.stored)
        bundles: list = []
        if self.batch:
            bundles = plan.batches(self.batch)
        elif self.bundle_seconds:
            bundles = plan.bundles(self.spec, self.bundle_seconds)
        bundled = {g.prep_id for b in bundles for g in b}
        for pid in plan.first:
            if pid not in bundled:
                self._submit_prep(pid)
        self.store.mark_submitted([p.task_id for p in self.todo])
        for p in self.todo:
            if p.prep_id not in bundled:
                self.submit_run(p)
        for b in bundles:
            submit_bundle(self, [plan.group(g.prep_id) for g in b])
        self._loop()

    def key(self, kind, ident) -> str:
        """A task key of this sweep, unique on a shared scheduler."""
        self.n_keys += 1
        return f"{kind}-{ident}-{self.token}-{self.n_keys}"

    def _submit_prep(self, pid) -> None:
        """Submit the preparation ``pid``: read back from the store if it is there, else computed."""
        if pid in self.stored:
            f = self.client.submit(
                stored_prep, self.stored[pid], key=self.key("prep-stored", pid), pure=False
            )
        else:
            p = self.plan.first[pid]
            f = self.client.submit(
                prepare_task, p.prep_params, p.seed, pid, self.ckpt, key=self.key("prep", pid), pure=False
            )
            self.prep_ids_run.add(pid)
        self.kind[f.key] = ("prep", pid)
        self.prep_future[pid] = f
        self.ac.add(f)

    def resubmit_prep(self, pid) -> None:
        """Submit preparation ``pid`` again, and every run of it not finished yet (on its new future)."""
        self._submit_prep(pid)
        pending = list(self.plan.runs_of[pid])
        self.store.mark_submitted([p.task_id for p in pending])
        for p in pending:
            self.submit_run(p)

    def submit_run(self, p) -> None:
        """Submit the run ``p`` (the next step of an incremental path), after its preparation's future."""
        if p.task_id in self.paths:
            f = self._submit_step(p)
        else:
            f = self._submit_task(run_task, "run", p, after=(self.keep,))
        self.kind[f.key] = ("run", p.task_id)
        self.current[p.task_id] = f
        self.attempts[p.task_id] += 1
        self.n_submitted += 1
        self.ac.add(f)

    def _submit_step(self, p):
        """Submit the next step of the path ``p`` (after its last finished step) and return its future."""
        state = self.paths[p.task_id]
        k = len(state.done) + 1
        return self._submit_task(
            step_task, f"step{k}", p, before=(state.packing,), after=(k, state.grid[k - 1])
        )

    def _submit_task(self, task, kind, p, before=(), after=()):
        """Submit ``task(preparation, *before, params, seed, task_id, *after, ckpt)`` of run ``p`` (after its
        preparation's future) under a key of ``kind``; return its future."""
        prep = self.prep_future[p.prep_id]
        args = (prep, *before, p.params, p.seed, p.task_id, *after, self.ckpt)
        return self.client.submit(task, *args, key=self.key(kind, p.task_id), pure=False)

    # ----------------------------------------------------------------- results
    def _step_done(self, p, value, steps, runs, after) -> None:
        """Take in a finished step of path ``p``: its row to ``steps``, then either the next step (to
        ``after``, submitted once the rows are committed) or the path's run row to ``runs``."""
        state = self.paths[p.task_id]
        if value["run"] is not None:  # no step: the preparation failed or never reached MS
            runs.append(self.run_row(p, {"row": value["run"], "final": None}))
            return
        row = dict(value["row"])
        k, final = value["k"], value["final"]
        if final is not None:
            rel = layout.step_file(p.task_id, k)
            os.makedirs(os.path.dirname(os.path.join(self.out, rel)), exist_ok=True)
            final.to_npz(os.path.join(self.out, rel))  # atomic; the row naming it is committed after
            if self.keep:
                row["packing_file"] = rel
        old = layout.step_file(p.task_id, k - 1) if k > 1 and not self.keep else None
        steps.append(step_identity(row, p.task_id, k, state.grid[k - 1], self.session))
        status = RunStatus(row["status"])
        if status is RunStatus.MS and k < len(state.grid):
            state.done.append(row)
            state.packing = final
            after.append((p, old))
            return
        last = {"row": path_row(state.done, row, value), "final": final if self.keep else None}
        runs.append(self.run_row(p, last))
        after.append((None, None if self.keep else os.path.join(self.out, layout.STEP_DIR, p.task_id)))

    def _loop(self) -> None:
        while self.current:
            batch = self.ac.next_batch(block=False)
            if batch or self.deferred:
                self._handle(batch)
                self.report()
            if not batch:
                self.report(throttle=1.0)
                time.sleep(self.poll)

    def _gather(self, futures) -> list:
        try:
            return self.client.gather(futures)
        except Exception:  # noqa: BLE001 - one of them was lost meanwhile: take them one by one
            values = []
            for f in futures:
                try:
                    values.append(f.result())
                except Exception:  # noqa: BLE001 - handled as an erred future below
                    values.append(None)
            return values

    def _handle(self, batch) -> None:
        live = [f for f in batch if f.key in self.kind]
        ok = [f for f in live if f.status == "finished"]
        values = self._gather(ok) if ok else []
        bad = [f for f in live if f.status != "finished"] + self.deferred
        bad += [f for f, v in zip(ok, values) if v is None]
        self.deferred = []
        preps: list[dict] = []
        runs: list[dict] = []
        steps: list[dict] = []
        after: list[tuple] = []
        events: list[dict] = []
        # preparations first, so that a run's preparation is stored no later than the run
        for f, value in sorted(zip(ok, values), key=lambda fv: self.kind[fv[0].key][0] != "prep"):
            if value is None:
                continue
            kind, ident = self.kind.pop(f.key)
            if kind == "bundle":
                if self.bundle_future.get(ident) is f:
                    bundle_done(self, ident, f, value, preps, runs, events)
            elif value.get("handed_back"):
                resubmit_handed_back(self, f, kind, ident, value["handed_back"], events)
            elif kind == "prep":
                if self.prep_future.get(ident) is f and ident not in self.stored:
                    preps.append(self.prep_row(ident, value))
            elif self.current.get(ident) is f:
                if ident in self.paths:
                    self._step_done(self.point[ident], value, steps, runs, after)
                else:
                    runs.append(self.run_row(self.point[ident], value))
        for f in bad:
            if f.key in self.kind:
                self._on_error(f, preps, runs)
        events += resumed_events(self, preps, runs, steps)
        if preps or runs or steps or events:
            self.store.record(preps=preps, results=runs, increments=steps, events=events)
        self._drop_saved(preps, runs, steps)
        for p, stale in after:  # the rows are committed: drop files no longer needed, go on with the paths
            if stale is not None:
                remove(os.path.join(self.out, stale) if p is not None else stale)
            if p is not None:
                f = self._submit_step(p)
                self.kind[f.key] = ("run", p.task_id)
                self.current[p.task_id] = f
                self.ac.add(f)
        for row in runs:
            self._finished(row)

    def _drop_saved(self, preps, runs, steps) -> None:
        """The rows are committed: their checkpoints, and the values batched tasks kept, are not needed."""
        if self.ckpt is not None:
            for row in preps:
                remove(layout.checkpoint_file(self.out, "prep", row["prep_id"]))
            for row in runs:
                remove(layout.checkpoint_file(self.out, "run", row["task_id"]))
            for row in steps:
                remove(layout.checkpoint_file(self.out, "step", step_ident(row["task_id"], row["k"])))
        if self.kept is not None:
            for row in preps:
                remove_value(self.kept, "prep", row["prep_id"])
            for row in runs:
                remove_value(self.kept, "run", row["task_id"])

    def prep_row(self, pid, value) -> dict:
        """The stored row of preparation ``pid`` from its task's value; its packing written first."""
        row = dict(value["row"])
        packing = value["packing"]
        if packing is not None:
            rel = layout.prep_file(pid)
            packing.to_npz(os.path.join(self.out, rel))  # atomic; committed below, after the file is in place
            row["packing_file"] = rel
        return prep_identity(self.plan.first[pid], row, self.session)

    def run_row(self, p, value) -> dict:
        """The stored row of run ``p`` from its task's value; its final packing (when kept) written first."""
        row = dict(value["row"])
        if value.get("final") is not None:
            rel = layout.final_file(p.task_id)
            value["final"].to_npz(os.path.join(self.out, rel))
            row["packing_file"] = rel
        return run_identity(p.task_id, row, self.session, self.attempts[p.task_id])

    def _on_error(self, f, preps, runs) -> None:
        kind, ident = self.kind[f.key]
        if kind == "bundle":
            self.kind.pop(f.key)
            message, tb = future_error(f)
            bundle_lost(self, ident, f, message, tb, preps, runs)
            return
        if kind == "run":
            if ident not in self.current or self.current[ident] is not f:  # superseded by a resubmission
                self.kind.pop(f.key)
                return
            dep = self.prep_future[self.point[ident].prep_id]
            if dep.status == "error":  # the preparation's own handler resubmits or fails this run
                self.kind.pop(f.key)
                return
            if dep.status != "finished":  # not known yet whether the preparation failed: look again later
                self.deferred.append(f)
                return
        self.kind.pop(f.key)
        message, tb = future_error(f)
        if kind == "prep":
            pid = ident
            if self.prep_future.get(pid) is not f:
                return
            self.prep_attempts[pid] += 1
            pending = list(self.plan.runs_of[pid])
            if self.prep_attempts[pid] <= self.retries:
                logger.warning("preparation %s lost (%s); submitting it again", pid, message)
                self.resubmit_prep(pid)
                return
            if pid not in self.stored:
                row = failed(message, tb, version=__version__)
                preps.append(prep_identity(self.plan.first[pid], row, self.session))
            for p in pending:
                runs.append(self._failed_row(p, f"preparation failed: {message}", tb))
            return
        p = self.point[ident]
        self.run_attempts[p.task_id] += 1
        if self.run_attempts[p.task_id] <= self.retries:
            logger.warning("run %s lost (%s); submitting it again", p.task_id, message)
            self.store.mark_submitted([p.task_id])
            self.submit_run(p)
        else:
            runs.append(self._failed_row(p, message, tb))

    def _failed_row(self, p, message, tb) -> dict:
        return failed_run(p.task_id, message, tb, self.session, self.attempts[p.task_id])

    def _finished(self, row) -> None:
        task_id = row["task_id"]
        self.current.pop(task_id, None)
        p = self.point[task_id]
        self.tally.count(row["status"])
        rest = self.plan.runs_of[p.prep_id]
        rest[:] = [q for q in rest if q.task_id != task_id]
        if not rest:  # nothing depends on this preparation any more: let Dask release it
            self.prep_future.pop(p.prep_id, None)

    def report(self, finished: bool = False, throttle: float = 0.2) -> None:
        """Report the progress (:meth:`.progress.Tally.report`) with the runs being computed now."""
        self.tally.report(min(len(self.current), self.nthreads), finished=finished, throttle=throttle)


def remove(path) -> None:
    """Delete a file or a directory tree if it is there."""
    if os.path.isdir(path):
        shutil.rmtree(path, ignore_errors=True)
    elif os.path.exists(path):
        os.remove(path)


def future_error(f) -> tuple:
    """(message, traceback text) of an erred or cancelled future."""
    try:
        exc = f.exception()
        tb = f.traceback()
    except Exception as err:  # noqa: BLE001 - a cancelled future raises on asking
        return f"{type(err).__name__}: {err}", ""
    text = "".join(traceback.format_exception(type(exc), exc, tb)) if exc is not None else ""
    return f"{type(exc).__name__}: {exc}", text
