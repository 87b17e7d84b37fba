"""Ensemble validation of the larger time step: dt_factor 0.1 (the spec) against 0.4 and 0.6, each with its
own preparations, compared as ensembles (not run by run).

    python benchmarks/ensembles.py --out ~/runs/ensval [--runs 200] [--workers 2] [--json benchmarks/ensembles.json]
    python benchmarks/ensembles.py --out ~/runs/ensval --analyse-only --json benchmarks/ensembles.json

The points (issue "The cheapest faithful ensembles"):
- 2D simple shear, L = 10, 14, 20, Sigma = 0.08, 0.11, 0.13;
- 3D simple shear, L = 4, 6, Sigma = 0.08, 0.11;
- the riverbed, L = 20, 40, Sigma' = 0.40, 0.44 (around its onset at these L).
Every run uses the fast settings as they were when the validation started (``FAST``, pinned: the FIRE finish,
phi0 0.45 in 2D shear), strain cap 3 (riverbed: delta cap 50) and a step cap far above it, so that the same
strain censors a run at every dt. Each (geometry, dt) is one sweep in ``OUT/<geometry>-dt<dt>``: resumable, and
filled in rounds of 50, 100, 200 runs per point so that a stopped validation has balanced partial ensembles.

For every (geometry, L, Sigma) and each larger dt against 0.1 the JSON gives: n, the censored fraction, the
mean with its error (censored runs at the cap: the exponential MLE and the Kaplan-Meier restricted mean, both
from :mod:`grainshear.analysis.censored`), the two-sample Kolmogorov-Smirnov and Anderson-Darling p-values of the
values (censored runs enter at the cap, which both share), Fisher's exact p of the censored counts, and the
steps and CPU seconds per run; and per (geometry, L) the Sigma = 0 ensemble: phi_ms and z without rattlers
(mean +- SEM, KS p). A shift of one sign at every point is tested by a combined pull (the pulls of each L
averaged, the L combined by Stouffer's rule: conservative, since the points of one L share preparations). A
geometry *agrees* at a dt when no test of it, the combined pull included, rejects at the 1 % level after a
Bonferroni correction over that geometry's tests.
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
from scipy import stats

from grainshear import __version__
from grainshear.analysis.censored import censored_mean, km_restricted_mean
from grainshear.sweep import SweepSpec, load_results, run_sweep

#: the fast settings the validation runs with, pinned (they name the runs: a later ``fast_settings`` must
#: not change the ids of a validation that is resumed): the FIRE finish, and random sequential addition at
#: phi0 0.45 in 2D simple shear (0.3, the default, elsewhere)
FAST = {
    ("shear", 2): {"finish": "fire", "phi0": 0.45},
    ("shear", 3): {"finish": "fire"},
    ("riverbed", 2): {"finish": "fire"},
}
DT_REFERENCE = 0.1
DT_LARGER = (0.4, 0.6)
ROUNDS = (50, 100, 200)
ALPHA = 0.01

CASES = {
    "shear2d": {
        "geometry": "shear",
        "dim": 2,
        "L": [10, 14, 20],
        "sigma": [0.08, 0.11, 0.13],
        "cap": {"strain_cap": 3.0, "max_steps_shear": 2_000_000_000},
        "base_seed": 10_000,
    },
    "shear3d": {
        "geometry": "shear",
        "dim": 3,
        "L": [4, 6],
        "sigma": [0.08, 0.11],
        "cap": {"strain_cap": 3.0, "max_steps_shear": 2_000_000_000},
        "base_seed": 10_000,
    },
    "riverbed": {
        "geometry": "riverbed",
        "dim": 2,
        "L": [20, 40],
        "sigma": [0.40, 0.44],
        "cap": {"delta_cap": 50.0, "max_steps_shear": 2_000_000_000},
        "base_seed": 10_000,
    },
}


def study(case: str, dt: float, runs: int) -> SweepSpec:
    c = CASES[case]
    params = {
        **FAST[c["geometry"], c["dim"]],
        **c["cap"],
        "dt_factor": dt,
        "max_steps_prepare": 2_000_000_000,
    }
    data = {
        "name": f"ensval-{case}-dt{dt}",
        "geometry": c["geometry"],
        "L": c["L"],
        "sigma": c["sigma"],
        "runs": runs,
        "base_seed": c["base_seed"],
        "params": params,
    }
    if c["geometry"] != "riverbed":
        data["dim"] = c["dim"]
    return SweepSpec.from_dict(data)


def sweep_dir(out: str, case: str, dt: float) -> str:
    return os.path.join(out, f"{case}-dt{dt}")


def run_all(out: str, workers: int, cases, dts, rounds) -> None:
    for runs in rounds:
        for case in cases:
            for dt in dts:
                t0 = time.time()
                summary = run_sweep(study(case, dt, runs), sweep_dir(out, case, dt), workers=workers)
                print(
                    f"[{time.strftime('%H:%M:%S')}] {case} dt={dt} runs={runs}: {summary} "
                    f"({time.time() - t0:.0f} s)",
                    flush=True,
                )


def _frame(out: str, case: str, dt: float) -> pd.DataFrame | None:
    d = sweep_dir(out, case, dt)
    if not os.path.exists(os.path.join(d, "results.sqlite")) and not os.path.isdir(d):
        return None
    try:
        df = load_results(d, params=False)
    except Exception:  # noqa: BLE001 - a sweep not started yet
        return None
    df.attrs["failed"] = int((df.status == "failed").sum())
    return df[df.status != "failed"]


def _mean(values, censored) -> dict:
    # as the analysis does (grainshear.analysis.ensemble.clean_runs): a run whose plate slid back (value < 0)
    # is left out of the exponential and Kaplan-Meier means, and counted; the distribution tests keep it
    keep = values >= 0
    m, e, method = censored_mean(values[keep], censored[keep])
    km, km_e, _ = km_restricted_mean(values[keep], censored[keep])
    return {
        "mean": m,
        "err": e,
        "method": method,
        "km_mean": km,
        "km_err": km_e,
        "negative": int((~keep).sum()),
    }


def _fin(x):
    x = float(x)
    return None if not math.isfinite(x) else x


def _mean_pm(d: dict) -> str:
    """A point's mean +- its error, or n/a."""
    return f"{d['mean']:.4f}+-{d['err']:.4f}" if d["mean"] is not None else "n/a"


