"""A sweep's workers as Slurm jobs: a dask-jobqueue ``SLURMCluster`` kept at a fixed number of worker jobs.

Each job runs one Dask worker process with one thread (the engine's kernels are serial); the sweep's own
process hosts the scheduler and writes the store, so the compute nodes need no shared file system (only the
worker logs, if ``log_directory`` is set, are written there). The cluster adapts to exactly ``jobs`` jobs:
a job that ends (cancelled with ``scancel``, preempted, killed at its walltime, retired at its lifetime) is
replaced by a new submission, and the tasks it held run again elsewhere.

Lifetime and walltime: each worker is started with ``--lifetime`` (walltime minus a margin, default the
smaller of 5 minutes and a fifth of the walltime) and ``--lifetime-stagger`` (half the margin, or half the
lifetime if that is shorter), so that it leaves the scheduler cleanly before Slurm kills its job; its job is
then cancelled and replaced, and a run still executing on it is run again on another worker. Choose a walltime several times longer than one run, and a margin longer than one run.

From a notebook::

    from distributed import Client
    from grainshear.sweep import run_sweep
    from grainshear.sweep.slurm import slurm_cluster

    cluster = slurm_cluster(jobs=20, walltime="02:00:00", queue="short", memory="4GiB")
    with Client(cluster) as client:
        run_sweep("study.toml", "runs/big", scheduler=client)
    cluster.close()  # cancels the jobs
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
from typing import Any

from ..errors import ParameterError
from .cluster import scheduler_routes

#: the options of :func:`slurm_cluster` (``--slurm-option KEY=VALUE``); ``partition`` is another name of
#: ``queue``; ``job_extra_directives`` may be given several times (one ``#SBATCH`` line each)
OPTIONS = (
    "account",
    "cores",
    "interface",
    "job_extra_directives",
    "lifetime_margin",
    "local_directory",
    "log_directory",
    "memory",
    "partition",
    "python",
    "queue",
    "walltime",
)
#: the walltime when neither the caller nor the dask-jobqueue configuration names one
DEFAULT_WALLTIME = "00:30:00"
#: the memory of a job (and the worker's memory limit) when neither the caller nor the configuration names one
DEFAULT_MEMORY = "2GiB"
#: the name of the worker jobs in ``squeue``
JOB_NAME = "grainshear-worker"
#: the most seconds of the default lifetime margin
MAX_DEFAULT_MARGIN = 300

_WALLTIME_FORMS = "minutes, minutes:seconds, hours:minutes:seconds, days-hours, days-hours:minutes or days-hours:minutes:seconds"
_WALLTIME = re.compile(r"^(?:(\d+)-(\d+)(?::(\d+)(?::(\d+))?)?|(\d+)(?::(\d+)(?::(\d+))?)?)$")


def parse_walltime(text: str, name: str = "walltime") -> int:
    """Seconds of a Slurm time limit (``sbatch -t``): ``"30"`` (minutes), ``"30:00"``, ``"01:30:00"``,
    ``"1-12"`` (days-hours), ``"1-12:30"``, ``"1-12:30:00"``.

    Parameters
    ----------
    text : str, the time in one of Slurm's forms.
    name : str, the parameter's name in the error message.

    Returns
    -------
    int, seconds (> 0).

    Raises
    ------
    ParameterError : not one of those forms, or zero.

    >>> parse_walltime("01:30:00"), parse_walltime("45"), parse_walltime("1-00:00:00")
    (5400, 2700, 86400)
    """
    m = _WALLTIME.match(str(text).strip())
    if m is None:
        raise ParameterError(f"{name} must be a Slurm time: {_WALLTIME_FORMS} (got {text!r})")
    days, d_hours, d_minutes, d_seconds, minutes, m_seconds, h_seconds = m.groups()
    if days is not None:
        seconds = int(days) * 86400 + int(d_hours) * 3600 + int(d_minutes or 0) * 60 + int(d_seconds or 0)
    elif h_seconds is not None:  # hours:minutes:seconds
        seconds = int(minutes) * 3600 + int(m_seconds) * 60 + int(h_seconds)
    else:
        seconds = int(minutes) * 60 + int(m_seconds or 0)
    if seconds <= 0:
        raise ParameterError(f"{name} must be longer than zero (got {text!r})")
    return seconds


def worker_lifetime(walltime_s: int, margin_s: int | None = None) -> tuple[int, int]:
    """The ``--lifetime`` and ``--lifetime-stagger`` of a worker in a job of ``walltime_s`` seconds.

    Parameters
    ----------
    walltime_s : int, the job's time limit, s.
    margin_s : int or None, how long before the walltime the worker leaves, s (default: the smaller of
        5 minutes and a fifth of the walltime); it must be shorter than the walltime.

    Returns
    -------
    (lifetime, stagger) : ints, s: ``walltime - margin`` and half the smaller of the margin and that lifetime.
        Dask draws each worker's time uniformly in ``lifetime +- stagger``, so the worker leaves after at
        least half its lifetime and at least half the margin before the walltime (between 1.5 and 0.5
        margins before it, with the default margin).

    >>> worker_lifetime(3600), worker_lifetime(600), worker_lifetime(3600, 600), worker_lifetime(60, 45)
    ((3300, 150), (480, 60), (3000, 300), (15, 7))
    """
    if margin_s is None:
        margin_s = min(MAX_DEFAULT_MARGIN, walltime_s // 5)
    if not 0 < margin_s < walltime_s:
        raise ParameterError(
            f"lifetime_margin must be longer than zero and shorter than the walltime ({walltime_s} s); "
            f"got {margin_s} s"
        )
    lifetime = walltime_s - margin_s
    return lifetime, min(margin_s, lifetime) // 2


def _allowed() -> str:
    return ", ".join(OPTIONS)


def parse_options(pairs) -> dict[str, Any]:
    """The options of :func:`slurm_cluster` from ``KEY=VALUE`` strings (``--slurm-option``).

    Keys may be spelled with ``-`` or ``_``; ``cores`` is read as an integer; ``job_extra_directives`` may be
    repeated (each value one ``#SBATCH`` line); any other key given twice is an error.

    Raises
    ------
    ParameterError : not ``KEY=VALUE``, a key not in :data:`OPTIONS`, a key given twice.

    >>> parse_options(["partition=short", "job-extra-directives=--qos=low", "cores=2"])
    {'queue': 'short', 'job_extra_directives': ['--qos=low'], 'cores': 2}
    """
    options: dict[str, Any] = {}
    for pair in pairs or ():
        key, sep, value = str(pair).partition("=")
        key = key.strip().replace("-", "_")
        if not sep or not key:
            raise ParameterError(f"--slurm-option must be KEY=VALUE, KEY one of {_allowed()} (got {pair!r})")
        if key not in OPTIONS:
            raise ParameterError(f"--slurm-option: unknown key {key!r}; allowed keys: {_allowed()}")
        if key == "partition":
            key = "queue"
        if key == "job_extra_directives":
            options.setdefault(key, []).append(value)
            continue
        if key in options:
            raise ParameterError(f"--slurm-option {key} given twice")
        if key == "cores":
            try:
                options[key] = int(value)
            except ValueError:
                raise ParameterError(
                    f"--slurm-option cores must be an integer >= 1 (got {value!r})"
                ) from None
        else:
            options[key] = value
    return options


def check_options(jobs: int, options: dict[str, Any]) -> dict[str, Any]:
    """Check the arguments of :func:`slurm_cluster` (before anything is submitted); return the options with
    ``partition`` renamed ``queue``.

    Raises
    ------
    ParameterError : ``jobs`` not an integer >= 1, an unknown option, ``cores`` not an integer >= 1,
        ``walltime`` or ``lifetime_margin`` not a Slurm time, the margin not shorter than the walltime.
    """
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ParameterError(f"jobs (--slurm-jobs) must be an integer >= 1 (got {jobs!r})")
    unknown = sorted(set(options) - set(OPTIONS))
    if unknown:
        raise ParameterError(f"unknown Slurm option {unknown[0]!r}; allowed: {_allowed()}")
    options = dict(options)
    if "partition" in options:
        if options.get("queue") is not None:
            raise ParameterError("give queue or partition (the same thing), not both")
        options["queue"] = options.pop("partition")
    cores = options.get("cores")
    if cores is not None and (isinstance(cores, bool) or not isinstance(cores, int) or cores < 1):
        raise ParameterError(f"cores must be an integer >= 1 (got {cores!r})")
    extra = options.get("job_extra_directives")
    if isinstance(extra, str):
        options["job_extra_directives"] = [extra]
    return options


def _config(key: str):
    import dask

    return dask.config.get(f"jobqueue.slurm.{key}", None)


def slurm_cluster(jobs: int = 1, walltime: str | None = None, *, dashboard: bool = False, **options):
    """A dask-jobqueue ``SLURMCluster`` of ``jobs`` worker jobs, each one single-threaded Dask worker,
    kept at ``jobs`` jobs (a job that ends is replaced).

    Parameters
    ----------
    jobs : int >= 1, the worker jobs to keep submitted (``cluster.adapt(minimum=jobs, maximum=jobs)``).
    walltime : str or None, each job's time limit in a Slurm form (``"01:00:00"``, ``"1-00:00:00"``;
        default the dask-jobqueue configuration's ``jobqueue.slurm.walltime``, else 30 minutes).
    dashboard : bool, serve the scheduler's dashboard on http://127.0.0.1:8787 (a free port if taken);
        otherwise its HTTP endpoint takes a free loopback port.
    **options : the keys of :data:`OPTIONS`; each left out takes the dask-jobqueue configuration's value
        (``~/.config/dask/jobqueue.yaml``), if any:

        - ``cores`` : int, CPUs booked per job (``--cpus-per-task``; default 1). The worker still runs one
          thread; more cores only satisfy a site's minimum, or bring memory that is given per core.
        - ``memory`` : str, memory per job (``--mem``) and the worker's memory limit, e.g. ``"4GiB"``
          (default 2 GiB).
        - ``queue`` or ``partition`` : str, the partition (``-p``).
        - ``account`` : str, the account to charge (``-A``).
        - ``job_extra_directives`` : list of str, more ``#SBATCH`` lines, e.g. ``["--qos=short"]``.
        - ``interface`` : str, the network interface of the scheduler and workers, e.g. ``"ib0"``.
        - ``log_directory`` : str, where the jobs write their stdout/stderr (default: Slurm's,
          ``slurm-<jobid>.out`` in the submitting directory).
        - ``local_directory`` : str, the workers' scratch directory on the compute nodes.
        - ``python`` : str, the Python of the jobs (default this interpreter, ``sys.executable``).
        - ``lifetime_margin`` : str, a Slurm time: how long before the walltime a worker leaves (see the
          module's docstring; default the smaller of 5 minutes and a fifth of the walltime).

    Returns
    -------
    dask_jobqueue.SLURMCluster, adapting; ``cluster.close()`` cancels its jobs.

    Raises
    ------
    ParameterError : an argument out of range (see :func:`check_options`), dask-jobqueue not installed,
        ``sbatch`` not on ``PATH``, or ``sbatch --test-only`` refusing the worker job (a wrong partition or
        account, more memory than a node has); nothing is submitted then.

    The jobs export ``PYTHONPATH`` if this process has it set, so that the workers import the same
    grainshear (a checkout) as the caller.
    """
    options = check_options(jobs, options)
    if walltime is None:
        walltime = _config("walltime") or DEFAULT_WALLTIME
    walltime_s = parse_walltime(walltime)
    margin = options.pop("lifetime_margin", None)
    margin_s = None if margin is None else parse_walltime(margin, "lifetime_margin")
    lifetime, stagger = worker_lifetime(walltime_s, margin_s)
    try:
        from dask_jobqueue import SLURMCluster
    except ImportError as exc:
        raise ParameterError(
            f"--slurm needs the dask-jobqueue package ({exc}): pip install 'grainshear[slurm]'"
        ) from None
    if shutil.which("sbatch") is None:
        raise ParameterError("--slurm needs Slurm's sbatch, squeue and scancel on PATH (sbatch not found)")

    kwargs: dict[str, Any] = {
        "cores": 1,  # the worker's threads: the engine is serial
        "processes": 1,
        "job_cpu": options.pop("cores", None) or _config("job-cpu") or 1,
        "memory": options.pop("memory", None) or _config("memory") or DEFAULT_MEMORY,
        "walltime": walltime,
        "job_name": JOB_NAME,
        "worker_extra_args": [
            *(_config("worker-extra-args") or []),
            "--lifetime",
            f"{lifetime}s",
            "--lifetime-stagger",
            f"{stagger}s",
        ],
        "scheduler_options": {"dashboard_address": "127.0.0.1:8787" if dashboard else "127.0.0.1:0"},
    }
    prologue = list(_config("job-script-prologue") or [])
    if os.environ.get("PYTHONPATH"):
        prologue.append(f"export PYTHONPATH={shlex.quote(os.environ['PYTHONPATH'])}")
    if prologue:
        kwargs["job_script_prologue"] = prologue
    kwargs.update((key, value) for key, value in options.items() if value is not None)

    with scheduler_routes():  # the missing-bokeh page of an earlier dashboard does not leak in
        cluster = SLURMCluster(**kwargs)
    try:
        _test_submission(cluster.job_script())
    except BaseException:
        cluster.close()
        raise
    cluster.adapt(minimum=jobs, maximum=jobs)
    return cluster


def _test_submission(script: str) -> None:
    """``sbatch --test-only`` on the worker job's script: Slurm's own check of the partition, account,
    memory and time limit, with nothing submitted."""
    try:
        proc = subprocess.run(
            ["sbatch", "--test-only"], input=script, capture_output=True, text=True, timeout=60
        )
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise ParameterError(f"--slurm: sbatch --test-only could not run: {exc}") from None
    if proc.returncode != 0:
        said = " ".join((proc.stderr or proc.stdout).split())
        raise ParameterError(
            f"--slurm: Slurm refuses the worker job (check --slurm-option queue/partition, account, memory, "
            f"cores, walltime): sbatch --test-only says: {said}"
        )
