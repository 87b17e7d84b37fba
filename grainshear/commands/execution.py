"""Where and how a command's sweeps run: the options ``grainshear sweep`` and ``grainshear reproduce`` share.

An embedded cluster (``--workers``), a running Dask scheduler (``--scheduler``) or Slurm jobs (``--slurm``,
``--slurm-jobs``, ``--slurm-option``); checkpoints and walltimes (``--checkpoint-every``,
``--handback-margin``); bundles of short runs (``--bundle-seconds``); the backend (``--backend``,
``--batch-size``, ``--device``); the dashboard. One home for their
arguments, their checks (bad input: :class:`~grainshear.errors.ParameterError`, exit status 2, before
anything is written) and the cluster they open.
"""

from __future__ import annotations

import contextlib
import signal
from typing import Any

from ..errors import ParameterError


def add_execution_arguments(p) -> None:
    """Add the execution options to the argparse parser ``p``."""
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
    p.add_argument(
        "--checkpoint-every",
        type=float,
        default=None,
        metavar="S",
        help="each running preparation or run saves its state every S seconds (> 0) under the sweep "
        "directory's checkpoints/ (on a cluster: a file system the workers share); a task started again "
        "after its worker died continues from it, bit for bit. Default: no checkpoints",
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
        "--backend",
        choices=("serial", "batched"),
        default="serial",
        help="serial (the numba engine, a task per run; default) or batched (the runs of a point driven "
        "together by NVIDIA Warp kernels, on a GPU when the worker has one, else its CPU; simple shear with "
        "the frozen floor, the damped finish and the single protocol; no --checkpoint-every or "
        "--bundle-seconds, but each finished run of a task is kept under DIR/checkpoints/batched until "
        "stored, so a killed task or sweep redoes only its unfinished runs; needs pip install "
        "'grainshear[batched]')",
    )
    p.add_argument(
        "--batch-size",
        type=int,
        default=None,
        metavar="N",
        help="with --backend batched: preparations (with all their runs) per task, default 1024",
    )
    p.add_argument(
        "--device",
        default=None,
        metavar="DEVICE",
        help="with --backend batched: the Warp device (cpu, cuda:0; default a GPU when there is one)",
    )
    p.add_argument(
        "--dashboard",
        action="store_true",
        help="serve the scheduler's dashboard (embedded cluster or --slurm) on http://127.0.0.1:8787",
    )


def check_execution_arguments(args) -> None:
    """Check the execution options of ``args`` (ParameterError naming the option and its range).

    Sets ``args.slurm_options`` (a dict for :func:`~grainshear.sweep.slurm.slurm_cluster`) and
    ``args.slurm_jobs`` (an int) when ``--slurm`` is given.
    """
    if args.workers is not None and args.workers < 1:
        raise ParameterError(f"--workers must be an integer >= 1 (got {args.workers})")
    if args.retries < 0:
        raise ParameterError(f"--retries must be an integer >= 0 (got {args.retries})")
    if args.checkpoint_every is not None and not args.checkpoint_every > 0:
        raise ParameterError(
            f"--checkpoint-every must be a number of seconds > 0 (got {args.checkpoint_every})"
        )
    if args.bundle_seconds is not None and not args.bundle_seconds > 0:
        raise ParameterError(f"--bundle-seconds must be a number of seconds > 0 (got {args.bundle_seconds})")
    if not args.handback_margin >= 0:
        raise ParameterError(
            f"--handback-margin must be a number of seconds >= 0 (got {args.handback_margin})"
        )
    if args.backend == "serial" and (args.batch_size is not None or args.device is not None):
        raise ParameterError("--batch-size and --device go with --backend batched")
    if args.batch_size is not None and args.batch_size < 1:
        raise ParameterError(f"--batch-size must be an integer >= 1 (got {args.batch_size})")
    if not args.slurm and (args.slurm_jobs is not None or args.slurm_option):
        raise ParameterError("--slurm-jobs and --slurm-option go with --slurm")
    if args.slurm:
        from ..sweep.slurm import parse_options

        args.slurm_options = parse_options(
            args.slurm_option
        )  # checked again, with the jobs, by slurm_cluster
        args.slurm_jobs = 1 if args.slurm_jobs is None else args.slurm_jobs
        if args.slurm_jobs < 1:
            raise ParameterError(f"--slurm-jobs must be an integer >= 1 (got {args.slurm_jobs})")


def sweep_options(args) -> dict[str, Any]:
    """The keyword arguments of :func:`~grainshear.sweep.run_sweep` that the execution options set."""
    return {
        "retries": args.retries,
        "checkpoint_every": args.checkpoint_every,
        "handback_margin": args.handback_margin,
        "bundle_seconds": args.bundle_seconds,
        "backend": args.backend,
        "batch_size": args.batch_size,
        "device": args.device,
    }


def execution_argv(args) -> list[str]:
    """The execution options of ``args`` as command-line words (to state the command in a report)."""
    words: list[str] = []
    if args.workers:
        words += ["--workers", str(args.workers)]
    if args.scheduler:
        words += ["--scheduler", args.scheduler]
    if args.slurm:
        words += ["--slurm"]
        if args.slurm_jobs is not None:
            words += ["--slurm-jobs", str(args.slurm_jobs)]
        words += [w for o in args.slurm_option for w in ("--slurm-option", o)]
    if args.retries != 2:
        words += ["--retries", str(args.retries)]
    for flag, value in (
        ("--checkpoint-every", args.checkpoint_every),
        ("--bundle-seconds", args.bundle_seconds),
    ):
        if value is not None:
            words += [flag, f"{value:g}"]
    if args.checkpoint_every is not None and args.handback_margin != 30.0:
        words += ["--handback-margin", f"{args.handback_margin:g}"]
    if args.backend != "serial":
        words += ["--backend", args.backend]
        if args.batch_size is not None:
            words += ["--batch-size", str(args.batch_size)]
        if args.device is not None:
            words += ["--device", args.device]
    if args.dashboard:
        words += ["--dashboard"]
    return words


@contextlib.contextmanager
def scheduler_for(args):
    """Yield what the sweeps' ``scheduler`` argument should be: the ``--scheduler`` address, a Client of a
    Slurm cluster (``--slurm``; its jobs are cancelled on leaving) or None (the embedded cluster).

    With ``--slurm``, ``sbatch --test-only`` checks the job first: a refusal is bad input (ParameterError).
    """
    if not args.slurm:
        yield args.scheduler
        return
    from distributed import Client

    from ..sweep.slurm import slurm_cluster

    cluster = slurm_cluster(jobs=args.slurm_jobs, dashboard=args.dashboard, **args.slurm_options)
    client = None
    try:
        client = Client(cluster)
        yield client
    finally:
        if client is not None:
            client.close()
        cluster.close()  # cancels the worker jobs


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


@contextlib.contextmanager
def sigterm_interrupts():
    """Inside the block SIGTERM (a batch system ending the job, ``kill``) raises KeyboardInterrupt, as Ctrl-C
    does, so that a sweep stops cleanly and keeps its committed runs; the previous handler is restored on
    leaving."""
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
