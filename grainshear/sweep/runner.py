"""Run a study on Dask: hand out the preparations and runs not yet done, and store each result as it arrives.

:func:`run_sweep` opens and locks the results directory, registers the study in the store, takes what is
left (:mod:`.plan`), runs it (:mod:`.execute`, with the strategies of :mod:`.bundled` and :mod:`.walltime`)
and returns a :class:`SweepSummary`.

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
from dataclasses import dataclass

from .._version import __version__
from ..atomic import destination_of
from ..errors import ParameterError
from ..protocols.batched import check_batched
from . import identity, layout
from .cluster import connected
from .execute import Execution, Options, remove
from .kept import remove_stored_values
from .lock import DirLock
from .plan import remaining
from .spec import SweepSpec
from .store import Store
from .tasks import build_params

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
    batch = check_backend(backend, batch_size, points, checkpoint_every, bundle_seconds)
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
                remove_stored_values(kept, store.preps(), finished)
            todo = remaining(points, finished, retry_failed)
            options = Options(
                retries=retries,
                retry_failed=retry_failed,
                progress=progress,
                poll_interval=poll_interval,
                ckpt=ckpt,
                bundle_seconds=bundle_seconds,
                batch=batch,
                device=device,
                kept=kept,
            )
            run = Execution(store, out, session, spec, points, finished, todo, options)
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
        executed=run.tally.executed,
        done=run.tally.done,
        censored=run.tally.censored,
        prepare_cap=run.tally.prepare_cap,
        failed=run.tally.failed,
        preps_run=len(run.prep_ids_run),
        preps_reused=run.preps_reused,
        wall_seconds=time.perf_counter() - t0,
        scheduler=address,
        bundles=run.n_bundles,
        handed_back=run.handed_back,
        read_back=run.read_back,
    )


def check_backend(backend, batch_size, points, checkpoint_every, bundle_seconds) -> int | None:
    """The preparations per batched task (None: the serial backend); ParameterError on what the batched
    backend does not run, before anything is written."""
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
    seen = set()
    for p in points:
        key = tuple(
            str(p.params.get(name)) for name in ("geometry", "floor", "finish", "protocol", "friction")
        )
        if key not in seen:
            seen.add(key)
            check_batched(build_params(p.params))
    return int(batch_size or 1024)


#: the name the command line and the orchestrator call it by


def _remove_finished_checkpoints(out, store) -> None:
    """Delete the checkpoints of preparations and runs whose rows are stored (Dask may have run a finished
    preparation again, for a run whose worker died, and left its checkpoint), and the temporaries of their
    saves that a killed worker left mid-write (``.run-ID.tmpPID.npz``: a worker stopped by ``scancel`` may
    still be saving when another finishes the run and clears its checkpoint)."""
    folder = os.path.join(out, layout.CHECKPOINT_DIR)
    if not os.path.isdir(folder):
        return
    done = {"prep": set(store.preps()), "run": set(store.finished())}
    for name in os.listdir(folder):
        kind, _, rest = (destination_of(name) or name).partition("-")
        if kind in done and rest.removesuffix(".npz") in done[kind]:
            remove(os.path.join(folder, name))
