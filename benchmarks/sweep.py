"""Sweep machinery benchmark: throughput with 1 and 2 workers on a batch of 2D L = 10 runs, and the per-run
overhead of scheduling and storing compared with the work itself.

    python benchmarks/sweep.py --json benchmarks/sweep.json
    python benchmarks/sweep.py --seeds 4 --sigma 0.1 0.12 --json /tmp/sweep.json

Each worker count gets its own warm LocalCluster (single-threaded worker processes, numba kernels loaded),
and the sweep is timed from ``run_sweep`` being called to its return: submission, the runs, storing every
row, closing the store; the cluster's start-up is not counted. Overhead per task is (wall time with 1 worker -
the summed in-task compute time) / number of tasks (preparations + runs); it is also compared with the same
tasks run one after another in this process without Dask or the store ("direct"). The figures depend on the
machine's other load, which the JSON records (load average before and after).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time


def _warm(dask_worker=None):
    """Import the engine and run one tiny preparation, so that numba's kernels are loaded before timing."""
    from grainshear.params import ShearParams
    from grainshear.protocols import prepare_packing, shear_to_ms
    from grainshear.sweep.tasks import measure_columns

    p = ShearParams(dim=2, L=4, sigma=0.1)
    r = shear_to_ms(prepare_packing(p, 0).packing, p, seed=0)
    measure_columns(r.final)
    return os.getpid()


def study_text(L: int, sigmas, seeds: int) -> str:
    return (
        f'name = "bench"\ndim = 2\nL = [{L}]\nsigma = [{", ".join(map(repr, sigmas))}]\nruns = {seeds}\n'
        "base_seed = 1000\n"
    )


def time_sweep(spec, n_workers: int, root: str) -> dict:
    from distributed import Client

    from grainshear.sweep import load_preps, load_results, local_cluster, run_sweep

    cluster = local_cluster(n_workers)
    client = Client(cluster)
    try:
        client.run(_warm)
        out = os.path.join(root, f"w{n_workers}")
        t0 = time.perf_counter()
        summary = run_sweep(spec, out, scheduler=client)
        wall = time.perf_counter() - t0
    finally:
        client.close()
        cluster.close()
    runs = load_results(out)
    preps = load_preps(out)
    compute = float(runs.task_seconds.sum() + preps.task_seconds.sum())
    n_tasks = len(runs) + len(preps)
    return {
        "workers": n_workers,
        "runs": len(runs),
        "preparations": len(preps),
        "failed": summary.failed,
        "wall_seconds": wall,
        "runs_per_second": len(runs) / wall,
        "compute_seconds": compute,
        "overhead_per_task_seconds": (wall * n_workers - compute) / n_tasks,
        "busy_fraction": compute / (wall * n_workers),
        "mean_run_seconds": float(runs.task_seconds.mean()),
        "mean_prep_seconds": float(preps.task_seconds.mean()),
    }


def time_direct(spec) -> dict:
    """The same preparations and runs, one after another in this process: no Dask, no store."""
    from grainshear.sweep.tasks import prepare_task, run_task

    _warm()
    t0 = time.perf_counter()
    preps = {}
    for p in spec.statepoints():
        if p.prep_id not in preps:
            preps[p.prep_id] = prepare_task(p.prep_params, p.seed, p.prep_id)
        run_task(preps[p.prep_id], p.params, p.seed, p.task_id, False)
    wall = time.perf_counter() - t0
    return {"wall_seconds": wall, "tasks": len(preps) + spec.n_runs}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--L", type=int, default=10)
    ap.add_argument("--sigma", type=float, nargs="+", default=[0.08, 0.1, 0.12, 0.14])
    ap.add_argument("--seeds", type=int, default=8, help="runs per Sigma (default 8)")
    ap.add_argument("--json", default=None, metavar="OUT", help="write the figures as JSON")
    args = ap.parse_args(argv)

    from grainshear.sweep import SweepSpec

    with tempfile.TemporaryDirectory() as root:
        path = os.path.join(root, "bench.toml")
        with open(path, "w") as fh:
            fh.write(study_text(args.L, args.sigma, args.seeds))
        spec = SweepSpec.from_toml(path)
        load_before = os.getloadavg()
        direct = time_direct(spec)
        one = time_sweep(spec, 1, root)
        two = time_sweep(spec, 2, root)
        load_after = os.getloadavg()
    speedup = two["runs_per_second"] / one["runs_per_second"]
    overhead = one["overhead_per_task_seconds"]
    vs_direct = (one["wall_seconds"] - direct["wall_seconds"]) / direct["tasks"]
    result = {
        "study": {"dim": 2, "L": args.L, "sigma": args.sigma, "seeds": args.seeds, "runs": spec.n_runs},
        "one_worker": one,
        "two_workers": two,
        "direct": direct,
        "speedup_2_vs_1": speedup,
        # the speedup had every task cost what it cost with one worker: what the machinery alone delivers
        "speedup_2_vs_1_same_task_cost": speedup * two["compute_seconds"] / one["compute_seconds"],
        "overhead_per_task_seconds": overhead,
        "overhead_fraction_of_1s_run": overhead / 1.0,
        "overhead_vs_direct_per_task_seconds": vs_direct,
        "targets": {"speedup_2_vs_1": ">= 1.8", "overhead_fraction_of_1s_run": "< 0.05"},
        "machine": {
            "cpus": os.cpu_count(),
            "platform": platform.platform(),
            "python": platform.python_version(),
            "loadavg_before": load_before,
            "loadavg_after": load_after,
        },
    }
    rows = [("direct (no Dask, no store)", direct["wall_seconds"], spec.n_runs / direct["wall_seconds"], "")]
    rows += [
        (
            f"sweep, {r['workers']} worker{'s' if r['workers'] > 1 else ''}",
            r["wall_seconds"],
            r["runs_per_second"],
            f"{r['overhead_per_task_seconds'] * 1e3:.1f}",
        )
        for r in (one, two)
    ]
    print(
        f"2D L = {args.L}: {spec.n_runs} runs ({len(args.sigma)} Sigma x {args.seeds} seeds) from "
        f"{args.seeds} preparations; mean run {one['mean_run_seconds']:.2f} s, "
        f"mean preparation {one['mean_prep_seconds']:.2f} s"
    )
    print(f"{'':28s} {'wall s':>8s} {'runs/s':>8s} {'overhead ms/task':>17s}")
    for name, wall, rate, ov in rows:
        print(f"{name:28s} {wall:8.2f} {rate:8.3f} {ov:>17s}")
    print(
        f"throughput 2 workers / 1 worker: {speedup:.2f} (target >= 1.8); workers busy "
        f"{one['busy_fraction'] * 100:.1f} % / {two['busy_fraction'] * 100:.1f} %"
    )
    print(
        f"the tasks themselves took {two['compute_seconds'] / one['compute_seconds']:.2f} x as long with 2 "
        f"workers; at equal task cost the speedup is {result['speedup_2_vs_1_same_task_cost']:.2f}"
    )
    print(
        f"machinery overhead per task: {overhead * 1e3:.1f} ms = {overhead * 100:.2f} % of a 1 s run "
        f"(target < 5 %); vs the direct loop: {vs_direct * 1e3:.1f} ms per task"
    )
    print(f"load average before/after: {load_before[0]:.2f} / {load_after[0]:.2f} on {os.cpu_count()} CPUs")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(result, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
