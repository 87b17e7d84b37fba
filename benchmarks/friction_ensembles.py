"""Ensemble validation of frictional grains with the FIRE finish and with the fast settings, against the
spec's settings (the damped finish at dt_factor 0.1), compared as ensembles (and seed by seed where the
packings are the same).

    python benchmarks/friction_ensembles.py --runs 200 [--workers 2] --json benchmarks/friction_ensembles.json
    python benchmarks/friction_ensembles.py --runs 4 --points 2d-s0.12-mu0.5 --json /tmp/smoke.json   # a smoke run

A file written before at the same seeds per point keeps its other points: the points can be run one at a time
(``--points 2d-s0.12-mu0.1``), across sessions, into one JSON.

Points: 2D simple shear L = 10 at Sigma = 0.12 and 0.16, mu = 0.1 and 0.5 (four points); 3D L = 4 at
Sigma = 0.12, mu = 0.5. Settings: "spec" (damped finish, dt_factor 0.1, the spec's preparation), "fire" (the
FIRE finish, otherwise the spec's) and "fast" (``fast_settings``: FIRE, dt_factor 0.4, the spec's
preparation). Every run has strain cap 3 and a step cap far above it, so that the same strain censors a run in every
setting. Seeds 1..runs in every setting.

"fast" keeps the spec's preparation (``fast_settings`` does since the fast preparation was found biased), so
a seed's packing is the same as the spec's and the two ensembles are paired: ``paired`` compares them seed by
seed as well (the two-sample tests are conservative on paired samples). "fire" prepares with the FIRE finish
too, so its packings are its own and the comparison is of two independent ensembles.

For each point and each of "fire" and "fast" against "spec" the JSON gives: n, the censored fraction, the mean
with its error (censored runs: the exponential MLE of :mod:`grainshear.analysis.censored`, as the analysis
does), the median steps and CPU seconds per run, the two-sample Kolmogorov-Smirnov and Anderson-Darling
(midrank, permutation) p-values of gamma_ms (censored runs enter at the cap), the pull of the means, and
``agrees``: no test rejects at 1 % after a Bonferroni correction over the point's tests. CPU seconds of the
whole validation are printed and recorded (``cpu_seconds``, summed over workers).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np
from scipy import stats

from grainshear import __version__
from grainshear.analysis.censored import censored_mean
from grainshear.params import ShearParams, fast_settings
from grainshear.protocols import run_once

#: name -> (dim, L, Sigma, mu)
POINTS = {
    "2d-s0.12-mu0.1": (2, 10, 0.12, 0.1),
    "2d-s0.12-mu0.5": (2, 10, 0.12, 0.5),
    "2d-s0.16-mu0.1": (2, 10, 0.16, 0.1),
    "2d-s0.16-mu0.5": (2, 10, 0.16, 0.5),
    "3d-s0.12-mu0.5": (3, 4, 0.12, 0.5),
}
SETTINGS = ("spec", "fire", "fast")
STRAIN_CAP = 3.0
ALPHA = 0.01


def params_of(point: str, setting: str) -> ShearParams:
    dim, L, sigma, mu = POINTS[point]
    extra: dict = {}
    if setting == "fire":
        extra = {"finish": "fire"}
    elif setting == "fast":
        extra = fast_settings("shear", dim)
    return ShearParams(
        dim=dim, L=L, sigma=sigma, friction=mu, strain_cap=STRAIN_CAP, max_steps_shear=50_000_000, **extra
    )


def one_run(args) -> dict:
    """One seed of one (point, setting): its gamma_ms, censoring, steps and CPU seconds."""
    point, setting, seed = args
    t = time.process_time()
    r = run_once(params_of(point, setting), seed)
    return {
        "point": point,
        "setting": setting,
        "seed": seed,
        "value": float(r.value),
        "censored": bool(r.censored),
        "converged": bool(r.converged),
        "prepared": r.status != "prepare_cap",
        "steps": int(r.steps),
        "prepare_steps": int(r.prepare_steps),
        "cpu_s": time.process_time() - t,
    }


def _mean(values: np.ndarray, censored: np.ndarray) -> dict:
    keep = values >= 0  # as the analysis does: a run whose plate slid back is left out of the mean
    m, e, method = censored_mean(values[keep], censored[keep])
    return {"mean": _fin(m), "err": _fin(e), "method": method, "negative": int((~keep).sum())}


def _fin(x):
    return None if x is None or not math.isfinite(float(x)) else float(x)


def summary(rows: list) -> dict:
    v = np.array([r["value"] for r in rows], float)
    c = np.array([r["censored"] for r in rows], bool)
    return {
        "n": len(rows),
        "censored_fraction": float(c.mean()) if len(c) else None,
        **_mean(v, c),
        "median_steps": float(np.median([r["steps"] for r in rows])),
        "median_prepare_steps": float(np.median([r["prepare_steps"] for r in rows])),
        "cpu_s_per_run": float(np.mean([r["cpu_s"] for r in rows])),
    }


def compare(ref: list, alt: list, same_packings: bool = False) -> dict:
    """The two ensembles' summaries and tests; with ``same_packings`` (both settings prepare a seed's packing
    alike) also seed by seed (``paired``), else ``paired`` is None."""
    out = {"ref": summary(ref), "alt": summary(alt)}
    va = np.array([r["value"] for r in ref], float)
    vb = np.array([r["value"] for r in alt], float)
    ca = np.array([r["censored"] for r in ref], bool)
    cb = np.array([r["censored"] for r in alt], bool)
    top = float(np.nanmax(np.concatenate([va, vb])))
    ta, tb = np.where(ca, top, va), np.where(cb, top, vb)
    out["ks_p"] = float(stats.ks_2samp(ta, tb).pvalue) if len(ta) and len(tb) else None
    try:
        perm = stats.PermutationMethod(n_resamples=999, random_state=1)
        out["ad_p"] = float(stats.anderson_ksamp([ta, tb], variant="midrank", method=perm).pvalue)
    except (ValueError, IndexError):  # degenerate samples (too few, all equal)
        out["ad_p"] = None
    r, e = out["ref"], out["alt"]
    out["mean_pull"] = (
        (e["mean"] - r["mean"]) / math.hypot(r["err"], e["err"])
        if None not in (r["mean"], e["mean"], r["err"], e["err"]) and (r["err"] or e["err"])
        else None
    )
    ps = [p for p in (out["ks_p"], out["ad_p"]) if p is not None]
    if out["mean_pull"] is not None:
        ps.append(float(2 * stats.norm.sf(abs(out["mean_pull"]))))
    out["agrees"] = bool(all(p >= ALPHA / max(len(ps), 1) for p in ps))
    out["paired"] = paired(ref, alt) if same_packings else None
    return out


def paired(ref: list, alt: list) -> dict:
    """Seed by seed, for two settings that prepare a seed's packing alike (so the two ensembles are paired and
    the two-sample tests of :func:`compare` are conservative). Over the seeds uncensored in both:
    their number, the share whose gamma_ms agree to 1e-3 relative, the median relative difference and the
    Wilcoxon signed-rank p-value of the differences (None where every difference is zero or too few)."""
    a = {r["seed"]: r for r in ref if not r["censored"]}
    b = {r["seed"]: r for r in alt if not r["censored"]}
    seeds = sorted(set(a) & set(b))
    va = np.array([a[k]["value"] for k in seeds], float)
    vb = np.array([b[k]["value"] for k in seeds], float)
    rel = np.abs(vb - va) / np.maximum(np.abs(va), 1e-12)
    try:
        w = float(stats.wilcoxon(vb - va).pvalue) if len(seeds) >= 10 and np.any(vb != va) else None
    except ValueError:
        w = None
    return {
        "n": len(seeds),
        "equal_to_1e-3": float(np.mean(rel < 1e-3)) if len(seeds) else None,
        "median_rel_diff": float(np.median(rel)) if len(seeds) else None,
        "wilcoxon_p": w,
        "values": [[k, a[k]["value"], b[k]["value"]] for k in seeds],
    }


def same_packings(point: str, setting: str) -> bool:
    """Whether ``setting`` prepares a seed's packing as the spec's settings do (the same preparation
    parameters): "fast" keeps the spec's preparation, "fire" prepares with the FIRE finish too."""
    return bool(params_of(point, "spec").preparation() == params_of(point, setting).preparation())


