"""Run a study on Dask: hand out the preparations and runs not yet done, and store each result as it arrives.

The client is the only writer: workers return rows and packings (:mod:`.tasks`), and the client writes the npz
files (moved into place) and then commits the rows, one transaction per batch. A re-run skips what the store
holds, reuses stored preparations, and runs only the rest. A worker that dies mid-task has its tasks
rescheduled by Dask; a task Dask gives up on (``KilledWorker``) is submitted again up to ``retries`` times,
then recorded as failed.

An incremental path (``protocol = "incremental"``) is run one step per task: the client commits each step's
row (and its end state, the next step's start) as it arrives and then submits the next step, so a killed
sweep loses no finished step and its re-run continues each path from its last stored step.
"""

from __future__ import annotations

import logging
import os
import socket
import time
import traceback
import uuid
from collections import defaultdict
from dataclasses import dataclass
from typing import Any

from .._version import __version__
from ..status import RunStatus
from . import identity, layout
from .cluster import connected
from .lock import DirLock
from .progress import SweepProgress
from .spec import Statepoint, SweepSpec
from .store import Store, from_json, to_json
from .tasks import prepare_task, run_task, step_ident, step_task, stored_prep

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class SweepSummary:
    """What one sweep did.

    Attributes
    ----------
    out : str, the results directory; session : int, this sweep's row in ``sessions``.
    total : runs the study names; skipped : already finished before this sweep; executed : runs this sweep
    finished (ms, censored, prepare_cap or failed); done (every finished run but the failed ones), censored
    (of those, the ones cut off at a cap of the driven stage), prepare_cap (of those, the ones whose
    preparation never reached MS: no observation, counted apart from the censored), failed : totals over the
    study after this sweep (:mod:`grainshear.status`).
    preps_run : preparations this sweep's tasks computed (once each, however often a task was submitted;
    not those read back from a kept value, which ``read_back`` counts); preps_reused : stored ones its runs
    started from.
    wall_seconds : float; scheduler : str, the scheduler's address (empty when nothing had to run).
    bundles : tasks that each ran several preparations and their runs (``bundle_seconds``, and every task of
    the batched backend); handed_back : tasks handed back near their worker's deadline and submitted again
    (with checkpoints); read_back : preparations and runs of batched tasks read back from the values kept as
    they finished (:mod:`.kept`: an earlier try of their task was lost) rather than computed again.
    """

    out: str
    session: int
    total: int
    skipped: int
    executed: int
    done: int
    censored: int
    prepare_cap: int
    failed: int
    preps_run: int
    preps_reused: int
    wall_seconds: float
    scheduler: str
    bundles: int = 0
    handed_back: int = 0
    read_back: int = 0


def _check_identity(out, spec) -> None:
    """Refuse (SweepSpecError, nothing written) a study whose runs belong to another study than ``out``'s."""
    db = layout.db_path(os.fspath(out))
    if os.path.isfile(db):
        with Store.open_readonly(db) as store:
            identity.check_store(store, spec, where=os.path.basename(os.path.normpath(os.fspath(out))))


