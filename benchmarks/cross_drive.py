"""Which half of the fast settings moves gamma_ms: the preparation or the drive (issue 28).

The fast-settings validation (``benchmarks/fast_validation.py``) found the fast settings' <gamma_ms> about 20 %
above the spec's at 2D L = 20. The fast settings change both halves of a run: the preparation (pushed placement
at phi0 0.6, FIRE from a residual of 1, dt_factor 0.4) and the drive (dt_factor 0.4, the FIRE finish). This
script crosses them on the same packings: each stored preparation of one validation sweep is driven again with
the other sweep's drive settings (``dt_factor``, ``finish``), at the same Sigma and seed. Paired by seed with the
runs the sweep already holds, the difference isolates the drive; the difference between the two preparations
under one drive isolates the preparation.

    python benchmarks/cross_drive.py --out ~/runs/fastval [--L 20] [--sigma 0.10] [--workers 1] \\
        [--json benchmarks/cross_drive.json]

``--out`` is the validation's directory (its ``spec`` and ``fast`` sweeps). The crossed runs are written, one
line per run as it ends, to ``OUT/cross/<prep>-prep_<drive>-drive.csv``; a stopped script resumes where it
stopped. Cost at L = 20, Sigma = 0.10: the spec's preparations under the fast drive about 2 CPU s a run, the
fast preparations under the spec's drive about 10.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sqlite3
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pandas as pd
from ensembles import compare_point, write_json
from scipy import stats

from grainshear import __version__
from grainshear.model.state import Packing
from grainshear.params import params_from_dict
from grainshear.protocols.shear_to_ms import shear_to_ms
from grainshear.sweep import load_results

#: the fields of a run that belong to its drive (the rest of the fast settings act on the preparation)
DRIVE = ("dt_factor", "finish")
COLUMNS = ["seed", "gamma_ms", "censored", "steps", "cpu_seconds"]


def _preps(sweep: str, L: int) -> pd.DataFrame:
    with sqlite3.connect(os.path.join(sweep, "sweep.sqlite")) as con:
        return pd.read_sql(
            "select seed, packing_file from preps where L = ? and packing_file is not null order by seed",
            con, params=(int(L),),
        )  # fmt: skip


def _params(sweep: str, L: int, sigma: float) -> dict:
    with sqlite3.connect(os.path.join(sweep, "sweep.sqlite")) as con:
        rows = con.execute("select params from tasks where L = ? and abs(sigma - ?) < 1e-12", (int(L), sigma))
        return json.loads(next(rows)[0])


def _drive(job):
    path, params, seed = job
    t0 = time.process_time()
    res = shear_to_ms(Packing.from_npz(path), params_from_dict(params), seed=seed)
    return [seed, float(res.gamma_ms), bool(res.censored), int(res.steps), time.process_time() - t0]


def cross(out: str, prep: str, drive: str, L: int, sigma: float, workers: int) -> str:
    """Drive the preparations of sweep ``prep`` with the drive settings of sweep ``drive``; the CSV's path."""
    src, other = os.path.join(out, prep), os.path.join(out, drive)
    params = _params(src, L, sigma)
    params.update({k: _params(other, L, sigma)[k] for k in DRIVE})
    csv = os.path.join(out, "cross", f"{prep}-prep_{drive}-drive_L{L}_sigma{sigma:g}.csv")
    os.makedirs(os.path.dirname(csv), exist_ok=True)
    done = set(pd.read_csv(csv).seed) if os.path.isfile(csv) else set()
    if not done:
        with open(csv, "w") as fh:
            fh.write(",".join(COLUMNS) + "\n")
    jobs = [(os.path.join(src, r.packing_file), params, int(r.seed)) for r in _preps(src, L).itertuples()
            if int(r.seed) not in done]  # fmt: skip
    print(f"{prep} preparations, {drive} drive: {len(done)} done, {len(jobs)} to run", flush=True)
    with ProcessPoolExecutor(max_workers=workers) as pool:
        for i, row in enumerate(pool.map(_drive, jobs), 1):
            with open(csv, "a") as fh:
                fh.write(",".join(str(x) for x in row) + "\n")
            if i % 20 == 0 or i == len(jobs):
                print(f"  {i}/{len(jobs)}", flush=True)
    return csv


def _frame(df: pd.DataFrame) -> pd.DataFrame:
    return df.assign(wall_seconds=df.get("cpu_seconds", np.nan))[["seed", "gamma_ms", "censored", "steps",
                                                                  "wall_seconds"]]  # fmt: skip


