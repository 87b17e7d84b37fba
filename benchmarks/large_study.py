"""The large study (docs/results/large): merge what has been run, fit, report, and the planner's look.

    python benchmarks/large_study.py --work WORK [--extra RESULTS_DIR ...] [--bootstrap 200]

``--study shear2d-specprep`` does the same for the study with the spec's preparation (its own chunks, design,
``report-specprep/`` and ``tables-specprep/``; no medium runs: their preparations are the fast ones).

Folds into ``WORK/sweeps/shear2d`` (a results directory; merging is idempotent) the medium study's committed 2D
runs (docs/results/medium/runs/shear2d.csv.gz, with its study file), every committed chunk of the large
study (docs/results/large/runs/shear2d/part-*.csv.gz) and any ``--extra`` results directory (a batch still
running), then analyses the large study's whole design (docs/results/large/studies/shear2d.toml: the runs
still to come count as pending), writes the report into docs/results/large/report/ and the tables of the shape
of P(gamma_ms) and of the planner's prediction against what was achieved into docs/results/large/tables/.
A session that continues the study merges first (this script), then sweeps the next batch into
``WORK/sweeps/shear2d`` and, at its end, commits the new runs as a new chunk:
``grainshear export WORK/sweeps/shear2d --chunks docs/results/large/runs/shear2d``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

import numpy as np
import pandas as pd

from grainshear import __version__
from grainshear.analysis import ensemble_stats
from grainshear.analysis.shape import shape_crossover, shape_table
from grainshear.plots.shape import shape_figure
from grainshear.report import build_report
from grainshear.reproduce import more_data, source_revision
from grainshear.study import analyse_study, paper_values
from grainshear.study.chunks import chunk_files
from grainshear.study.merge import merge
from grainshear.study.planner import paper_errors
from grainshear.study.planner.lookahead import fisher_covariance
from grainshear.study.planner.truth import ScalingTruth, calibrate_crossover_g
from grainshear.sweep import SweepSpec, load_results

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LARGE = os.path.join(ROOT, "docs", "results", "large")
MEDIUM = os.path.join(ROOT, "docs", "results", "medium")
#: the large study's two studies: "shear2d" (the fast settings, merged with the medium study's runs) and
#: "shear2d-specprep" (the spec's preparation under the fast drive: studies/shear2d-specprep.toml says why);
#: each with its chunks (runs/NAME), its whole design (studies/NAME.toml), its report and its tables
STUDIES = {
    "shear2d": {"medium": True, "report": "report", "tables": "tables"},
    "shear2d-specprep": {"medium": False, "report": "report-specprep", "tables": "tables-specprep"},
}


def predicted_vs_achieved(fit, runs: pd.DataFrame) -> pd.DataFrame:
    """The planner's linearised sd of (Sigma_c, nu, beta/nu) for the design as it stands (the runs counted per
    point, their uncensored fractions), at the fit's own values and g calibrated on the points, beside the
    fit's achieved errors and 95 % intervals."""
    pts = ensemble_stats(runs)
    A, w, _chi2, _n = calibrate_crossover_g(pts, fit.sigma_c, fit.nu, fit.beta_over_nu, uncensored_only=False)
    truth = ScalingTruth(sigma_c=fit.sigma_c, nu=fit.nu, beta_over_nu=fit.beta_over_nu, amplitude=A, width=w)
    counts = runs.groupby(["L", "sigma"]).agg(n=("censored", "size"), c=("censored", "mean")).reset_index()
    counts["p"] = 1.0 - counts["c"].astype(float)
    rows = []
    for b_sd, label in ((0.0, "no correction"), (2.0, "a possible correction (b sd 2)")):
        cov = fisher_covariance(truth, counts, X_max=float(fit.X_max), L_min=float(fit.L_min or 0), b_sd=b_sd)
        for i, k in enumerate(("sigma_c", "nu", "beta_over_nu")):
            ci = fit.ci95.get(k)
            rows.append({"parameter": k, "prediction": label, "predicted_sd": math.sqrt(cov[i, i]),
                         "achieved_err": float(getattr(fit, f"{k}_err")),
                         "achieved_ci95": None if ci is None else [float(v) for v in ci]})  # fmt: skip
    return pd.DataFrame(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", required=True, help="a folder outside the checkout for the merged results")
    ap.add_argument("--extra", nargs="*", default=[], help="results directories of batches not yet committed")
    ap.add_argument("--bootstrap", type=int, default=200)
    ap.add_argument("--study", choices=sorted(STUDIES), default="shear2d")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    name, where = args.study, STUDIES[args.study]
    dest = os.path.join(args.work, "sweeps", name)
    if where["medium"]:
        s = merge(dest, [os.path.join(MEDIUM, "runs", "shear2d.csv.gz")],
                  study=os.path.join(MEDIUM, "studies", "shear2d.toml"))  # fmt: skip
        print(f"medium: {s.added} added, {s.present} already there")
    chunks = os.path.join(LARGE, "runs", name)
    sources = ([chunks] if chunk_files(chunks) else []) + list(args.extra)
    if sources:
        s = merge(dest, sources)
        print(
            f"large: {s.added} added, {s.present} already there ({', '.join(x['name'] for x in s.sources)})"
        )
    spec = SweepSpec.from_toml(os.path.join(LARGE, "studies", f"{name}.toml"))
    a = analyse_study(spec, dest, "shear2d", n_bootstrap=args.bootstrap)
    plan = {"shear2d": more_data(spec, dest)}
    rep = build_report(
        {"shear2d": a},
        os.path.join(LARGE, where["report"]),
        scale="large",
        command=f"python benchmarks/large_study.py --work WORK --study {name}"
        + "".join(" --extra DIR" for _ in args.extra),
        version=__version__,
        revision=source_revision(),
        paper=paper_values(),
        started=t0,
        study_dir=LARGE,
        plan=plan,
    )
    print(f"report: {os.path.relpath(rep.index_html, ROOT)}")
    tables = os.path.join(LARGE, where["tables"])
    os.makedirs(tables, exist_ok=True)
    runs = load_results(dest, params=False)
    shape = shape_table(runs)
    shape.to_csv(os.path.join(tables, "shape.csv"), index=False)
    shape_crossover(shape).to_csv(os.path.join(tables, "shape_crossover.csv"), index=False)
    shape_figure(shape, os.path.join(LARGE, where["report"], "figures", "shape_q10"))
    summary = {"runs": int(len(runs)), "per_L": {str(k): int(v) for k, v in runs.groupby("L").size().items()},
               "cpu_hours": float(pd.to_numeric(runs.get("cpu_seconds"), errors="coerce").sum() / 3600.0),
               "plan": plan["shear2d"], "paper_errors": paper_errors("shear", 2)}  # fmt: skip
    if a.fit is not None:
        pva = predicted_vs_achieved(a.fit, a.runs)
        pva.to_csv(os.path.join(tables, "predicted_vs_achieved.csv"), index=False)
        summary["fit"] = {k: float(getattr(a.fit, k)) for k in ("sigma_c", "nu", "beta_over_nu")}
        summary["fit_err"] = {k: float(getattr(a.fit, f"{k}_err")) for k in ("sigma_c", "nu", "beta_over_nu")}
        summary["fit_ci95"] = {k: [float(v) for v in a.fit.ci95[k]] for k in ("sigma_c", "nu", "beta_over_nu")
                               if a.fit.ci95.get(k) is not None}  # fmt: skip
        print(pva.to_string())
    else:
        print(f"no fit: {a.fit_error}")
    with open(os.path.join(tables, "summary.json"), "w") as fh:
        json.dump(
            summary,
            fh,
            indent=1,
            default=lambda v: None if isinstance(v, float) and not np.isfinite(v) else v,
        )
        fh.write("\n")
    print(json.dumps(summary, indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
