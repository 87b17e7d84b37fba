"""``grainshear status``: per-point counts and cost of a sweep's results directory (safe while it runs).

grainshear status runs/tiny-2d
grainshear status runs/tiny-2d --json
"""

from __future__ import annotations

import json
import os

from ..errors import ParameterError
from ..status import RunStatus
from .args import add_json_flag

#: the count column of runs whose preparation never reached MS (not censored: counted apart)
PREP_CAP = RunStatus.PREPARE_CAP.value


#: the line of ``grainshear --help`` that names ``grainshear status``
SUMMARY = "per-point counts and cost of a sweep directory"


def add_arguments(p) -> None:
    p.add_argument("dir", metavar="DIR", help="a sweep's --out directory")
    add_json_flag(p, "print one JSON object instead of tables")


def _table(df, columns, formats) -> str:
    cells = [
        [formats.get(c, "{}").format(v) for c, v in zip(columns, row)]
        for row in df[list(columns)].itertuples(index=False)
    ]
    widths = [max(len(c), *(len(r[i]) for r in cells)) if cells else len(c) for i, c in enumerate(columns)]
    lines = ["  ".join(c.rjust(w) for c, w in zip(columns, widths))]
    lines += ["  ".join(v.rjust(w) for v, w in zip(r, widths)) for r in cells]
    return "\n".join(lines)


def run(args) -> int:
    from ..sweep import point_summary, prep_summary, running_sweep
    from ..sweep.layout import db_path

    if not os.path.isfile(db_path(args.dir)):
        raise ParameterError(
            f"{args.dir!r} holds no sweep store ({os.path.basename(db_path(args.dir))}); "
            "give the --out directory of a sweep"
        )
    points = point_summary(args.dir)  # a store that cannot be read: StoreError, exit 2
    preps = prep_summary(args.dir)
    holder = running_sweep(args.dir)
    tot = {
        k: int(points[k].sum()) if len(points) else 0
        for k in ("runs", "done", "censored", "prepare_cap", "failed", "pending")
    }
    run_s = float(points["cpu_seconds"].sum()) if len(points) else 0.0
    prep_s = float(preps["cpu_seconds"].sum()) if len(preps) else 0.0
    run_wall = float(points["task_seconds"].sum()) if len(points) else 0.0
    prep_wall = float(preps["task_seconds"].sum()) if len(preps) else 0.0
    n_cpu = (int(points["cpu_runs"].sum()) if len(points) else 0) + (
        int(preps["cpu_preps"].sum()) if len(preps) else 0
    )
    n_tasks = tot["done"] + tot["failed"] + (int((preps["preps"]).sum()) if len(preps) else 0)
    if args.json:
        print(
            json.dumps(
                {
                    "dir": args.dir,
                    "running": holder,
                    **tot,
                    "run_cpu_seconds": run_s,
                    "prep_cpu_seconds": prep_s,
                    "run_task_seconds": run_wall,
                    "prep_task_seconds": prep_wall,
                    "points": points.to_dict(orient="records"),
                    "preparations": preps.to_dict(orient="records"),
                },
                default=float,
            )
        )
        return 0
    state = f"a sweep is running ({holder})" if holder else "no sweep running"
    print(
        f"{args.dir}: {tot['runs']} runs, {tot['done']} done ({tot['censored']} censored"
        f"{f', {tot[PREP_CAP]} prepare_cap' if tot[PREP_CAP] else ''}), {tot['failed']} "
        f"failed, {tot['pending']} pending; {state}"
    )
    if len(points):
        points = points.assign(
            cpu_s_per_run=points.cpu_seconds / points.cpu_runs.where(points.cpu_runs > 0),
            wall_s_per_run=points.task_seconds / points.done.where(points.done > 0),
        )
        print()
        print(
            _table(
                points,
                (
                    "geometry",
                    "dim",
                    "L",
                    "sigma",
                    "runs",
                    "done",
                    "censored",
                    "prepare_cap",
                    "failed",
                    "pending",
                    "steps",
                    "cpu_seconds",
                    "cpu_s_per_run",
                    "wall_s_per_run",
                ),
                {
                    "sigma": "{:g}",
                    "cpu_seconds": "{:.1f}",
                    "cpu_s_per_run": "{:.3g}",
                    "wall_s_per_run": "{:.3g}",
                },
            )
        )
    if len(preps):
        print()
        print("Sigma = 0 preparations (one per L and seed, shared by every Sigma):")
        print(
            _table(
                preps,
                (
                    "geometry",
                    "dim",
                    "L",
                    "preps",
                    "done",
                    "prepare_cap",
                    "failed",
                    "steps",
                    "cpu_seconds",
                    "task_seconds",
                ),
                {"cpu_seconds": "{:.1f}", "task_seconds": "{:.1f}"},
            )
        )
    print()
    print(
        f"cost: {run_s + prep_s:.1f} CPU seconds ({run_s:.1f} runs, {prep_s:.1f} preparations), "
        f"{run_wall + prep_wall:.1f} seconds of task wall time"
    )
    if n_cpu < n_tasks:
        print(
            f"  {n_tasks - n_cpu} of {n_tasks} tasks were made before CPU time was recorded: "
            "their cost is in the wall time only"
        )
    return 0
