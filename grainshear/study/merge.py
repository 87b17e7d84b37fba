"""Growing a study across machines and days: fold runs from other results directories and run tables into one.

    grainshear merge DEST SOURCE...              # results directories, run tables (.csv, .csv.gz), chunk folders
    grainshear merge DEST runs.csv.gz --study study.toml   # a table without parameter columns

The rules (:func:`merge`):

- A run is named by its ``task_id`` (its parameters with its caps, and its seed) and identified by its
  ``run_key`` (:mod:`grainshear.sweep.identity`: the same without the caps, with the model revision). DEST gets
  the union of the runs by task_id; a run it already holds is left as it is, so merging the same source twice
  changes nothing, and the order of the sources does not matter (where two sources hold different results
  under one task_id, which the engine's reproducibility rules out, the rule of
  :func:`_choose` picks one whatever the order). Runs of one run_key under
  different caps are all kept, each with its own cap; the run table
  (:func:`grainshear.sweep.load_results`) shows each run once, the most informative.
- Every run of a source must belong to DEST's study (:func:`~grainshear.sweep.identity.study_identity`):
  a source that does not is refused as a whole (:class:`MergeError`, naming the parameter and both values)
  and nothing is written, unless ``other`` names a results directory for such runs (kept as a separate
  study there, under the same rules). A truncated, corrupt or foreign file is refused the same way.
- A table's rows carry their parameters (the ``param_*`` columns that ``grainshear export`` writes) or take
  them from ``study`` (a study file); either way each row's task_id is computed again from them and must
  match, so a table cannot be merged under parameters it was not made with.
- Everything is written in one SQLite transaction under DEST's lock (a new DEST is built beside it and moved
  into place): a merge killed at any moment leaves DEST as it was or fully merged, and the next merge into
  DEST removes the build folder a killed one left.
- Provenance per run: ``source`` (the source's name: its file or directory name, never a path), ``merged_at``
  and ``version`` (the grainshear version that computed the run, where the source says). A run that was
  merged before keeps its first source and time, so ``grainshear export --chunks`` can tell the runs that a
  committed run table already holds (:func:`~grainshear.study.chunks.write_chunk`).

A sweep started on DEST afterwards runs only the runs it still lacks.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import socket
import time

from .._version import __version__
from ..errors import SweepSpecError
from ..params import params_from_dict
from ..status import RunStatus
from ..sweep import identity, layout
from ..sweep.lock import DirLock
from ..sweep.spec import SweepSpec
from ..sweep.spec import prep_params as prep_params_of
from ..sweep.store import Store, to_json
from .merge_sources import MergeError, read_source, source_name

__all__ = ["MergeError", "MergeSummary", "merge", "read_source"]


@dataclasses.dataclass
class MergeSummary:
    """What a merge did.

    Attributes
    ----------
    dest : str, the results directory merged into.
    sources : list of dict, one per source: name, kind ("directory" or "table"), runs (read), added (new to
        DEST), present (already there), other (sent to the ``other`` directory).
    added : int, runs new to DEST; present : int, runs DEST already held; other : int, runs merged into
        ``other``; seconds : float, wall time.
    """

    dest: str
    sources: list
    added: int = 0
    present: int = 0
    other: int = 0
    seconds: float = 0.0

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


# ----------------------------------------------------------------- merging
def _source_identity(name: str, runs: list) -> dict | None:
    found: dict = {}
    for r in runs:
        ident = identity.study_identity(r["params"])
        found.setdefault(identity.study_key(ident), ident)
    if len(found) > 1:
        idents = list(found.values())
        names = sorted({k for o in idents[1:] for k, _a, _b in identity.differences(idents[0], o)})
        raise MergeError(
            f"{name}: its runs belong to {len(found)} studies (they differ in {', '.join(names)})"
        )
    return next(iter(found.values()), None)


def _rank(r: dict) -> tuple:
    """How much a result says: a run that ended (MS) before one that was stopped, then the larger cap (ended)
    or the farther it got (stopped)."""
    res = r["result"]
    ended = res["status"] == RunStatus.MS.value
    value = res.get("value")
    reach = identity.cap_of(r["params"]) if ended else (-1.0 if value is None else abs(float(value)))
    return (ended, reach)


def _choose(a: dict, b: dict) -> dict:
    """One of two results under the same task_id, whatever the order: the more informative (:func:`_rank`),
    then the one whose row sorts first as JSON."""
    ra, rb = _rank(a), _rank(b)
    if ra != rb:
        return a if ra > rb else b
    return a if to_json(a["result"]) <= to_json(b["result"]) else b


def merge(dest, sources, study=None, other=None, progress=None) -> MergeSummary:
    """Fold the runs of ``sources`` into the results directory ``dest`` (see the module docstring).

    Parameters
    ----------
    dest : str or path-like, the results directory to merge into (created if missing).
    sources : list of str or path-like: results directories, run tables (``.csv``, ``.csv.gz``) or folders of
        run-table chunks.
    study : SweepSpec, or path of a study file, optional: the parameters of table rows without ``param_*``
        columns, and the study identity of a new ``dest``.
    other : str or path-like, optional: a results directory that receives the runs of sources that belong to
        another study than ``dest``'s (else such a source is refused).
    progress : callable(str), optional: told about each source as it is read.

    Returns
    -------
    MergeSummary.

    Raises
    ------
    MergeError : a source is unreadable, corrupt, foreign or of another study (nothing is written).
    SweepLockedError : a sweep (or another merge) holds ``dest``.

    Examples
    --------
    >>> merge("runs/large", ["docs/results/medium/runs/shear2d.csv.gz"],
    ...       study="docs/results/medium/studies/shear2d.toml")       # doctest: +SKIP
    """
    t0 = time.perf_counter()
    dest = os.fspath(dest)
    if not sources:
        raise MergeError("sources: give at least one results directory or run table")
    if study is not None and not isinstance(study, SweepSpec):
        study = SweepSpec.from_toml(study)
    if os.path.exists(dest) and not os.path.isdir(dest):
        raise MergeError(f"DEST {source_name(dest)}: exists and is not a directory")
    if other is not None and os.path.abspath(os.fspath(other)) == os.path.abspath(dest):
        raise MergeError("--other-study: must be another directory than DEST")
    read = []
    for s in sources:
        s = os.fspath(s)
        if os.path.abspath(s) == os.path.abspath(dest):
            raise MergeError(f"{source_name(s)}: is DEST itself")
        if not os.path.exists(s):
            raise MergeError(f"{source_name(s)}: no such file or directory")
        kind, runs = read_source(s, study)
        if progress is not None:
            progress(f"{source_name(s)}: {len(runs)} runs ({kind})")
        read.append((source_name(s), kind, runs, _source_identity(source_name(s), runs)))
    have = None
    if os.path.isfile(layout.db_path(dest)):
        with Store.open_readonly(layout.db_path(dest)) as store:
            try:
                have = identity.stored_identity(store)
            except SweepSpecError as exc:
                raise MergeError(f"DEST {source_name(dest)}: {exc}") from exc
    if have is None and study is not None:
        have = identity.study_identity(study.statepoints()[0].params)
    if have is None:  # a new DEST: the sources must agree, whatever their order
        idents = {identity.study_key(i): i for *_x, i in read if i is not None}
        if len(idents) > 1 and other is None:
            a, b = list(idents.values())[:2]
            raise MergeError(
                "the sources belong to different studies ("
                + identity.describe_differences(identity.differences(a, b), "one", "another")
                + "): give DEST's study with --study, and --other-study DIR for the others"
            )
        have = min(idents.items())[1] if idents else None
    mine, theirs = [], []
    for name, kind, runs, ident in read:
        diff = identity.differences(have, ident) if have is not None and ident is not None else []
        if diff and other is None:
            raise MergeError(
                f"{name}: its runs belong to another study than DEST's: "
                f"{identity.describe_differences(diff, 'DEST', name)}; nothing was merged (merge it into "
                "another directory, or keep it as a separate study with --other-study DIR)"
            )
        (theirs if diff else mine).append((name, kind, runs))
    summary = MergeSummary(dest=source_name(dest), sources=[])
    counts = _write(dest, mine, have)
    if theirs:
        counts_other = _write(os.fspath(other), theirs, None)
        for name, kind, runs in theirs:
            summary.sources.append({"name": name, "kind": kind, "runs": len(runs), "added": 0, "present": 0,
                                    "other": counts_other[name][0]})  # fmt: skip
            summary.other += counts_other[name][0]
    for name, kind, runs in mine:
        added, present = counts[name]
        summary.sources.append({"name": name, "kind": kind, "runs": len(runs), "added": added,
                                "present": present, "other": 0})  # fmt: skip
        summary.added += added
        summary.present += present
    summary.sources.sort(key=lambda s: s["name"])
    summary.seconds = time.perf_counter() - t0
    return summary


def _remove_stale_builds(parent: str, name: str) -> None:
    """Remove the build folders that killed merges into ``name`` left in ``parent`` (their process is gone)."""
    prefix = f".{name}.merging-"
    try:
        entries = os.listdir(parent)
    except OSError:
        return
    for entry in entries:
        pid = entry[len(prefix) :]
        if not entry.startswith(prefix) or not pid.isdigit():
            continue
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:
            shutil.rmtree(os.path.join(parent, entry), ignore_errors=True)
        except OSError:
            pass  # alive under another user: not ours to remove


def _write(dest: str, sources: list, ident: dict | None) -> dict:
    """Write the runs of ``sources`` into ``dest`` in one transaction; {source name: (added, present)}."""
    new = not os.path.isfile(layout.db_path(dest))
    target = dest
    if new:  # built beside DEST and moved into place: a killed merge leaves no half-made DEST
        parent = os.path.dirname(os.path.abspath(dest))
        try:
            os.makedirs(parent, exist_ok=True)
        except OSError as exc:
            raise MergeError(f"DEST {source_name(dest)}: cannot create its folder ({exc.strerror})") from exc
        _remove_stale_builds(parent, source_name(dest))
        target = os.path.join(parent, f".{source_name(dest)}.merging-{os.getpid()}")
        shutil.rmtree(target, ignore_errors=True)
        os.makedirs(target)
    counts: dict = {}
    try:
        with DirLock(layout.lock_path(target)):
            store = Store.open(layout.db_path(target))
            try:
                existing = set(store.finished(include_failed=False))
                chosen: dict = {}
                origin: dict = {}
                for name, _kind, runs in sources:
                    for r in runs:
                        tid = r["result"]["task_id"]
                        if tid in existing:
                            continue
                        if tid in chosen:
                            keep = _choose(chosen[tid], r)
                            if keep is r:
                                chosen[tid], origin[tid] = r, name
                        else:
                            chosen[tid], origin[tid] = r, name
                for name, _kind, runs in sources:
                    tids = {r["result"]["task_id"] for r in runs}
                    counts[name] = (sum(1 for t in tids if origin.get(t) == name),
                                    sum(1 for t in tids if t in existing))  # fmt: skip
                _insert(store, chosen, origin, ident)
            finally:
                store.close()
        if new:
            os.makedirs(dest, exist_ok=True)
            os.replace(layout.db_path(target), layout.db_path(dest))
    finally:
        if new:
            shutil.rmtree(target, ignore_errors=True)
    return counts


def _insert(store: Store, chosen: dict, origin: dict, ident: dict | None) -> None:
    now = time.time()
    with store.transaction():
        session = store.add_session(
            started_at=now, ended_at=now, pid=os.getpid(), host=socket.gethostname(), version=__version__,
            scheduler="merge", n_tasks=len(chosen), outcome="merged",
        )  # fmt: skip
        if ident is not None:
            store.add_meta(identity.META_KEY, json.dumps(ident, sort_keys=True))
        tasks, results, preps = [], [], {}
        for tid, r in sorted(chosen.items()):
            p = r["params"]
            tasks.append((tid, r["prep_id"], p["geometry"], int(p.get("dim", 2)), int(p["L"]), float(p["sigma"]),
                          r["seed"], to_json(p), session, identity.run_key(p, r["seed"])))  # fmt: skip
            row = dict(r["result"], session=session, source=origin[tid], merged_at=now)
            first = r["result"].get("source")
            if isinstance(first, str) and first:  # merged before: the run keeps where it first came from
                at = r["result"].get("merged_at")
                row["source"], row["merged_at"] = first, at if isinstance(at, float) and at == at else now
            row.setdefault("finished_at", now)
            if row.get("finished_at") is None:
                row["finished_at"] = now
            results.append(row)
            if r["prep"] is not None and r["prep_id"] not in preps:
                prep_params = prep_params_of(params_from_dict(p)).to_dict()
                preps[r["prep_id"]] = dict(
                    r["prep"], geometry=p["geometry"], dim=int(p.get("dim", 2)), L=int(p["L"]), seed=r["seed"],
                    params=to_json(prep_params), session=session, finished_at=now,
                )  # fmt: skip
        store.add_tasks(tasks)
        known = set(store.preps())
        store.upsert_rows("preps", [v for k, v in preps.items() if k not in known])
        store.upsert_rows("results", results)