def run_sweep(
    spec,
    out,
    *,
    workers: int | None = None,
    scheduler=None,
    retries: int = 2,
    retry_failed: bool = False,
    dashboard: bool = False,
    progress=None,
    poll_interval: float = 0.02,
    checkpoint_every: float | None = None,
    handback_margin: float = 30.0,
    bundle_seconds: float | None = None,
    backend: str = "serial",
    batch_size: int | None = None,
    device: str | None = None,
) -> SweepSummary:
    """Run every run of ``spec`` that ``out`` does not hold yet; store each result as it arrives.

    Parameters
    ----------
    spec : SweepSpec, or the path of a study TOML file.
    out : str or path-like, the results directory (created; see :mod:`.layout`).
    workers : int or None, worker processes of the embedded LocalCluster (default: one per core).
    scheduler : None (embedded LocalCluster), the address of a running Dask scheduler
        (e.g. ``"tcp://10.0.0.1:8786"``, one started by dask-jobqueue), or a ``distributed.Client``.
    retries : int >= 0, submissions again of a task Dask gave up on (its worker died repeatedly).
    retry_failed : bool, run again the runs recorded as failed (by default they count as finished).
    dashboard : bool, serve the embedded cluster's dashboard on 127.0.0.1:8787.
    progress : callable(SweepProgress) or None, called after each batch of results and about once a second.
    poll_interval : float, seconds between looks for finished tasks.
    checkpoint_every : float > 0 or None, seconds of a running preparation or run between its checkpoints
        (:mod:`grainshear.protocols.checkpoint`), written by the workers under ``out/checkpoints`` (on a
        cluster ``out`` must then be on a file system the workers share); a task started again after its
        worker died continues from its checkpoint, bit for bit. None: no checkpoints.
    handback_margin : float >= 0, with checkpoints: seconds before a worker's deadline (its Dask
        ``lifetime``, or ``GRAINSHEAR_DEADLINE``) at which a task saves and is handed back, to be continued
        on another worker.
    bundle_seconds : float > 0 or None, bundle the preparations whose predicted cost with their runs (the
        engine's cost model) is below this many core-seconds into tasks of about this size (:mod:`.bundles`),
        so that a study of many short runs is few scheduler tasks; rows are stored per run as without.
        None: one task per preparation and per run.
    backend : "serial" (the numba engine, a task per run) or "batched" (:mod:`grainshear.engine.batched`:
        the runs of a point are driven together, one task per ``batch_size`` preparations of a point with all
        their runs; a GPU when the worker has one). The batched backend refuses settings it does not run
        (ParameterError, nothing written) and ``checkpoint_every``/``bundle_seconds``. Its tasks always keep
        each preparation and run as it finishes, under ``out/checkpoints/batched`` (:mod:`.kept`; on a
        cluster, where the workers see ``out``), until the client has stored its row: a task run again after
        its worker died, or by a re-run of a killed sweep, reads those back and computes only the rest.
    batch_size : int >= 1 or None, with ``backend="batched"``: preparations per task (default 1024); a
        killed task loses only its preparations and runs not finished (see ``backend``).
    device : with ``backend="batched"``: the Warp device of the workers ("cpu", "cuda:0"; default: a GPU
        when there is one).

    Returns
    -------
    SweepSummary.

    Raises
    ------
    SweepSpecError : a malformed study file (nothing is written).
    SweepLockedError : another sweep holds ``out``'s lock.
    """
    if not isinstance(spec, SweepSpec):
        spec = SweepSpec.from_toml(spec)
    if workers is not None and (isinstance(workers, bool) or int(workers) < 1):
        raise ValueError(f"workers must be an integer >= 1 (got {workers!r})")
    if int(retries) < 0:
        raise ValueError(f"retries must be an integer >= 0 (got {retries!r})")
    if checkpoint_every is not None and not float(checkpoint_every) > 0:
        raise ValueError(
            f"checkpoint_every must be a number of seconds > 0, or None (got {checkpoint_every!r})"
        )
    if bundle_seconds is not None and not float(bundle_seconds) > 0:
        raise ValueError(f"bundle_seconds must be a number of seconds > 0, or None (got {bundle_seconds!r})")
    if not float(handback_margin) >= 0:
        raise ValueError(f"handback_margin must be a number of seconds >= 0 (got {handback_margin!r})")
    points = spec.statepoints()
    _check_identity(out, spec)
    batch = _check_backend(backend, batch_size, points, checkpoint_every, bundle_seconds)
    out = os.fspath(out)
    ckpt = None
    if checkpoint_every is not None:
        ckpt = {
            "out": os.path.abspath(out),
            "every": float(checkpoint_every),
            "margin": float(handback_margin),
        }
    os.makedirs(out, exist_ok=True)
    kept = layout.kept_dir(out) if batch else None
    t0 = time.perf_counter()
    with DirLock(layout.lock_path(out)):
        store = Store.open(layout.db_path(out))
        session = run = None
        try:
            layout.make_dirs(out)
            if kept is not None:  # made here, by the client: a worker keeps values only where it sees it
                os.makedirs(kept, exist_ok=True)
            for path in layout.remove_partial_files(out):
                logger.info("removed the partial file %s left by an interrupted sweep", path)
            session = store.begin_session(
                pid=os.getpid(),
                host=socket.gethostname(),
                version=__version__,
                study_hash=spec.study_hash,
                n_tasks=len(points),
            )
            store.add_study(spec, session)
            finished = store.finished()
            if kept is not None:  # a value is kept only until its row is stored (a sweep killed in between)
                from .kept import remove_stored_values

                remove_stored_values(kept, store.preps(), finished)
            skip = {t for t, s in finished.items() if s != RunStatus.FAILED or not retry_failed}
            todo = [p for p in points if p.task_id not in skip]
            run = _Sweep(
                store,
                out,
                session,
                spec,
                points,
                finished,
                todo,
                retries,
                retry_failed,
                progress,
                poll_interval,
                ckpt,
                bundle_seconds,
                batch,
                device,
                kept,
            )
            store.update_session(session, n_skipped=len(points) - len(todo))
            address = ""
            if todo:
                logger.info("%d of %d runs to do in %s", len(todo), len(points), out)
                with connected(workers, scheduler, dashboard) as client:
                    address = client.scheduler.address
                    store.update_session(
                        session, scheduler=address, n_threads=sum(client.nthreads().values())
                    )
                    run.execute(client)
            if ckpt is not None:
                _remove_finished_checkpoints(out, store)
            if kept is not None:  # the values whose rows are stored (a copy a lost task's rerun left behind)
                from .kept import remove_stored_values

                remove_stored_values(kept, store.preps(), store.finished(), prune=True)
            run.report(finished=True)
            store.update_session(
                session,
                ended_at=time.time(),
                outcome="complete",
                n_submitted=run.n_submitted,
                n_prep_submitted=len(run.prep_ids_run),
            )
        except BaseException as exc:
            if session is not None:
                outcome = "interrupted" if isinstance(exc, KeyboardInterrupt) else f"error: {exc!r}"[:500]
                store.update_session(
                    session,
                    ended_at=time.time(),
                    outcome=outcome,
                    n_submitted=run.n_submitted if run is not None else 0,
                )
            raise
        finally:
            store.close()
    return SweepSummary(
        out=out,
        session=session,
        total=len(points),
        skipped=len(points) - len(todo),
        executed=run.executed,
        done=run.done,
        censored=run.censored,
        prepare_cap=run.prepare_cap,
        failed=run.failed,
        preps_run=len(run.prep_ids_run),
        preps_reused=run.preps_reused,
        wall_seconds=time.perf_counter() - t0,
        scheduler=address,
        bundles=run.n_bundles,
        handed_back=run.handed_back,
        read_back=run.read_back,
    )


