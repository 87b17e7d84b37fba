"""``grainshear sweep``: run a study (a TOML file) on every core or on a Dask cluster, resumably.

    grainshear sweep examples/tiny-2d.toml --out runs/tiny-2d              # one worker per core
    grainshear sweep study.toml --out runs/big --workers 8
    grainshear sweep study.toml --out runs/big --scheduler tcp://10.0.0.1:8786   # e.g. from dask-jobqueue
    grainshear sweep study.toml --out runs/big --slurm --slurm-jobs 20 --slurm-option walltime=02:00:00
    grainshear sweep study.toml --out runs/big --slurm --slurm-option partition=short --slurm-option memory=4GiB

With --slurm, the sweep submits N Slurm jobs (dask-jobqueue), each one single-threaded worker, and keeps N
submitted while it runs (a job that ends is replaced); the options are those of
grainshear.sweep.slurm.slurm_cluster. Each worker leaves a little before its walltime (--lifetime).

Re-running on the same --out skips the runs already there; adding Sigma values or seeds to the study and
re-running runs only the new ones. Exit status: 0 all runs finished (ms or censored), 1 some runs failed or
another sweep holds --out, 2 bad input (nothing written), 130 interrupted (finished runs are kept).
"""

from __future__ import annotations

import os
import sys

from ..atomic import check_writable_dir
from .args import add_quiet_flag, add_retry_failed_flag, note
from .execution import (
    add_execution_arguments,
    check_execution_arguments,
    scheduler_for,
    sigterm_interrupts,
    sweep_options,
)

#: the line of ``grainshear --help`` that names ``grainshear sweep``
SUMMARY = "run a study of many runs (TOML), resumably, on Dask"


def add_arguments(p) -> None:
    p.add_argument("study", metavar="STUDY.toml", help="the study file (see examples/tiny-2d.toml)")
    p.add_argument(
        "--out", required=True, metavar="DIR", help="results directory (created; resumed if present)"
    )
    add_execution_arguments(p)
    add_retry_failed_flag(p)
    add_quiet_flag(p, "no progress bar")


def _check_store(out) -> None:
    """A store already in ``out`` must be a sweep store this version reads (StoreError, exit 2), checked
    before the sweep takes the directory's lock: a foreign file is left as it was, and nothing is added."""
    from ..sweep.layout import db_path
    from ..sweep.store import Store, StoreError

    if os.path.isfile(db_path(out)):
        try:
            Store.open_readonly(db_path(out)).close()
        except StoreError as exc:
            raise StoreError(
                f"--out {out!r} holds a {os.path.basename(db_path(out))} that is not a sweep store this version "
                f"reads ({exc}); use another --out"
            ) from None


def run(args) -> int:
    from ..sweep import ProgressBar, SweepSpec, run_sweep

    spec = SweepSpec.from_toml(args.study)  # every check happens here, before anything is written
    check_execution_arguments(args)
    if args.backend == "batched":  # what the batched backend does not run: exit 2, before anything starts
        from ..sweep.runner import check_backend

        check_backend(
            "batched", args.batch_size, spec.statepoints(), args.checkpoint_every, args.bundle_seconds
        )
    check_writable_dir(args.out, "--out")
    _check_store(args.out)
    progress = ProgressBar(sys.stderr) if not args.quiet and sys.stderr.isatty() else None
    if not args.quiet and args.scheduler is None and not args.slurm:  # this machine's workers compile
        from ..compiled import compile_notice

        notice = compile_notice()
        if notice:
            note("sweep", notice)
    try:
        # with --slurm, sbatch --test-only checks the job first; a refusal is bad input (exit 2)
        with sigterm_interrupts(), scheduler_for(args) as scheduler:
            summary = run_sweep(
                spec,
                args.out,
                workers=args.workers,
                scheduler=scheduler,
                retry_failed=args.retry_failed,
                dashboard=args.dashboard,
                progress=progress,
                **sweep_options(args),
            )
    except KeyboardInterrupt:
        note("sweep", f"interrupted; the finished runs are in {args.out} (run again to resume)")
        return 130
    print(
        f"{summary.out}: {summary.total} runs: {summary.skipped} already done, {summary.executed} run now; "
        f"{summary.done} done ({summary.censored} censored"
        f"{f', {summary.prepare_cap} prepare_cap' if summary.prepare_cap else ''}), {summary.failed} failed; "
        f"{summary.preps_run} preparations computed, {summary.preps_reused} reused; "
        f"{f'{summary.bundles} bundles; ' if summary.bundles else ''}"
        f"{f'{summary.handed_back} handed back; ' if summary.handed_back else ''}"
        f"{summary.wall_seconds:.1f} s"
    )
    if summary.failed:
        note(
            "sweep",
            f"{summary.failed} runs failed; see `grainshear status {args.out}` and the "
            "error / traceback columns of the run table",
        )
        return 1
    return 0