def earlier_points(path, runs: int) -> dict:
    """The points already in the JSON file ``path`` when it was written with the same seeds per point, strain
    cap and level (so that points can be run one at a time, across sessions, into one file); else none."""
    try:
        with open(path) as fh:
            old = json.load(fh)
    except (TypeError, OSError, ValueError):
        return {}
    same = (old.get("runs"), old.get("strain_cap"), old.get("alpha")) == (runs, STRAIN_CAP, ALPHA)
    return dict(old.get("points", {})) if same else {}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=200, help="seeds per point and setting (default 200)")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--points", nargs="*", default=list(POINTS), choices=list(POINTS))
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    tasks = [(p, s, seed) for p in args.points for s in SETTINGS for seed in range(1, args.runs + 1)]
    t0 = time.perf_counter()
    if args.workers > 1:
        with ProcessPoolExecutor(args.workers) as pool:
            rows = list(pool.map(one_run, tasks, chunksize=4))
    else:
        rows = [one_run(t) for t in tasks]
    res: dict = {"runs": args.runs, "strain_cap": STRAIN_CAP, "alpha": ALPHA, "points": {}}
    kept = earlier_points(args.json, args.runs)
    for p in args.points:
        by = {
            s: [r for r in rows if r["point"] == p and r["setting"] == s and r["prepared"]] for s in SETTINGS
        }
        res["points"][p] = {
            "dim_L_sigma_mu": list(POINTS[p]),
            "unprepared": {
                s: sum(not r["prepared"] for r in rows if (r["point"], r["setting"]) == (p, s))
                for s in SETTINGS
            },
            **{f"{s}_vs_spec": compare(by["spec"], by[s], same_packings(p, s)) for s in ("fire", "fast")},
            "cpu_seconds": float(sum(r["cpu_s"] for r in rows if r["point"] == p)),
        }
        for s in ("fire", "fast"):
            c = res["points"][p][f"{s}_vs_spec"]
            print(
                f"{p:<16s} {s:<4s}: n {c['alt']['n']:>4d}/{c['ref']['n']:<4d} mean {c['alt']['mean']!s:.8} vs "
                f"{c['ref']['mean']!s:.8}  pull {c['mean_pull']!s:.6}  KS p {c['ks_p']!s:.6}  AD p "
                f"{c['ad_p']!s:.6}  steps x{c['alt']['median_steps'] / max(c['ref']['median_steps'], 1):.2f}  "
                f"agrees {c['agrees']}",
                flush=True,
            )
    # the points of an earlier file at the same settings stay (a point run again replaces its own)
    res["points"] = {**{k: v for k, v in kept.items() if k not in res["points"]}, **res["points"]}
    res["cpu_seconds"] = float(sum(r["cpu_s"] for r in rows)) + sum(
        float(v.get("cpu_seconds", 0.0)) for k, v in kept.items() if k not in args.points
    )
    res["cpu_seconds_by_setting"] = {  # of the points run by this call
        s: float(sum(r["cpu_s"] for r in rows if r["setting"] == s)) for s in SETTINGS
    }
    res["wall_seconds"] = time.perf_counter() - t0
    res["version"] = __version__
    print(f"CPU seconds: {res['cpu_seconds']:.1f} ({res['cpu_seconds_by_setting']})")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(res, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