def compare_point(a: pd.DataFrame, b: pd.DataFrame, value: str) -> dict:
    va, vb = a[value].to_numpy(float), b[value].to_numpy(float)
    ca, cb = a.censored.to_numpy(bool), b.censored.to_numpy(bool)
    out = {}
    for tag, v, c, df in (("ref", va, ca, a), ("alt", vb, cb, b)):
        out[tag] = {
            "n": int(len(v)),
            "censored_fraction": float(c.mean()) if len(c) else None,
            **{k: (_fin(x) if isinstance(x, float) else x) for k, x in _mean(v, c).items()},
            "median_steps": float(np.median(df.steps)),
            "cpu_s_per_run": float(df.wall_seconds.mean()),
        }
    # censored runs stop at the cap give or take one check interval: they enter both tests at one common value
    top = float(np.nanmax(np.concatenate([va, vb])))
    ta, tb = np.where(ca, top, va), np.where(cb, top, vb)
    out["ks_p"] = float(stats.ks_2samp(ta, tb).pvalue)
    try:
        out["ad_p"] = float(
            stats.anderson_ksamp(
                [ta, tb], variant="midrank", method=stats.PermutationMethod(n_resamples=999, random_state=1)
            ).pvalue
        )
    except Exception:  # noqa: BLE001 - degenerate samples
        out["ad_p"] = None
    table = [[int(ca.sum()), int((~ca).sum())], [int(cb.sum()), int((~cb).sum())]]
    out["censored_fisher_p"] = float(stats.fisher_exact(table).pvalue)
    r, e = out["ref"], out["alt"]
    if r["mean"] is not None and e["mean"] is not None and r["err"] and e["err"]:
        out["mean_pull"] = (e["mean"] - r["mean"]) / math.hypot(r["err"], e["err"])
    else:
        out["mean_pull"] = None
    out["steps_ratio"] = e["median_steps"] / r["median_steps"] if r["median_steps"] else None
    return out


