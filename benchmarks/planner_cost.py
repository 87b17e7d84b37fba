"""The planner's cost model against what runs really cost: predicted and measured CPU seconds per (L, Sigma).

    python benchmarks/planner_cost.py RESULTS_DIR [RESULTS_DIR ...] --json benchmarks/planner_cost.json \
        [--write-calibration]

For every run that recorded its CPU time (``cpu_seconds``, the worker's process time over the task), the
engine's cost model (:class:`grainshear.study.planner.EngineRunCost`, the study's dt_factor and finish)
predicts the CPU seconds of its driven stage from the run's own value and censoring, so the comparison tests
the cost model alone (not the scaling form that the planner also predicts values from). Per (L, Sigma) and per
L: runs, measured and predicted core-seconds, and their ratio; the preparations likewise. A ratio off by more
than 25 % is what the planner's calibration (``grainshear/data/cost_calibration.toml``) corrects:
``--write-calibration`` writes the measured ratio per L there (for the geometry measured, keeping the others'),
the sizes with fewer than ``--min-runs`` runs left out.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys

import numpy as np
import pandas as pd

from grainshear.engine.cost import load_cost_model
from grainshear.study.planner import EngineRunCost
from grainshear.study.planner.design import design_from_dict
from grainshear.sweep import load_preps, load_results


def _design_of(runs: pd.DataFrame):
    r = runs.iloc[0]
    params = {k[6:]: r[k] for k in runs.columns if k.startswith("param_") and pd.notna(r[k])}
    keep = {k: params[k] for k in ("strain_cap", "finish", "dt_factor", "placement") if k in params}
    return design_from_dict(
        {
            "geometry": r["geometry"],
            "dim": int(r["dim"]),
            "L": sorted({int(v) for v in runs.L}) + ([999] if runs.L.nunique() < 2 else []),
            "sigma": sorted({float(v) for v in runs.sigma}) + ([9.0] if runs.sigma.nunique() < 2 else []),
            "runs": 1,
            "params": keep,
        }
    )


def compare(dirs) -> dict:
    runs = pd.concat([load_results(d) for d in dirs], ignore_index=True)
    preps = pd.concat([load_preps(d) for d in dirs], ignore_index=True)
    runs = runs[runs.cpu_seconds.notna() & runs.status.isin(["ms", "strain_cap", "step_cap"])]
    if runs.empty:
        raise SystemExit("no run with a recorded CPU time (cpu_seconds) in these directories")
    design = _design_of(runs)
    cost = EngineRunCost(
        load_cost_model(), design.geometry, design.dim, design.dt_factor, design.finish, calibrated=False
    )
    value = design.observable
    pred = np.empty(len(runs))
    for i, r in enumerate(runs.itertuples()):
        pred[i] = float(
            cost.drive_seconds(int(r.L), float(r.sigma), [abs(getattr(r, value))], bool(r.censored))[0]
        )
    runs = runs.assign(predicted=pred)
    agg = {
        "runs": ("cpu_seconds", "size"),
        "measured": ("cpu_seconds", "sum"),
        "predicted": ("predicted", "sum"),
        "wall": ("task_seconds", "sum"),
    }
    points = runs.groupby(["L", "sigma"]).agg(**agg).reset_index()
    points["ratio"] = points.measured / points.predicted
    per_L = runs.groupby("L").agg(**agg)
    per_L["ratio"] = per_L.measured / per_L.predicted
    per_L["wall_over_cpu"] = per_L.wall / per_L.measured
    pp = (
        preps[preps.cpu_seconds.notna() & (preps.status == "ms")]
        if "cpu_seconds" in preps
        else preps.iloc[:0]
    )
    prep_rows = []
    for L, grp in pp.groupby("L"):
        # the median: a worker's first task also compiles the engine
        measured = float(grp.cpu_seconds.median())
        prep_rows.append({"L": int(L), "preps": len(grp), "measured_median": measured,
                          "predicted": float(cost.prepare_seconds(int(L))),
                          "ratio": measured / float(cost.prepare_seconds(int(L)))})  # fmt: skip
    return {
        "geometry": design.geometry,
        "dim": int(design.dim),
        "dirs": [os.path.basename(os.path.normpath(d)) for d in dirs],
        "cost_model": cost.source,
        "runs": int(len(runs)),
        "per_L": [{"L": int(L), **{k: float(v) for k, v in row.items()}} for L, row in per_L.iterrows()],
        "points": points.to_dict(orient="records"),
        "preparations": prep_rows,
        "total_ratio": float(runs.cpu_seconds.sum() / runs.predicted.sum()),
    }


def calibration_key(geometry: str, dim: int) -> str:
    """The key of a geometry in ``cost_calibration.toml`` (as :class:`EngineRunCost` reads it)."""
    return f"{geometry}{int(dim)}d" if geometry == "shear" else geometry


def write_calibration(out: dict, path: str, min_runs: int) -> dict:
    """Write the per-L ratios of ``out`` (from :func:`compare`) into the TOML file at ``path`` (other geometries'
    entries kept); returns the entry written."""
    import tomllib

    rows = [r for r in out["per_L"] if r["runs"] >= min_runs and math.isfinite(r["ratio"])]
    if not rows:
        raise SystemExit(f"no size has {min_runs} runs with a CPU time: nothing to calibrate")
    table = {}
    if os.path.isfile(path):
        with open(path, "rb") as fh:
            table = tomllib.load(fh)
    entry = {
        "L": [int(r["L"]) for r in rows],
        "ratio": [round(float(r["ratio"]), 3) for r in rows],
        "runs": [int(r["runs"]) for r in rows],
        "cpu_hours": round(sum(float(r["measured"]) for r in rows) / 3600, 3),
        "measured_on": ", ".join(out["dirs"]),
    }
    table[calibration_key(out["geometry"], out["dim"])] = entry
    lines = [
        "# The planner's cost model calibrated on measured CPU time: measured / predicted CPU seconds of a run's",
        "# driven stage per L (grainshear.study.planner.EngineRunCost interpolates in log L). Written by",
        "# `python benchmarks/planner_cost.py DIR... --write-calibration`; do not edit by hand.",
    ]
    import tomli_w

    body = tomli_w.dumps({key: table[key] for key in sorted(table)})
    tmp = path + ".tmp"
    with open(tmp, "w") as fh:
        fh.write("\n".join(lines) + "\n\n" + body)
    os.replace(tmp, path)
    return entry


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dirs", nargs="+", help="results directories whose runs recorded cpu_seconds")
    ap.add_argument("--json", help="write the comparison here")
    ap.add_argument(
        "--write-calibration",
        action="store_true",
        help="write the per-L ratios into grainshear/data/cost_calibration.toml (the planner then uses them)",
    )
    ap.add_argument("--min-runs", type=int, default=30, help="sizes with fewer runs are not calibrated (30)")
    args = ap.parse_args(argv)
    out = compare(args.dirs)
    print(f"{out['runs']} runs; the cost model: {out['cost_model']}")
    print(f"{'L':>4s} {'runs':>6s} {'CPU s':>10s} {'predicted':>10s} {'ratio':>6s} {'wall/CPU':>8s}")
    for r in out["per_L"]:
        print(f"{r['L']:4d} {int(r['runs']):6d} {r['measured']:10.1f} {r['predicted']:10.1f} {r['ratio']:6.2f} "
              f"{r['wall_over_cpu']:8.2f}")  # fmt: skip
    for r in out["preparations"]:
        print(f"  preparation L = {r['L']}: median {r['measured_median']:.2f} CPU s, predicted "
              f"{r['predicted']:.2f} ({r['ratio']:.2f}x; {r['preps']} preparations)")  # fmt: skip
    print(f"all runs: measured / predicted = {out['total_ratio']:.2f}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(
                out,
                fh,
                indent=1,
                default=lambda v: None if isinstance(v, float) and not math.isfinite(v) else v,
            )
            fh.write("\n")
    if args.write_calibration:
        path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "grainshear", "data")
        path = os.path.join(os.path.normpath(path), "cost_calibration.toml")
        entry = write_calibration(out, path, args.min_runs)
        print(f"wrote {os.path.relpath(path)}: ratio {entry['ratio']} at L = {entry['L']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