def _check_backend(backend, batch_size, points, checkpoint_every, bundle_seconds) -> int | None:
    """The preparations per batched task (None: the serial backend); ParameterError on what the batched
    backend does not run, before anything is written."""
    from ..errors import ParameterError

    if backend not in ("serial", "batched"):
        raise ParameterError(f"backend must be 'serial' or 'batched' (got {backend!r})")
    if backend == "serial":
        if batch_size is not None:
            raise ParameterError("batch_size goes with backend='batched'")
        return None
    if batch_size is not None and (isinstance(batch_size, bool) or int(batch_size) < 1):
        raise ParameterError(f"batch_size must be an integer >= 1 (got {batch_size!r})")
    if checkpoint_every is not None:
        raise ParameterError("checkpoint_every is not supported with backend='batched' (allowed: None)")
    if bundle_seconds is not None:
        raise ParameterError("bundle_seconds is not supported with backend='batched' (allowed: None)")
    from ..protocols.batched import check_batched
    from .tasks import _build_params

    seen = set()
    for p in points:
        key = tuple(
            str(p.params.get(name)) for name in ("geometry", "floor", "finish", "protocol", "friction")
        )
        if key not in seen:
            seen.add(key)
            check_batched(_build_params(p.params))
    return int(batch_size or 1024)


