"""Where a sweep's work runs: an embedded LocalCluster on loopback, or a Dask scheduler given by address.

The embedded cluster has one single-threaded worker process per core (the engine's kernels are serial), and
listens on 127.0.0.1 only; its dashboard is off unless asked for, and then on loopback too.
"""

from __future__ import annotations

import logging
import os
from contextlib import contextmanager
from typing import Any


def default_workers() -> int:
    """One worker per core this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def local_cluster(n_workers: int, dashboard: bool = False):
    """A LocalCluster of ``n_workers`` single-threaded worker processes listening on 127.0.0.1 only.

    Parameters
    ----------
    n_workers : int >= 1.
    dashboard : bool, serve the scheduler's dashboard on http://127.0.0.1:8787 (a free port if taken);
        otherwise no dashboard (the scheduler's HTTP health endpoint takes a free loopback port).
    """
    from distributed import LocalCluster

    kwargs: dict[str, Any] = {}
    if dashboard:
        kwargs["dashboard_address"] = "127.0.0.1:8787"
    else:
        kwargs["dashboard_address"] = None
        kwargs["scheduler_kwargs"] = {"dashboard_address": "127.0.0.1:0"}
    with scheduler_routes():
        return LocalCluster(
            n_workers=int(n_workers),
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            silence_logs=logging.WARNING,
            **kwargs,
        )


@contextmanager
def scheduler_routes():
    """Start a scheduler in this block with a copy of Dask's HTTP routes, less the missing-bokeh page.

    A scheduler whose dashboard is asked for while bokeh is absent appends that page to the routes list of
    Dask's config in place, so every later scheduler of the process would serve it at /status, dashboard or
    not; with a copy that append stays in the block (and without a dashboard no page is routed).
    """
    import dask

    key = "distributed.scheduler.http.routes"
    routes = [r for r in dask.config.get(key) if r != "distributed.http.scheduler.missing_bokeh"]
    with dask.config.set({key: routes}):
        yield


@contextmanager
def connected(workers=None, scheduler=None, dashboard: bool = False):
    """A ``distributed.Client``: to ``scheduler`` (an address), the caller's own Client passed as
    ``scheduler``, or to a new :func:`local_cluster` of ``workers`` processes; closed (with the cluster) on
    exit unless it was the caller's."""
    from distributed import Client

    if scheduler is not None and not isinstance(scheduler, str):  # a Client of the caller's
        yield scheduler
        return
    cluster = None
    if scheduler is None:
        cluster = local_cluster(workers or default_workers(), dashboard)
        client = Client(cluster)
    else:
        client = Client(scheduler, timeout="30s")
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            # a worker still inside compiled code when the sweep ends is killed after the nanny's grace period;
            # its warning says nothing the user must act on (the runs are stored), so it is not printed
            nanny = logging.getLogger("distributed.nanny")
            level = nanny.level
            nanny.setLevel(logging.ERROR)
            try:
                cluster.close()
            finally:
                nanny.setLevel(level)
