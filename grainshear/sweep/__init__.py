"""Ensemble sweeps: many runs over (L, Sigma, seed) on Dask, stored in one SQLite file, resumable.

Describe a study in TOML (:class:`SweepSpec`), run it with :func:`run_sweep` (or ``grainshear sweep``), and
read the run table with :func:`load_results`. See :mod:`grainshear.sweep.spec` for the file format and
:mod:`grainshear.sweep.layout` for what the results directory holds.

Rooms: :mod:`.plan` (what is left of a study given its store, cut into tasks), :mod:`.runner` and
:mod:`.execute` (the sweep and its execution on a Dask client: :mod:`.cluster`, :mod:`.slurm`), the strategies
:mod:`.bundled` (with :mod:`.bundles`) and :mod:`.walltime`, the workers' :mod:`.tasks` and
:mod:`.batched_tasks` (with :mod:`.kept`), :mod:`.rows` (a row from its result type), :mod:`.progress`,
:mod:`.store` with :mod:`.schema` (the only place that speaks SQL) and the readers of :mod:`.results`.
"""

from .cluster import local_cluster
from .lock import SweepLockedError
from .progress import ProgressBar, SweepProgress
from .results import (
    load_increments,
    load_preps,
    load_results,
    load_sessions,
    point_summary,
    prep_summary,
    running_sweep,
)
from .runner import SweepSummary, run_sweep
from .spec import Statepoint, SweepSpec, prep_id, task_id
from .store import StoreError

__all__ = [
    "ProgressBar",
    "Statepoint",
    "StoreError",
    "SweepLockedError",
    "SweepProgress",
    "SweepSpec",
    "SweepSummary",
    "load_increments",
    "load_preps",
    "load_results",
    "load_sessions",
    "local_cluster",
    "point_summary",
    "prep_id",
    "prep_summary",
    "run_sweep",
    "running_sweep",
    "task_id",
]