class _Sweep:
    """The client's loop of one sweep (internal to :func:`run_sweep`)."""

    def __init__(
        self,
        store,
        out,
        session,
        spec,
        points,
        finished,
        todo,
        retries,
        retry_failed,
        progress,
        poll_interval,
        ckpt=None,
        bundle_seconds=None,
        batch=None,
        device=None,
        kept=None,
    ):
        self.store, self.out, self.session = store, out, session
        self.batch, self.device = batch, device
        self.kept = kept  # the folder of the batched tasks' kept values (:mod:`.kept`), or None
        self.read_back = 0
        self.spec = spec
        self.ckpt = ckpt
        self.bundle_seconds = bundle_seconds
        self.handed_back = 0
        self.n_bundles = 0
        self.bundle_future: dict[str, Any] = {}  # bundle id -> its live future
        self.bundle_groups: dict[
            str, tuple[list, int]
        ] = {}  # bundle id -> its groups (as bundle_task takes them)
        self.keep = spec.keep_packings
        self.todo = todo
        self.retries, self.retry_failed = int(retries), retry_failed
        self.progress, self.poll = progress, poll_interval
        self.token = uuid.uuid4().hex[:8]  # keeps this sweep's task keys apart on a shared scheduler
        todo_ids = {p.task_id for p in todo}
        mine = [finished[p.task_id] for p in points if p.task_id in finished and p.task_id not in todo_ids]
        self.total = len(points)
        self.skipped = len(mine)
        self.done = sum(s != RunStatus.FAILED for s in mine)
        self.censored = sum(RunStatus(s).censored for s in mine)
        self.prepare_cap = sum(s == RunStatus.PREPARE_CAP for s in mine)
        self.failed = sum(s == RunStatus.FAILED for s in mine)
        self.executed = 0
        self.n_submitted = 0
        self.n_keys = 0
        # preparations this sweep computed, each counted once (a task submitted again, or a batched one whose
        # preparation was read back from the value an earlier try kept, computed it no more than once)
        self.prep_ids_run: set[str] = set()
        self.preps_reused = 0
        self.current: dict[str, Any] = {}  # task_id -> its live run future
        self.t_start = time.perf_counter()
        self.t_report = 0.0
        self.nthreads = 1

    # ----------------------------------------------------------------- submission
    def execute(self, client) -> None:
        from distributed import as_completed

        self.client = client
        self.nthreads = max(1, sum(client.nthreads().values()))
        self.kind: dict[str, tuple[str, str]] = {}  # future key -> ("prep", prep_id) or ("run", task_id)
        self.point = {p.task_id: p for p in self.todo}
        self.prep_future: dict[str, Any] = {}  # prep_id -> the future its runs depend on
        self.stored = {}  # prep_id -> payload of a preparation read back from the store
        self.prep_attempts: defaultdict[str, int] = defaultdict(int)
        self.run_attempts: defaultdict[str, int] = defaultdict(int)
        self.first: dict[str, Statepoint] = {}  # prep_id -> one of its statepoints (for its identity columns)
        self.runs_of = defaultdict(list)  # prep_id -> its runs not finished yet
        self.deferred: list[Any] = []  # erred run futures whose preparation's fate is not known yet
        self.ac = as_completed()
        attempts = dict(self.store.conn.execute("SELECT task_id, attempts FROM tasks").fetchall())
        self.attempts = {p.task_id: attempts.get(p.task_id, 0) for p in self.todo}
        for p in self.todo:
            self.first.setdefault(p.prep_id, p)
            self.runs_of[p.prep_id].append(p)
        self.paths = self._path_states()
        rows = self.store.preps()
        for pid in self.first:
            payload = self._stored_payload(rows.get(pid))
            if payload is not None:
                self.stored[pid] = payload
                self.preps_reused += 1
        bundles: list = []
        if self.batch:
            bundles = self._plan_batches()
        elif self.bundle_seconds:
            bundles = self._plan_bundles()
        bundled = {g.prep_id for b in bundles for g in b}
        for pid in self.first:
            if pid not in bundled:
                self._submit_prep(pid)
        self.store.mark_submitted([p.task_id for p in self.todo])
        for p in self.todo:
            if p.prep_id not in bundled:
                self._submit_run(p)
        for b in bundles:
            self._submit_bundle([self._group(g.prep_id) for g in b])
        self._loop()

    # ----------------------------------------------------------------- bundles
    def _plan_bundles(self) -> list:
        """The bundles of this sweep's preparations (:func:`.bundles.make_bundles`), by the cost model."""
        from ..engine.cost import task_seconds
        from .bundles import Group, make_bundles

        todo = [p for p in self.todo if p.task_id not in self.paths]  # incremental paths: a task per step
        try:
            prep_s, run_s = task_seconds(self.spec, points=todo)
        except Exception as exc:  # noqa: BLE001 - no prediction: no bundles, the sweep runs as without
            logger.warning("no cost prediction for bundles (%s); one task per run", exc)
            return []
        groups = []
        for pid, runs in self.runs_of.items():
            if any(p.task_id in self.paths for p in runs):
                continue
            sec = (0.0 if pid in self.stored else prep_s[pid][1]) + sum(run_s[p.task_id][1] for p in runs)
            groups.append(Group(pid, tuple(p.task_id for p in runs), sec))
        bundles, _alone = make_bundles(groups, float(self.bundle_seconds))
        return bundles

    def _plan_batches(self) -> list:
        """The batched backend's tasks: a point's preparations (same preparation parameters, all seeds)
        with all their runs, ``batch`` preparations a task, in the study's order."""
        import json

        from .bundles import Group

        by_point: dict[str, list] = defaultdict(list)
        for pid, p in self.first.items():
            by_point[json.dumps(p.prep_params, sort_keys=True, default=str)].append(pid)
        out = []
        for pids in by_point.values():
            for k in range(0, len(pids), self.batch):
                out.append([Group(pid, (), 0.0) for pid in pids[k : k + self.batch]])
        return out

    def _group(self, pid) -> dict:
        p = self.first[pid]
        return {
            "prep_id": pid,
            "prep_params": p.prep_params,
            "seed": p.seed,
            "stored": self.stored.get(pid),
            "runs": [(q.params, q.seed, q.task_id) for q in self.runs_of[pid]],
        }

    def _submit_bundle(self, groups, attempt: int = 0) -> None:
        from .tasks import batched_task, bundle_task

        bid = str(self.n_bundles)
        self.n_bundles += 1
        if self.batch:
            f = self.client.submit(
                batched_task,
                groups,
                self.keep,
                None,
                self.device,
                self.kept,
                key=self._key("bundle", bid),
                pure=False,
            )
        else:
            f = self.client.submit(
                bundle_task, groups, self.keep, self.ckpt, key=self._key("bundle", bid), pure=False
            )
        self.kind[f.key] = ("bundle", bid)
        self.bundle_future[bid] = f
        self.bundle_groups[bid] = (groups, attempt)
        for g in groups:
            if g["stored"] is None:
                self.prep_ids_run.add(g["prep_id"])
            for _params, _seed, tid in g["runs"]:
                self.current[tid] = f
                self.attempts[tid] += 1
                self.n_submitted += 1
        self.ac.add(f)

    def _bundle_done(self, bid, f, value, preps, runs, events) -> None:
        """Take in a finished bundle: its preparations' and runs' rows; submit again what it handed back."""
        self.bundle_future.pop(bid, None)
        self.bundle_groups.pop(bid, None)
        for pv in value["preps"]:
            if pv["prep_id"] not in self.stored:
                preps.append(self._prep_row(pv["prep_id"], pv))
        for rv in value["runs"]:
            if self.current.get(rv["task_id"]) is f:
                runs.append(self._run_row(self.point[rv["task_id"]], rv))
        rest = value["rest"]
        if rest:
            info = value["handed_back"] or {}
            first = rest[0]
            ident, kind = (
                (first["prep_id"], "prep") if info.get("stage") == "prepare" else (first["runs"][0][2], "run")
            )
            events.append(self._event(ident, kind, "handed_back", info))
            self.handed_back += 1
            self.store.mark_submitted([tid for g in rest for _p, _s, tid in g["runs"]])
            self._submit_bundle(rest)

    def _bundle_lost(self, bid, f, message, tb, preps, runs) -> None:
        """A bundle whose worker died: submitted again up to ``retries`` times, then its runs failed."""
        if self.bundle_future.get(bid) is not f:
            return
        groups, attempt = self.bundle_groups.pop(bid)
        del self.bundle_future[bid]
        if attempt < self.retries:
            logger.warning("bundle %s lost (%s); submitting it again", bid, message)
            self.store.mark_submitted([tid for g in groups for _p, _s, tid in g["runs"]])
            self._submit_bundle(groups, attempt + 1)
            return
        for g in groups:  # what its tries kept as it finished is stored, the rest recorded as failed
            if g["stored"] is None and g["prep_id"] not in self.stored:
                value = self._kept_value("prep", g["prep_id"])
                if value is not None:
                    preps.append(self._prep_row(g["prep_id"], value))
                else:
                    row = {"status": RunStatus.FAILED, "converged": False, "error": message, "traceback": tb}
                    preps.append(self._prep_identity(g["prep_id"], {**row, "version": __version__}))
            for _params, _seed, tid in g["runs"]:
                value = self._kept_value("run", tid)
                if value is not None:
                    runs.append(self._run_row(self.point[tid], value))
                else:
                    runs.append(self._failed_row(self.point[tid], message, tb))

    def _kept_value(self, kind, ident):
        """The value a lost batched task kept for a preparation or run (:func:`.kept.read_back`, read by the
        client: ``worker`` None); None when none was kept."""
        if self.kept is None:
            return None
        from .kept import read_back

        return read_back(self.kept, kind, ident, kind == "run" and self.keep, None)

    def _stored_payload(self, row):
        """The stored preparation as a task input, or None when it must be (re)computed."""
        if row is None or (row["status"] == RunStatus.FAILED and self.retry_failed):
            return None
        if row["status"] != RunStatus.FAILED and not row["packing_file"]:
            # merged from a run table, which carries no packings: prepared again (to the same packing)
            return None
        packing = None
        if row["status"] != RunStatus.FAILED:
            from ..model.state import Packing

            try:
                packing = Packing.from_npz(os.path.join(self.out, row["packing_file"]))
            except (OSError, ValueError, KeyError, TypeError) as exc:  # missing or unreadable: prepare again
                logger.warning(
                    "stored preparation %s unreadable (%s); preparing it again", row["prep_id"], exc
                )
                return None
        keep = ("status", "steps", "wall_seconds", "phi", "error", "traceback")
        return {"prep_id": row["prep_id"], "row": {k: row[k] for k in keep}, "packing": packing}

    def _key(self, kind, ident) -> str:
        self.n_keys += 1
        return f"{kind}-{ident}-{self.token}-{self.n_keys}"

    def _submit_prep(self, pid) -> None:
        """Submit the preparation ``pid``: read back from the store if it is there, else computed."""
        if pid in self.stored:
            f = self.client.submit(
                stored_prep, self.stored[pid], key=self._key("prep-stored", pid), pure=False
            )
        else:
            p = self.first[pid]
            f = self.client.submit(
                prepare_task, p.prep_params, p.seed, pid, self.ckpt, key=self._key("prep", pid), pure=False
            )
            self.prep_ids_run.add(pid)
        self.kind[f.key] = ("prep", pid)
        self.prep_future[pid] = f
        self.ac.add(f)

    def _resubmit_prep(self, pid) -> None:
        """Submit preparation ``pid`` again, and every run of it not finished yet (on its new future)."""
        self._submit_prep(pid)
        pending = list(self.runs_of[pid])
        self.store.mark_submitted([p.task_id for p in pending])
        for p in pending:
            self._submit_run(p)

    def _path_states(self) -> dict:
        """{task_id: _Path} of the incremental paths to run, each resumed after its last stored MS step."""
        from ..protocols.incremental import sigma_steps

        paths = {p.task_id: p for p in self.todo if p.params.get("protocol") == "incremental"}
        stored = self.store.increments(paths) if paths else {}
        out = {}
        for tid, p in paths.items():
            state = _Path(sigma_steps(p.params["sigma"], p.params["sigma_step"]))
            done: list[dict] = []
            for r in stored.get(tid, []):
                if r["k"] != len(done) + 1 or r["status"] != RunStatus.MS or len(done) + 1 >= len(state.grid):
                    break
                done.append(r)
            if done:
                from ..model.state import Packing

                try:
                    state.packing = Packing.from_npz(os.path.join(self.out, layout.step_file(tid, len(done))))
                    state.done = done
                except (OSError, ValueError, KeyError, TypeError) as exc:
                    logger.warning(
                        "path %s: stored step %d unreadable (%s); from step 1", tid, len(done), exc
                    )
            out[tid] = state
        return out

    def _submit_run(self, p) -> None:
        if p.task_id in self.paths:
            f = self._submit_step(p)
        else:
            f = self.client.submit(
                run_task,
                self.prep_future[p.prep_id],
                p.params,
                p.seed,
                p.task_id,
                self.keep,
                self.ckpt,
                key=self._key("run", p.task_id),
                pure=False,
            )
        self.kind[f.key] = ("run", p.task_id)
        self.current[p.task_id] = f
        self.attempts[p.task_id] += 1
        self.n_submitted += 1
        self.ac.add(f)

    def _submit_step(self, p):
        """Submit the next step of the path ``p`` (after its last finished step) and return its future."""
        state = self.paths[p.task_id]
        k = len(state.done) + 1
        f = self.client.submit(
            step_task,
            self.prep_future[p.prep_id],
            state.packing,
            p.params,
            p.seed,
            p.task_id,
            k,
            state.grid[k - 1],
            self.ckpt,
            key=self._key(f"step{k}", p.task_id),
            pure=False,
        )
        return f

    def _step_done(self, p, value, steps, runs, after) -> None:
        """Take in a finished step of path ``p``: its row to ``steps``, then either the next step (to
        ``after``, submitted once the rows are committed) or the path's run row to ``runs``."""
        state = self.paths[p.task_id]
        if value["run"] is not None:  # no step: the preparation failed or never reached MS
            runs.append(self._run_row(p, {"row": value["run"], "final": None}))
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
        for name in ("plate_final", "measure"):
            row[name] = to_json(row.get(name))
        row.update(task_id=p.task_id, k=k, sigma=state.grid[k - 1], session=self.session)
        steps.append(row)
        status = RunStatus(row["status"])
        if status is RunStatus.MS and k < len(state.grid):
            state.done.append(row)
            state.packing = final
            after.append((p, old))
            return
        runs.append(
            self._run_row(
                p, {"row": _path_row(state.done, row, value), "final": final if self.keep else None}
            )
        )
        after.append((None, None if self.keep else os.path.join(self.out, layout.STEP_DIR, p.task_id)))

    # ----------------------------------------------------------------- the loop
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
                    self._bundle_done(ident, f, value, preps, runs, events)
            elif value.get("handed_back"):
                self._handed_back(f, kind, ident, value["handed_back"], events)
            elif kind == "prep":
                if self.prep_future.get(ident) is f and ident not in self.stored:
                    preps.append(self._prep_row(ident, value))
            elif self.current.get(ident) is f:
                if ident in self.paths:
                    self._step_done(self.point[ident], value, steps, runs, after)
                else:
                    runs.append(self._run_row(self.point[ident], value))
        for f in bad:
            if f.key in self.kind:
                self._on_error(f, preps, runs)
        events += self._resumed_events(preps, runs, steps)
        if preps or runs or steps or events:
            self.store.record(preps=preps, results=runs, increments=steps, events=events)
        if self.ckpt is not None:  # the rows are safe: their checkpoints are not needed any more
            for row in preps:
                _remove(layout.checkpoint_file(self.out, "prep", row["prep_id"]))
            for row in runs:
                _remove(layout.checkpoint_file(self.out, "run", row["task_id"]))
            for row in steps:
                _remove(layout.checkpoint_file(self.out, "step", step_ident(row["task_id"], row["k"])))
        if self.kept is not None:  # likewise the values that batched tasks kept as they finished
            from .kept import remove_value

            for row in preps:
                remove_value(self.kept, "prep", row["prep_id"])
            for row in runs:
                remove_value(self.kept, "run", row["task_id"])
        for p, stale in after:  # the rows are committed: drop files no longer needed, go on with the paths
            if stale is not None:
                _remove(os.path.join(self.out, stale) if p is not None else stale)
            if p is not None:
                f = self._submit_step(p)
                self.kind[f.key] = ("run", p.task_id)
                self.current[p.task_id] = f
                self.ac.add(f)
        for row in runs:
            self._finished(row)

    def _handed_back(self, f, kind, ident, info, events) -> None:
        """A task saved its checkpoint near its worker's deadline: submit it again (not an attempt lost).

        A run handed back because its preparation was (Dask computed a lost preparation again, and that was
        handed back) gets its preparation submitted again too: read back from the store when it is there.
        """
        if kind == "run" and info.get("stage") == "prepare":
            if self.current.get(ident) is not f:
                return
            kind, ident = "prep", self.point[ident].prep_id
            if ident not in self.stored:
                payload = self._stored_payload(self.store.preps().get(ident))
                if payload is not None:
                    self.stored[ident] = payload
        elif kind == "prep" and self.prep_future.get(ident) is not f:
            return
        if kind == "prep":
            self._resubmit_prep(ident)
        else:
            if self.current.get(ident) is not f:  # superseded (its preparation was handed back)
                return
            self.store.mark_submitted([ident])
            self._submit_run(self.point[ident])
        self.handed_back += 1
        if info.get("k") is not None:  # a step of an incremental path: named as its checkpoint is
            kind, ident = "step", step_ident(ident, info["k"])
        events.append(self._event(ident, kind, "handed_back", info))

    def _event(self, ident, kind, event, info) -> dict:
        """A row of the store's ``checkpoints`` table (``info``: the task's stage, step and worker)."""
        return {
            "id": ident,
            "kind": kind,
            "event": event,
            "stage": info.get("stage"),
            "step": info.get("step"),
            "worker": info.get("worker"),
            "session": self.session,
            "at": time.time(),
        }

    def _resumed_events(self, preps, runs, steps) -> list:
        """A ``resumed`` checkpoint event for each finished row that continued from a checkpoint (a step of
        an incremental path: the event's id is its checkpoint's name, :func:`.tasks.step_ident`), and a
        ``read_back`` event for each row of a batched task read back from its kept value (:mod:`.kept`):
        ``stage`` "prepare" or "shear", ``step`` its last step (nothing was computed again), ``worker`` the
        one that read it (None: the client)."""
        out = []
        for kind, rows in (("prep", preps), ("run", runs), ("step", steps)):
            for row in rows:
                back = row.get("read_back")
                if back is not None:
                    self.read_back += 1
                    if kind == "prep":  # not computed by this try
                        self.prep_ids_run.discard(row["prep_id"])
                    info = {
                        "stage": "prepare" if kind == "prep" else "shear",
                        "step": row.get("steps"),
                        "worker": back.get("worker"),
                    }
                    ident = row["prep_id"] if kind == "prep" else row["task_id"]
                    out.append(self._event(ident, kind, "read_back", info))
                if row.get("resumed_from") is not None:
                    info = {
                        "stage": "prepare" if kind == "prep" else "shear",
                        "step": int(row["resumed_from"]),
                        "worker": row.get("worker"),
                    }
                    if kind == "prep":
                        ident = row["prep_id"]
                    else:
                        ident = row["task_id"] if kind == "run" else step_ident(row["task_id"], row["k"])
                    out.append(self._event(ident, kind, "resumed", info))
        return out

    def _prep_row(self, pid, value) -> dict:
        row = dict(value["row"])
        packing = value["packing"]
        if packing is not None:
            rel = layout.prep_file(pid)
            packing.to_npz(os.path.join(self.out, rel))  # atomic; committed below, after the file is in place
            row["packing_file"] = rel
        return self._prep_identity(pid, row)

    def _prep_identity(self, pid, row) -> dict:
        p = self.first[pid]
        row.update(
            prep_id=pid,
            geometry=p.geometry,
            dim=p.dim,
            L=p.L,
            seed=p.seed,
            params=to_json(p.prep_params),
            session=self.session,
            finished_at=time.time(),
        )
        row["measure"] = to_json(row.get("measure"))
        return row

    def _run_row(self, p, value) -> dict:
        row = dict(value["row"])
        if value.get("final") is not None:
            rel = layout.final_file(p.task_id)
            value["final"].to_npz(os.path.join(self.out, rel))
            row["packing_file"] = rel
        for k in ("measure", "plate_initial", "plate_final"):
            row[k] = to_json(row.get(k))
        row.update(task_id=p.task_id, session=self.session, attempts=self.attempts[p.task_id])
        row.setdefault("finished_at", time.time())
        return row

    def _on_error(self, f, preps, runs) -> None:
        kind, ident = self.kind[f.key]
        if kind == "bundle":
            self.kind.pop(f.key)
            message, tb = _future_error(f)
            self._bundle_lost(ident, f, message, tb, preps, runs)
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
        message, tb = _future_error(f)
        if kind == "prep":
            pid = ident
            if self.prep_future.get(pid) is not f:
                return
            self.prep_attempts[pid] += 1
            pending = list(self.runs_of[pid])
            if self.prep_attempts[pid] <= self.retries:
                logger.warning("preparation %s lost (%s); submitting it again", pid, message)
                self._resubmit_prep(pid)
                return
            if pid not in self.stored:
                row = {
                    "status": RunStatus.FAILED,
                    "converged": False,
                    "error": message,
                    "traceback": tb,
                    "version": __version__,
                }
                preps.append(self._prep_identity(pid, row))
            for p in pending:
                runs.append(self._failed_row(p, f"preparation failed: {message}", tb))
            return
        p = self.point[ident]
        self.run_attempts[p.task_id] += 1
        if self.run_attempts[p.task_id] <= self.retries:
            logger.warning("run %s lost (%s); submitting it again", p.task_id, message)
            self.store.mark_submitted([p.task_id])
            self._submit_run(p)
        else:
            runs.append(self._failed_row(p, message, tb))

    def _failed_row(self, p, message, tb) -> dict:
        return {
            "task_id": p.task_id,
            "status": RunStatus.FAILED,
            "converged": False,
            "error": message,
            "traceback": tb,
            "version": __version__,
            "session": self.session,
            "attempts": self.attempts[p.task_id],
            "finished_at": time.time(),
        }

    def _finished(self, row) -> None:
        task_id = row["task_id"]
        self.current.pop(task_id, None)
        p = self.point[task_id]
        self.executed += 1
        status = RunStatus(row["status"])
        if status is RunStatus.FAILED:
            self.failed += 1
        else:
            self.done += 1
            self.censored += status.censored
            self.prepare_cap += status is RunStatus.PREPARE_CAP
        rest = self.runs_of[p.prep_id]
        rest[:] = [q for q in rest if q.task_id != task_id]
        if not rest:  # nothing depends on this preparation any more: let Dask release it
            self.prep_future.pop(p.prep_id, None)

    # ----------------------------------------------------------------- progress
    def report(self, finished: bool = False, throttle: float = 0.2) -> None:
        if self.progress is None:
            return
        now = time.perf_counter()
        if not finished and now - self.t_report < throttle:
            return
        self.t_report = now
        elapsed = now - self.t_start
        running = min(len(self.current), self.nthreads)
        rate = self.executed / elapsed if self.executed and elapsed > 0 else 0.0
        left = self.total - self.done - self.failed
        eta = left / rate if rate > 0 else (0.0 if left == 0 else None)
        self.progress(
            SweepProgress(
                total=self.total,
                skipped=self.skipped,
                done=self.done,
                censored=self.censored,
                failed=self.failed,
                running=running,
                pending=max(0, left - running),
                elapsed=elapsed,
                rate=rate,
                eta=eta,
                finished=finished,
                prepare_cap=self.prepare_cap,
            )
        )