def compare_prep(a: pd.DataFrame, b: pd.DataFrame) -> dict:
    a = a.drop_duplicates("prep_id")
    b = b.drop_duplicates("prep_id")
    out = {}
    for col in ("init_phi_ms", "init_z_nr"):
        if col not in a or col not in b:
            continue
        xa, xb = a[col].dropna().to_numpy(float), b[col].dropna().to_numpy(float)
        out[col[5:]] = {
            "ref": [float(xa.mean()), float(xa.std(ddof=1) / math.sqrt(len(xa)))],
            "alt": [float(xb.mean()), float(xb.std(ddof=1) / math.sqrt(len(xb)))],
            "ks_p": float(stats.ks_2samp(xa, xb).pvalue),
            "n": [len(xa), len(xb)],
        }
    out["median_prepare_steps"] = [float(a.prepare_steps.median()), float(b.prepare_steps.median())]
    return out


def analyse(out: str, cases, dts) -> dict:
    result = {"version": __version__, "dt_reference": DT_REFERENCE, "alpha": ALPHA, "cases": {}}
    for case in cases:
        ref = _frame(out, case, DT_REFERENCE)
        if ref is None or ref.empty:
            continue
        value = "delta_ms" if CASES[case]["geometry"] == "riverbed" else "gamma_ms"
        entry = {"spec": {k: v for k, v in CASES[case].items() if k != "base_seed"}, "dt": {}}
        for dt in dts:
            alt = _frame(out, case, dt)
            if alt is None or alt.empty:
                continue
            points, preps, pvals = [], [], []
            for (L, s), a in ref.groupby(["L", "sigma"]):
                b = alt[(alt.L == L) & np.isclose(alt.sigma, s)]
                seeds = sorted(set(a.seed) & set(b.seed))
                a, b = a[a.seed.isin(seeds)], b[b.seed.isin(seeds)]
                if len(seeds) < 10:
                    continue
                p = {"L": int(L), "sigma": float(s), **compare_point(a, b, value)}
                points.append(p)
                pvals += [p["ks_p"], p["censored_fisher_p"]] + ([p["ad_p"]] if p["ad_p"] is not None else [])
            for L, a in ref.groupby("L"):
                b = alt[alt.L == L]
                seeds = sorted(set(a.seed) & set(b.seed))
                if len(seeds) < 10:
                    continue
                pr = {"L": int(L), **compare_prep(a[a.seed.isin(seeds)], b[b.seed.isin(seeds)])}
                preps.append(pr)
                pvals += [v["ks_p"] for k, v in pr.items() if isinstance(v, dict)]
            # a shift of the mean with one sign at every point is what a per-point test misses: the points of
            # one L share their preparations (correlated), those of different L do not. So average the pulls
            # of each L (its variance is then at most 1) and combine the L by Stouffer: conservative.
            by_L: dict[int, list[float]] = {}
            for p in points:
                if p["mean_pull"] is not None:
                    by_L.setdefault(p["L"], []).append(p["mean_pull"])
            z_L = [float(np.mean(v)) for v in by_L.values()]
            combined_pull = float(np.sum(z_L) / math.sqrt(len(z_L))) if z_L else None
            if combined_pull is not None:
                pvals.append(float(2 * stats.norm.sf(abs(combined_pull))))
            n_tests = len(pvals)
            min_p = min(pvals) if pvals else None
            ok = bool(pvals) and min_p * n_tests > ALPHA
            # the cost over the seeds both hold (a sweep may be further on at one dt)
            both = sorted(set(ref.seed) & set(alt.seed))
            r_, a_ = ref[ref.seed.isin(both)], alt[alt.seed.isin(both)]
            cost_ref = float(r_.steps.sum() + r_.drop_duplicates("prep_id").prepare_steps.sum())
            cost_alt = float(a_.steps.sum() + a_.drop_duplicates("prep_id").prepare_steps.sum())
            entry["dt"][str(dt)] = {
                "points": points,
                "sigma0": preps,
                "n_tests": n_tests,
                "min_p": min_p,
                "combined_pull": combined_pull,
                "agrees": ok,
                "total_steps_ratio": cost_alt / cost_ref if cost_ref else None,
            }
        result["cases"][case] = entry
    return result


