"""Where a sweep keeps things in its results directory, and the clean-up of what a killed sweep half-made.

    DIR/sweep.sqlite              the store (SQLite, WAL): tasks, results, preparations, sessions, studies
    DIR/lock                      the lock file of the running sweep (see :mod:`.lock`)
    DIR/packings/prep/<id>.npz    the Sigma = 0 packing of each preparation, named by prep_id
    DIR/packings/final/<id>.npz   final packings, named by task_id (only with ``keep_packings = true``)
    DIR/packings/steps/<id>/<k>.npz  the end state of step k of an incremental path: every step's with
                                  ``keep_packings``, else only the latest one while the path runs (to resume)
    DIR/checkpoints/<kind>-<id>.npz  with checkpoints on: the saved state of a running preparation ("prep-") or
                                  driven run ("run-"), written by the worker, deleted once its row is stored
    DIR/checkpoints/batched/<kind>-<id>.json (.npz)  with the batched backend: each finished preparation
                                  ("prep-", by prep_id) and run ("run-", by task_id) of a task, its row and
                                  packing, written by the worker as it ends, deleted once its row is stored
                                  (:mod:`.kept`)

Packings are written to a temporary name and moved into place (``Packing.to_npz``), and a row naming a file
is committed only after the file is in place; a file with no row is an orphan that the next sweep overwrites.
"""

from __future__ import annotations

import os
import re

DB_NAME = "sweep.sqlite"
LOCK_NAME = "lock"
PREP_DIR = os.path.join("packings", "prep")
FINAL_DIR = os.path.join("packings", "final")
STEP_DIR = os.path.join("packings", "steps")
CHECKPOINT_DIR = "checkpoints"
KEPT_DIR = os.path.join(CHECKPOINT_DIR, "batched")
#: the suffix ``Packing.to_npz`` wrote before its rename up to version 0.1 (``name.npz.tmp.npz``)
TMP_SUFFIX = ".tmp.npz"
#: the temporary names of :func:`grainshear.atomic.atomic_path` for a ``.npz`` or ``.json``
#: (``.name.tmp<pid>.npz``)
_ATOMIC_TMP = re.compile(r"^\..+\.tmp\d+\.(npz|json)$")


def db_path(out) -> str:
    return os.path.join(os.fspath(out), DB_NAME)


def lock_path(out) -> str:
    return os.path.join(os.fspath(out), LOCK_NAME)


def prep_file(prep_id: str) -> str:
    """Path of a preparation's packing, relative to the results directory."""
    return os.path.join(PREP_DIR, f"{prep_id}.npz")


def final_file(task_id: str) -> str:
    """Path of a run's final packing, relative to the results directory."""
    return os.path.join(FINAL_DIR, f"{task_id}.npz")


def step_file(task_id: str, k: int) -> str:
    """Path of the end state of step ``k`` of an incremental path, relative to the results directory."""
    return os.path.join(STEP_DIR, task_id, f"{int(k):04d}.npz")


def checkpoint_file(out, kind: str, ident: str) -> str:
    """Absolute path of the checkpoint of a preparation (``kind`` "prep") or a run ("run")."""
    return os.path.join(os.path.abspath(os.fspath(out)), CHECKPOINT_DIR, f"{kind}-{ident}.npz")


def kept_dir(out) -> str:
    """Absolute path of the folder of the finished values of batched tasks (:mod:`.kept`)."""
    return os.path.join(os.path.abspath(os.fspath(out)), KEPT_DIR)


def make_dirs(out) -> None:
    for sub in (PREP_DIR, FINAL_DIR):
        os.makedirs(os.path.join(os.fspath(out), sub), exist_ok=True)


def remove_partial_files(out) -> list:
    """Delete the temporary files of interrupted packing writes; returns the paths removed."""
    removed = []
    step_root = os.path.join(os.fspath(out), STEP_DIR)
    step_dirs = sorted(os.listdir(step_root)) if os.path.isdir(step_root) else []
    for sub in (
        PREP_DIR,
        FINAL_DIR,
        CHECKPOINT_DIR,
        KEPT_DIR,
        *(os.path.join(STEP_DIR, d) for d in step_dirs),
    ):
        d = os.path.join(os.fspath(out), sub)
        if not os.path.isdir(d):
            continue
        for name in os.listdir(d):
            if name.endswith(TMP_SUFFIX) or _ATOMIC_TMP.match(name):
                os.remove(os.path.join(d, name))
                removed.append(os.path.join(d, name))
    return removed
