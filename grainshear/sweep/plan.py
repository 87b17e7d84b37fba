"""The plan of a sweep: what is left of a study given its store, and how it is cut into tasks.

:func:`remaining` picks the runs a sweep still has to do (those the store holds no result of, and the failed
ones with ``retry_failed``); :class:`SweepPlan` groups them by preparation, reads back the preparations and
the incremental paths' steps the store already holds (a re-run starts from them), and cuts the work into
tasks: one per preparation and run, bundles of short ones (:meth:`SweepPlan.bundles`, by the engine's cost
model) or the batched backend's tasks of a point (:meth:`SweepPlan.batches`). It writes nothing.
"""

from __future__ import annotations

import json
import logging
import os
from collections import defaultdict

from ..engine.cost import task_seconds
from ..model.state import Packing
from ..protocols.incremental import sigma_steps
from ..status import RunStatus
from . import layout
from .bundles import Group, make_bundles
from .spec import Statepoint

logger = logging.getLogger(__name__)


def remaining(points, finished: dict, retry_failed: bool) -> list:
    """The statepoints of ``points`` still to run: those without a result in ``finished`` ({task_id:
    status}), and the failed ones when ``retry_failed``; in the study's order."""
    skip = {t for t, s in finished.items() if s != RunStatus.FAILED or not retry_failed}
    return [p for p in points if p.task_id not in skip]


class Path:
    """The client's state of one incremental path: its Sigma steps, the MS steps done, the last end state."""

    def __init__(self, grid):
        self.grid = list(grid)
        self.done: list[dict] = []  # the committed rows of its MS steps, in order
        self.packing = None  # the end state of the last one (None: start from the preparation)


class SweepPlan:
    """The runs ``todo`` of a sweep on ``out`` grouped into their preparations, with what the store holds.

    Attributes
    ----------
    todo : the statepoints to run; point : {task_id: statepoint}.
    first : {prep_id: one of its statepoints} (its identity columns); runs_of : {prep_id: its runs to do}.
    attempts : {task_id: submissions so far}; paths : {task_id: :class:`Path`} of the incremental paths,
    each resumed after its last stored MS step; stored : {prep_id: task input} of the stored preparations
    the runs start from (read back, not computed again).
    """

    def __init__(self, store, out: str, todo: list, retry_failed: bool):
        self.store, self.out, self.retry_failed = store, out, retry_failed
        self.todo = todo
        self.point = {p.task_id: p for p in todo}
        self.first: dict[str, Statepoint] = {}
        self.runs_of: defaultdict[str, list] = defaultdict(list)
        attempts = store.attempts()
        self.attempts = {p.task_id: attempts.get(p.task_id, 0) for p in todo}
        for p in todo:
            self.first.setdefault(p.prep_id, p)
            self.runs_of[p.prep_id].append(p)
        self.paths = self._path_states()
        rows = store.preps()
        self.stored = {}
        for pid in self.first:
            payload = self.stored_payload(rows.get(pid))
            if payload is not None:
                self.stored[pid] = payload

    def stored_payload(self, row):
        """The stored preparation as a task input, or None when it must be (re)computed."""
        if row is None or (row["status"] == RunStatus.FAILED and self.retry_failed):
            return None
        if row["status"] != RunStatus.FAILED and not row["packing_file"]:
            # merged from a run table, which carries no packings: prepared again (to the same packing)
            return None
        packing = None
        if row["status"] != RunStatus.FAILED:
            try:
                packing = Packing.from_npz(os.path.join(self.out, row["packing_file"]))
            except (OSError, ValueError, KeyError, TypeError) as exc:  # missing or unreadable: prepare again
                logger.warning(
                    "stored preparation %s unreadable (%s); preparing it again", row["prep_id"], exc
                )
                return None
        keep = ("status", "steps", "wall_seconds", "phi", "error", "traceback")
        return {"prep_id": row["prep_id"], "row": {k: row[k] for k in keep}, "packing": packing}

    def _path_states(self) -> dict:
        """{task_id: Path} of the incremental paths to run, each resumed after its last stored MS step."""
        paths = {p.task_id: p for p in self.todo if p.params.get("protocol") == "incremental"}
        stored = self.store.increments(paths) if paths else {}
        out = {}
        for tid, p in paths.items():
            state = Path(sigma_steps(p.params["sigma"], p.params["sigma_step"]))
            done: list[dict] = []
            for r in stored.get(tid, []):
                if r["k"] != len(done) + 1 or r["status"] != RunStatus.MS or len(done) + 1 >= len(state.grid):
                    break
                done.append(r)
            if done:
                try:
                    state.packing = Packing.from_npz(os.path.join(self.out, layout.step_file(tid, len(done))))
                    state.done = done
                except (OSError, ValueError, KeyError, TypeError) as exc:
                    logger.warning(
                        "path %s: stored step %d unreadable (%s); from step 1", tid, len(done), exc
                    )
            out[tid] = state
        return out

    def bundles(self, spec, bundle_seconds: float) -> list:
        """The bundles of this sweep's preparations (:func:`.bundles.make_bundles`), by the cost model."""
        todo = [p for p in self.todo if p.task_id not in self.paths]  # incremental paths: a task per step
        try:
            prep_s, run_s = task_seconds(spec, points=todo)
        except Exception as exc:  # noqa: BLE001 - no prediction: no bundles, the sweep runs as without
            logger.warning("no cost prediction for bundles (%s); one task per run", exc)
            return []
        groups = []
        for pid, runs in self.runs_of.items():
            if any(p.task_id in self.paths for p in runs):
                continue
            sec = (0.0 if pid in self.stored else prep_s[pid][1]) + sum(run_s[p.task_id][1] for p in runs)
            groups.append(Group(pid, tuple(p.task_id for p in runs), sec))
        bundles, _alone = make_bundles(groups, float(bundle_seconds))
        return bundles

    def batches(self, batch: int) -> list:
        """The batched backend's tasks: a point's preparations (same preparation parameters, all seeds)
        with all their runs, ``batch`` preparations a task, in the study's order."""
        by_point: dict[str, list] = defaultdict(list)
        for pid, p in self.first.items():
            by_point[json.dumps(p.prep_params, sort_keys=True, default=str)].append(pid)
        out = []
        for pids in by_point.values():
            for k in range(0, len(pids), batch):
                out.append([Group(pid, (), 0.0) for pid in pids[k : k + batch]])
        return out

    def group(self, pid) -> dict:
        """The preparation ``pid`` and its runs as a bundle's task takes them (:func:`.tasks.bundle_task`)."""
        p = self.first[pid]
        return {
            "prep_id": pid,
            "prep_params": p.prep_params,
            "seed": p.seed,
            "stored": self.stored.get(pid),
            "runs": [(q.params, q.seed, q.task_id) for q in self.runs_of[pid]],
        }