def print_table(res: dict) -> None:
    for case, entry in res["cases"].items():
        for dt, e in entry["dt"].items():
            print(
                f"\n{case}, dt_factor {dt} against {res['dt_reference']}: agrees = {e['agrees']} "
                f"(min p {e['min_p']:.3g} over {e['n_tests']} tests; combined pull {e['combined_pull']:+.2f}), "
                f"steps ratio {e['total_steps_ratio']:.3f}"
            )
            print(
                f"{'L':>4} {'Sigma':>6} {'n':>5} {'mean ref':>18} {'mean alt':>18} {'pull':>6} "
                f"{'cens ref/alt':>12} {'KS p':>6} {'AD p':>6}"
            )
            for p in e["points"]:
                r, a = p["ref"], p["alt"]
                pull = f"{p['mean_pull']:+.2f}" if p["mean_pull"] is not None else "n/a"
                ad = f"{p['ad_p']:.3f}" if p["ad_p"] is not None else "n/a"
                print(
                    f"{p['L']:>4} {p['sigma']:>6.3f} {r['n']:>5} {_mean_pm(r):>18} {_mean_pm(a):>18} {pull:>6} "
                    f"{r['censored_fraction']:.3f}/{a['censored_fraction']:.3f} {p['ks_p']:>6.3f} {ad:>6}"
                )
            for pr in e["sigma0"]:
                parts = [
                    f"{k} {v['ref'][0]:.4f}+-{v['ref'][1]:.4f} / {v['alt'][0]:.4f}+-{v['alt'][1]:.4f} "
                    f"(KS p {v['ks_p']:.3f})"
                    for k, v in pr.items()
                    if isinstance(v, dict)
                ]
                print(f"  Sigma = 0, L = {pr['L']}: " + "; ".join(parts))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, help="directory of the sweeps (outside the checkout)")
    ap.add_argument("--workers", type=int, default=os.cpu_count())
    ap.add_argument("--runs", type=int, default=ROUNDS[-1], help="runs per point of the last round")
    ap.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    ap.add_argument("--dt", nargs="+", type=float, default=list(DT_LARGER))
    ap.add_argument("--analyse-only", action="store_true")
    ap.add_argument("--json", help="write the comparison here")
    args = ap.parse_args(argv)
    out = os.path.expanduser(args.out)
    rounds = [r for r in ROUNDS if r < args.runs] + [args.runs]
    if not args.analyse_only:
        run_all(out, args.workers, args.cases, [DT_REFERENCE, *args.dt], rounds)
    res = analyse(out, args.cases, args.dt)
    print_table(res)
    write_json(args.json, res)
    return 0


def write_json(path: str | None, res: dict, allow_nan: bool = False) -> None:
    """Write ``res`` to ``path`` (nothing when None), indented, with a final newline."""
    if path:
        with open(path, "w") as fh:
            json.dump(res, fh, indent=1, allow_nan=allow_nan)
            fh.write("\n")


if __name__ == "__main__":
    sys.exit(main())
