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

import argparse
import os
import signal
import sys

from ..errors import SweepSpecError


def add_parser(sub) -> None:
    p = sub.add_parser(
        "sweep",
        help="run a study of many runs (TOML), resumably, on Dask",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("study", metavar="STUDY.toml", help="the study file (see examples/tiny-2d.toml)")
    p.add_argument(
        "--out", required=True, metavar="DIR", help="results directory (created; resumed if present)"
    )
    where = p.add_mutually_exclusive_group()
    where.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="worker processes of the embedded cluster (default: one per core)",
    )
    where.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="use a running Dask scheduler instead, e.g. tcp://host:8786",
    )
    where.add_argument(
        "--slurm",
        action="store_true",
        help="run the workers as Slurm jobs (needs dask-jobqueue: pip install 'grainshear[slurm]')",
    )
    p.add_argument(
        "--slurm-jobs",
        type=int,
        default=None,
        metavar="N",
        help="with --slurm: the worker jobs to keep submitted, one single-threaded worker each (default 1)",
    )
    p.add_argument(
        "--slurm-option",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="with --slurm, repeatable: a job setting, KEY one of "
        "cores, memory, walltime, queue (or partition), account, job_extra_directives (repeatable), "
        "interface, log_directory, local_directory, python, lifetime_margin",
    )
    p.add_argument(
        "--retries",
        type=int,
        default=2,
        metavar="N",
        help="submit a task again up to N times when Dask gives up on it (its worker died); default 2",
    )
    p.add_argument("--retry-failed", action="store_true", help="run again the runs recorded as failed")
    p.add_argument(
        "--checkpoint-every",
        type=float,
        default=None,
        metavar="S",
        help="each running preparation or run saves its state every S seconds (> 0) under DIR/checkpoints "
        "(on a cluster: a file system the workers share); a task started again after its worker died "
        "continues from it, bit for bit. Default: no checkpoints",
    )
    p.add_argument(
        "--bundle-seconds",
        type=float,
        default=None,
        metavar="S",
        help="hand out the preparations predicted (the engine's cost model) to take, with their runs, less "
        "than S core-seconds (> 0) in bundles of about S seconds, one task each, instead of a task per "
        "preparation and per run (e.g. 30: a study of 10^5 short runs becomes ~10^3 tasks); rows are "
        "stored per run as without. Default: no bundles",
    )
    p.add_argument(
        "--handback-margin",
        type=float,
        default=30.0,
        metavar="S",
        help="with --checkpoint-every: a task saves and is handed back S seconds (>= 0) before its worker's "
        "deadline (its Dask --lifetime, or GRAINSHEAR_DEADLINE in seconds since the epoch); default 30",
    )
    p.add_argument(
        "--dashboard",
        action="store_true",
        help="serve the scheduler's dashboard (embedded cluster or --slurm) on http://127.0.0.1:8787",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def run(args) -> int:
    from ..sweep import ProgressBar, StoreError, SweepLockedError, SweepSpec, run_sweep

    spec = SweepSpec.from_toml(args.study)  # every check happens here, before anything is written
    if args.workers is not None and args.workers < 1:
        raise SweepSpecError(f"--workers must be an integer >= 1 (got {args.workers})")
    if args.retries < 0:
        raise SweepSpecError(f"--retries must be an integer >= 0 (got {args.retries})")
    if args.checkpoint_every is not None and not args.checkpoint_every > 0:
        raise SweepSpecError(
            f"--checkpoint-every must be a number of seconds > 0 (got {args.checkpoint_every})"
        )
    if args.bundle_seconds is not None and not args.bundle_seconds > 0:
        raise SweepSpecError(f"--bundle-seconds must be a number of seconds > 0 (got {args.bundle_seconds})")
    if not args.handback_margin >= 0:
        raise SweepSpecError(
            f"--handback-margin must be a number of seconds >= 0 (got {args.handback_margin})"
        )
    if os.path.exists(args.out) and not os.path.isdir(args.out):
        raise SweepSpecError(f"--out {args.out!r} exists and is not a directory")
    if not args.slurm and (args.slurm_jobs is not None or args.slurm_option):
        raise SweepSpecError("--slurm-jobs and --slurm-option go with --slurm")
    if args.slurm:
        from ..sweep.slurm import parse_options

        slurm_options = parse_options(args.slurm_option)  # checked again, with the jobs, by slurm_cluster
        slurm_jobs = 1 if args.slurm_jobs is None else args.slurm_jobs
        if slurm_jobs < 1:
            raise SweepSpecError(f"--slurm-jobs must be an integer >= 1 (got {slurm_jobs})")
    progress = ProgressBar(sys.stderr) if not args.quiet and sys.stderr.isatty() else None
    cluster = client = None
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)  # stop cleanly: committed runs are kept
    try:
        scheduler = args.scheduler
        if args.slurm:
            from distributed import Client

            from ..sweep.slurm import slurm_cluster

            # sbatch --test-only checks the job here; a refusal is bad input (exit 2, nothing written)
            cluster = slurm_cluster(jobs=slurm_jobs, dashboard=args.dashboard, **slurm_options)
            client = scheduler = Client(cluster)
        summary = run_sweep(
            spec,
            args.out,
            workers=args.workers,
            scheduler=scheduler,
            retries=args.retries,
            retry_failed=args.retry_failed,
            dashboard=args.dashboard,
            progress=progress,
            checkpoint_every=args.checkpoint_every,
            handback_margin=args.handback_margin,
            bundle_seconds=args.bundle_seconds,
        )
    except (SweepLockedError, StoreError) as exc:
        print(f"grainshear sweep: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(
            f"grainshear sweep: interrupted; the finished runs are in {args.out} (run again to resume)",
            file=sys.stderr,
        )
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()  # cancels the worker jobs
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
        print(
            f"grainshear sweep: {summary.failed} runs failed; see `grainshear status {args.out}` and the "
            "error / traceback columns of the run table",
            file=sys.stderr,
        )
        return 1
    return 0