class _Path:
    """The client's state of one incremental path: its Sigma steps, the MS steps done, the last end state."""

    def __init__(self, grid):
        self.grid = list(grid)
        self.done = []  # the committed rows of its MS steps, in order
        self.packing = None  # the end state of the last one (None: start from the preparation)


def _path_row(done, last, value) -> dict:
    """The run row of a path that ended at step row ``last`` (after the MS steps ``done``)."""
    status = RunStatus(last["status"])
    rows = [*done, last]
    row = {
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


def _remove_finished_checkpoints(out, store) -> None:
    """Delete the checkpoints of preparations and runs whose rows are stored (Dask may have run a finished
    preparation again, for a run whose worker died, and left its checkpoint)."""
    folder = os.path.join(out, layout.CHECKPOINT_DIR)
    if not os.path.isdir(folder):
        return
    done = {"prep": set(store.preps()), "run": set(store.finished())}
    for name in os.listdir(folder):
        kind, _, rest = name.partition("-")
        if kind in done and rest.removesuffix(".npz") in done[kind]:
            _remove(os.path.join(folder, name))


def _remove(path) -> None:
    """Delete a file or a directory tree if it is there."""
    import shutil

    if os.path.isdir(path):
        shutil.rmtree(path, ignore_errors=True)
    elif os.path.exists(path):
        os.remove(path)


def _future_error(f) -> tuple:
    """(message, traceback text) of an erred or cancelled future."""
    try:
        exc = f.exception()
        tb = f.traceback()
    except Exception as err:  # noqa: BLE001 - a cancelled future raises on asking
        return f"{type(err).__name__}: {err}", ""
    text = "".join(traceback.format_exception(type(exc), exc, tb)) if exc is not None else ""
    return f"{type(exc).__name__}: {exc}", text