def paired(a: pd.DataFrame, b: pd.DataFrame) -> dict:
    """The seed-by-seed comparison of two ensembles on the same packings (uncensored pairs)."""
    m = a.merge(b, on="seed", suffixes=("_a", "_b"))
    m = m[~m.censored_a & ~m.censored_b]
    d = m.gamma_ms_b.to_numpy(float) - m.gamma_ms_a.to_numpy(float)
    rel = np.abs(d) / np.maximum(np.abs(m.gamma_ms_a.to_numpy(float)), 1e-12)
    return {
        "pairs": int(len(d)),
        "mean_difference": float(d.mean()),
        "mean_difference_err": float(d.std(ddof=1) / math.sqrt(len(d))) if len(d) > 1 else None,
        "ratio_of_means": float(m.gamma_ms_b.mean() / m.gamma_ms_a.mean()),
        "same_to_1e-3": int((rel < 1e-3).sum()),
        "wilcoxon_p": float(stats.wilcoxon(d).pvalue) if np.any(d != 0) else 1.0,
    }


def analyse(out: str, L: int, sigma: float) -> dict:
    runs = {}
    for s in ("spec", "fast"):
        r = load_results(os.path.join(out, s))
        r = r[(r.L == L) & (np.abs(r.sigma - sigma) < 1e-12) & (r.status != "failed")]
        runs[(s, s)] = _frame(r.assign(cpu_seconds=r.get("cpu_seconds", r.wall_seconds)))
    for prep, drive in (("spec", "fast"), ("fast", "spec")):
        csv = os.path.join(out, "cross", f"{prep}-prep_{drive}-drive_L{L}_sigma{sigma:g}.csv")
        if os.path.isfile(csv):
            runs[(prep, drive)] = _frame(pd.read_csv(csv))
    res = {"version": __version__, "L": L, "sigma": sigma, "ensembles": {}, "comparisons": []}
    for (prep, drive), df in runs.items():
        res["ensembles"][f"{prep} preparation, {drive} drive"] = {
            "n": int(len(df)), "mean": float(df.gamma_ms.mean()), "censored": int(df.censored.sum()),
            "cpu_s_per_run": float(df.wall_seconds.mean()),
        }  # fmt: skip

    def cmp(what, a, b, same_packings):
        if a in runs and b in runs:
            c = {
                "what": what,
                "a": "{} preparation, {} drive".format(*a),
                "b": "{} preparation, {} drive".format(*b),
                **{
                    k: v
                    for k, v in compare_point(runs[a], runs[b], "gamma_ms").items()
                    if k not in ("ref", "alt")
                },
            }
            if same_packings:
                c["paired"] = paired(runs[a], runs[b])
            res["comparisons"].append(c)  # fmt: skip

    cmp("the drive, on the spec's packings", ("spec", "spec"), ("spec", "fast"), True)
    cmp("the drive, on the fast packings", ("fast", "spec"), ("fast", "fast"), True)
    cmp("the preparation, under the spec's drive", ("spec", "spec"), ("fast", "spec"), False)
    cmp("the preparation, under the fast drive", ("spec", "fast"), ("fast", "fast"), False)
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, help="the fast-settings validation's directory (spec/ and fast/)")
    ap.add_argument("--L", type=int, default=20)
    ap.add_argument("--sigma", type=float, default=0.10)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--only", choices=("spec-prep", "fast-prep"), help="run one of the two crossings")
    ap.add_argument("--analyse-only", action="store_true")
    ap.add_argument("--json")
    args = ap.parse_args(argv)
    if not args.analyse_only:
        for prep, drive in (("spec", "fast"), ("fast", "spec")):  # the cheap crossing first
            if args.only in (None, f"{prep}-prep"):
                cross(args.out, prep, drive, args.L, args.sigma, args.workers)
    res = analyse(args.out, args.L, args.sigma)
    for name, e in res["ensembles"].items():
        print(f"{name:40s} n {e['n']:4d}  <gamma_ms> {e['mean']:.4g}  censored {e['censored']}  "
              f"CPU s/run {e['cpu_s_per_run']:.3g}")  # fmt: skip
    for c in res["comparisons"]:
        line = f"{c['what']}: KS p {c['ks_p']:.2g}, AD p {c['ad_p']}, pull {c['mean_pull']:+.2f}"
        if "paired" in c:
            p = c["paired"]
            line += (f"; paired: {p['pairs']} pairs, mean difference {p['mean_difference']:+.3g} +- "
                     f"{p['mean_difference_err']:.2g}, {p['same_to_1e-3']} equal to 1e-3")  # fmt: skip
        print(line)
    write_json(args.json, res, allow_nan=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
